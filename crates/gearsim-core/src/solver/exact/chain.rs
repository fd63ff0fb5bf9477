//! A rotor chain's exact system: its state `x` (the chain's angles and speeds, its tooth
//! classes' `y, y', W, W'`, the motor torque, the load's sine, the constant 1) and its
//! propagators `exp(A dt / 2^level)`, applied by [`ChainSys::drift`]: dense rows in register
//! blocks (with an AVX copy where the CPU has it, the workspace's one `unsafe` call), sparse
//! rows over their nonzeros, every row's sum in column order so the bits are those of the
//! row-by-row product.

use nalgebra::DMatrix;

use super::subcycling::LEVELS;

/// Chain state layout and exact propagator.
pub(super) struct ChainSys {
    /// Length of the state.
    pub dim: usize,
    /// `exp(A dt / 2^level)` for each sub-cycling level, split by rows.
    props: Vec<Propagator>,
    /// Rows of `A` giving each DOF's angular acceleration, row-major `dofs x dim`.
    acc: Vec<f64>,
    /// The state: angles `0..dofs`, speeds `dofs..2 dofs`, then the extra states (see
    /// `build::ChainLayout`). Read and kicked by the other parts between drifts.
    pub x: Vec<f64>,
    /// The next state (scratch of `drift`). `x` and `next` are padded with zeros to the
    /// propagators' dense rows when those run past the state.
    next: Vec<f64>,
    /// The chain's DOFs.
    pub dofs: usize,
    /// Where the motor torque sits in `x`, on the motor's chain.
    pub motor: Option<usize>,
    /// The shaft damping matrix's nonzeros, for the ledger.
    damping: SparseRows,
    /// The running CPU has AVX: [`ChainSys::drift`] takes its 256-bit copy.
    #[cfg(target_arch = "x86_64")]
    avx: bool,
}

/// A matrix's nonzeros row by row (compressed rows): each nonempty row's index and the end of
/// its entries in `entries` `(column, value)`.
struct SparseRows {
    rows: Vec<(usize, usize)>,
    entries: Vec<(usize, f64)>,
}

impl SparseRows {
    fn of(m: &DMatrix<f64>) -> Self {
        let (mut rows, mut entries) = (Vec::new(), Vec::new());
        for i in 0..m.nrows() {
            entries.extend((0..m.ncols()).map(|j| (j, m[(i, j)])).filter(|&(_, c)| c != 0.0));
            if rows.last().map_or(0, |&(_, end)| end) < entries.len() {
                rows.push((i, entries.len()));
            }
        }
        Self { rows, entries }
    }

    /// Adds `v^T M v` to `total`, row by row, each row's sum over its columns in order: the
    /// dense sum's order (the zeros add nothing).
    #[inline]
    fn add_quadratic_form(&self, v: &[f64], total: &mut f64) {
        let mut start = 0;
        for &(i, end) in &self.rows {
            let row: f64 = self.entries[start..end].iter().map(|&(j, c)| c * v[j]).sum();
            *total += v[i] * row;
            start = end;
        }
    }
}

/// Rows of a chain propagator handled together in registers by [`ChainSys::drift`]; the
/// rows left over (the dense rows are padded to a multiple of [`ROW_TAIL`]) go [`ROW_TAIL`]
/// at a time, so 24 dense rows are not padded to 32.
const ROW_BLOCK: usize = 16;
const ROW_TAIL: usize = 8;
/// Rows of the AVX copy's widest block: eight 256-bit accumulators, half the registers; then
/// one block of [`AVX_ROW_MID`] (the paper's chains have 24 dense rows: one pass).
const AVX_ROW_BLOCK: usize = 32;
pub(super) const AVX_ROW_MID: usize = 24;

/// A row of a propagator with at most `1 / SPARSE_FRACTION` of its entries nonzero is sparse:
/// the autonomous parts of a chain's system (each class's `W, W'`, the constant 1, the load's
/// sine) have rows of one or two entries.
const SPARSE_FRACTION: usize = 4;

/// One sub-cycling level's `exp(A h)`, split by rows: the rows up to the last dense one
/// (rounded up to a multiple of [`ROW_TAIL`]) are stored column-major and computed
/// [`ROW_BLOCK`] at a time; each row after them is sparse and summed over its nonzero entries
/// alone, in column order. (The paper's middle chain: 24 rows of 27 instead of 32.) Skipping
/// an entry that is exactly zero changes no bit of a finite state: a row's sum starts at +0,
/// and adding `0 x_j` (a signed zero) to a nonzero sum, or to +0, gives the same number.
struct Propagator {
    /// Rows `0..dense_rows`, column-major; rows past the state's (padding) are zero.
    dense: Vec<f64>,
    dense_rows: usize,
    /// The rows from `dense_rows` on: each one's end in `terms` `(column, value)`.
    sparse_ends: Vec<usize>,
    terms: Vec<(usize, f64)>,
}

impl Propagator {
    fn of(e: &DMatrix<f64>) -> Self {
        let dim = e.nrows();
        let nonzero = |i: usize| (0..dim).map(move |j| (j, e[(i, j)])).filter(|&(_, c)| c != 0.0);
        let last_dense = (0..dim).rev().find(|&i| nonzero(i).count() * SPARSE_FRACTION > dim);
        let dense_rows = last_dense.map_or(0, |i| i + 1).div_ceil(ROW_TAIL) * ROW_TAIL;
        let mut dense = vec![0.0; dense_rows * dim];
        for j in 0..dim {
            for i in 0..dense_rows.min(dim) {
                dense[j * dense_rows + i] = e[(i, j)];
            }
        }
        let (mut sparse_ends, mut terms) = (Vec::new(), Vec::new());
        for i in dense_rows..dim {
            terms.extend(nonzero(i));
            sparse_ends.push(terms.len());
        }
        Self { dense, dense_rows, sparse_ends, terms }
    }
}

/// `out[r0..r0 + B] = (phi x)[r0..r0 + B]` for a column-major `phi` of `rows` rows, each
/// row's sum over the columns of `x` in order.
#[inline(always)]
fn rows_times<const B: usize>(phi: &[f64], rows: usize, r0: usize, x: &[f64], out: &mut [f64]) {
    let mut acc = [0.0f64; B];
    for (j, &xj) in x.iter().enumerate() {
        let column = &phi[j * rows + r0..j * rows + r0 + B];
        for (a, p) in acc.iter_mut().zip(column) {
            *a += p * xj;
        }
    }
    out[r0..r0 + B].copy_from_slice(&acc);
}

impl ChainSys {
    /// The chain whose state matrix is `a` (`x' = A x`, `dim x dim`) and whose DOFs'
    /// accelerations are the rows `acc` (`dofs x dim`), starting at `x0` (`dim` long);
    /// `damping` is its shaft damping matrix (for the ledger), `motor` where the motor torque
    /// sits in the state. Computes `exp(A dt / 2^level)` for every sub-cycling level.
    pub fn new(
        a: &DMatrix<f64>,
        dt: f64,
        acc: &DMatrix<f64>,
        damping: &DMatrix<f64>,
        motor: Option<usize>,
        x0: &[f64],
    ) -> Self {
        let dim = a.nrows();
        let props: Vec<Propagator> =
            (0..LEVELS).map(|l| Propagator::of(&(a * (dt / (1u64 << l) as f64)).exp())).collect();
        let len = props.iter().map(|p| p.dense_rows).max().unwrap_or(0).max(dim);
        let mut x = vec![0.0; len];
        x[..dim].copy_from_slice(x0);
        Self {
            dim,
            props,
            acc: acc.transpose().as_slice().to_vec(),
            x,
            next: vec![0.0; len],
            dofs: acc.nrows(),
            motor,
            damping: SparseRows::of(damping),
            #[cfg(target_arch = "x86_64")]
            avx: std::arch::is_x86_feature_detected!("avx"),
        }
    }

    /// The row of `A` that gives DOF `dof`'s angular acceleration.
    pub fn acceleration_row(&self, dof: usize) -> &[f64] {
        &self.acc[dof * self.dim..(dof + 1) * self.dim]
    }

    /// Adds the shaft damping's dissipation `omega^T C omega` \[W\] at the present speeds to
    /// `total`.
    #[inline]
    pub fn add_shaft_dissipation(&self, total: &mut f64) {
        self.damping.add_quadratic_form(&self.x[self.dofs..2 * self.dofs], total);
    }

    /// Takes the portable copy of [`Self::drift`] (`false`) or, where the CPU has AVX, the
    /// AVX copy: for the test of both against the dense product.
    #[cfg(test)]
    pub fn use_avx(&mut self, on: bool) {
        #[cfg(target_arch = "x86_64")]
        {
            self.avx = on && std::arch::is_x86_feature_detected!("avx");
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = on;
    }

    /// The dense rows of the propagator of `level` (the rows after them are sparse).
    #[cfg(test)]
    pub fn dense_rows(&self, level: usize) -> usize {
        self.props[level].dense_rows
    }

    /// `x <- exp(A h) x` at sub-cycling `level`. Every row's sum runs over the columns in
    /// order, as a row-by-row dot product would (so the result is the same to the bit), but
    /// the dense rows go [`ROW_BLOCK`] at a time in registers: the loads are the
    /// propagator's, once each, and the rows' sums are independent, so the loop vectorises.
    ///
    /// On a CPU with AVX (detected once, in [`ChainSys::new`]) the loop runs four rows per
    /// register instead of SSE2's two, and up to [`AVX_ROW_BLOCK`] rows in one pass: each
    /// row's sum is a chain of dependent additions, so the pass takes at least the columns'
    /// count times the addition's latency, and it is the rows in flight together that fill
    /// that time. The bits cannot differ: a lane is a row, each row's products and sums are
    /// the same IEEE operations in the same order, and nothing asks for a fused
    /// multiply-add.
    #[inline]
    pub fn drift(&mut self, level: usize) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            self.drift_avx(level);
            return;
        }
        self.drift_rows::<false>(level);
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    fn drift_avx(&mut self, level: usize) {
        #[target_feature(enable = "avx")]
        fn wide(sys: &mut ChainSys, level: usize) {
            sys.drift_rows::<true>(level);
        }
        debug_assert!(std::arch::is_x86_feature_detected!("avx"));
        // SAFETY: `self.avx` is set only where `is_x86_feature_detected!("avx")` found the
        // running CPU to have AVX, which is all that `wide` is compiled to need.
        unsafe { wide(self, level) }
    }

    /// The body of [`Self::drift`], inlined into each instruction set's copy; `WIDE`: the
    /// blocks of [`AVX_ROW_BLOCK`] and [`AVX_ROW_MID`] rows first.
    #[inline(always)]
    fn drift_rows<const WIDE: bool>(&mut self, level: usize) {
        let p = &self.props[level];
        let rows = p.dense_rows;
        let x = &self.x[..self.dim];
        let mut r0 = 0;
        if WIDE {
            while r0 + AVX_ROW_BLOCK <= rows {
                rows_times::<AVX_ROW_BLOCK>(&p.dense, rows, r0, x, &mut self.next);
                r0 += AVX_ROW_BLOCK;
            }
            if r0 + AVX_ROW_MID <= rows {
                rows_times::<AVX_ROW_MID>(&p.dense, rows, r0, x, &mut self.next);
                r0 += AVX_ROW_MID;
            }
        }
        while r0 + ROW_BLOCK <= rows {
            rows_times::<ROW_BLOCK>(&p.dense, rows, r0, x, &mut self.next);
            r0 += ROW_BLOCK;
        }
        while r0 < rows {
            rows_times::<ROW_TAIL>(&p.dense, rows, r0, x, &mut self.next);
            r0 += ROW_TAIL;
        }
        let mut start = 0;
        for (i, &end) in (rows..).zip(&p.sparse_ends) {
            let mut sum = 0.0;
            for &(j, c) in &p.terms[start..end] {
                sum += c * x[j];
            }
            self.next[i] = sum;
            start = end;
        }
        std::mem::swap(&mut self.x, &mut self.next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    /// The ledger's sparse `v^T C v` is the dense row-by-row sum to the bit (the zeros it
    /// skips add nothing), for every chain's damping matrix of both presets.
    #[test]
    fn the_sparse_quadratic_form_is_the_dense_sum() {
        let mut damped = 0;
        for cfg in [crate::presets::paper(), crate::presets::rig()] {
            let model = Model::new(&cfg).expect("preset is valid").0;
            for ch in &model.chains {
                let c = &ch.damping;
                let n = c.nrows();
                let v: Vec<f64> = (0..n).map(|i| 300.0 + (i as f64 * 0.7).sin()).collect();
                let dense = (0..n).fold(0.0, |total, i| {
                    total + v[i] * (0..n).fold(0.0, |row, j| row + c[(i, j)] * v[j])
                });
                let mut sparse = 0.0;
                SparseRows::of(c).add_quadratic_form(&v, &mut sparse);
                damped += usize::from(dense != 0.0);
                assert_eq!(sparse.to_bits(), dense.to_bits(), "{sparse} vs {dense}");
            }
        }
        assert!(damped >= 4, "{damped} damped chains");
    }
}
