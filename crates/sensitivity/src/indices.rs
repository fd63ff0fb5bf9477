//! Sobol' indices from the outputs of a Saltelli sample, with bootstrap intervals.
//!
//! With `f_A`, `f_B`, `f_AB_g`, `f_BA_g` the outputs of a base point's rows, centred and scaled
//! by the mean and standard deviation of every output used (as SALib does: the estimators are
//! biased for outputs far from zero), and `V` the variance of the A and B outputs together:
//!
//! * first order (Saltelli et al. 2010): `S1_g = mean(f_B (f_AB_g - f_A)) / V`;
//! * total (Jansen 1999): `ST_g = mean((f_A - f_AB_g)^2) / (2 V)`;
//! * second order (Saltelli 2002): `S2_gh = mean(f_BA_g f_AB_h - f_A f_B) / V - S1_g - S1_h`.
//!
//! The intervals are percentile bootstrap intervals over the base points (each resample
//! draws as many base points as there are, with replacement, and recomputes every estimator,
//! `V` included). A base point whose block has a missing output (a case that failed, stalled,
//! or is not there yet; NaN in the output vector) is dropped whole and counted: a block is
//! never filled in.

use gearsim_core::rng::{Xoshiro256StarStar, mix64};

use crate::SensitivityError;
use crate::saltelli::Layout;

/// How indices and their intervals are computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Bootstrap resamples.
    pub resamples: usize,
    /// Confidence level of the intervals, in (0, 1).
    pub confidence: f64,
    /// Seed of the resampling (the same seed gives the same intervals).
    pub seed: u64,
    /// An index is flagged "not converged" when its interval is wider than this share of
    /// `max(|index|, floor)`.
    pub max_width_share: f64,
    /// The floor of that rule: for Sobol' indices an absolute share of variance; for Morris's
    /// mu* a share of the largest mu* of the output.
    pub floor: f64,
}

impl Default for Options {
    /// 1000 resamples, 95 % intervals, seed 0; not converged when the interval is wider than
    /// half of `max(|index|, 0.05)`.
    fn default() -> Self {
        Options { resamples: 1000, confidence: 0.95, seed: 0, max_width_share: 0.5, floor: 0.05 }
    }
}

impl Options {
    /// Checks the settings; the message names the setting, its value and what is allowed.
    pub fn check(&self) -> Result<(), SensitivityError> {
        let bad = |name: &'static str, value: f64, allowed: &'static str| {
            Err(SensitivityError::Option { name, value, allowed })
        };
        if self.resamples < 2 {
            return bad("resamples", self.resamples as f64, "at least 2");
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return bad("confidence", self.confidence, "in (0, 1)");
        }
        if !(self.max_width_share > 0.0 && self.max_width_share.is_finite()) {
            return bad("max_width_share", self.max_width_share, "a finite number > 0");
        }
        if !(self.floor >= 0.0 && self.floor.is_finite()) {
            return bad("floor", self.floor, "a finite number >= 0");
        }
        Ok(())
    }

    /// Whether an interval `[lo, hi]` around `value` is narrow enough (`scale`: what the floor
    /// multiplies, 1 for Sobol' indices).
    pub(crate) fn converged(&self, value: f64, lo: f64, hi: f64, scale: f64) -> bool {
        let width = hi - lo;
        width.is_finite() && width <= self.max_width_share * value.abs().max(self.floor * scale)
    }
}

/// One index with its bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimate from every base point (or trajectory) used.
    pub value: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end of the interval.
    pub hi: f64,
    /// Whether the interval is narrow enough ([`Options::max_width_share`]).
    pub converged: bool,
}

impl Estimate {
    /// An index that cannot be computed (no data, constant output).
    pub const UNDEFINED: Estimate =
        Estimate { value: f64::NAN, lo: f64::NAN, hi: f64::NAN, converged: false };
}

/// The Sobol' indices of one output.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolIndices {
    /// Base points whose whole block has outputs.
    pub points_used: u64,
    /// Base points dropped for a missing output.
    pub points_dropped: u64,
    /// Whether the output is constant over the points used (the indices are then undefined).
    pub constant: bool,
    /// First-order index per group.
    pub s1: Vec<Estimate>,
    /// Total index per group.
    pub st: Vec<Estimate>,
    /// Second-order index per pair of groups `(g, h)`, g < h, in the order (0, 1), (0, 2), ...,
    /// (1, 2), ...; empty without second order.
    pub s2: Vec<((usize, usize), Estimate)>,
}

/// Sums over a set of base points from which every estimator follows.
struct Sums {
    m: f64,
    a: f64,
    b: f64,
    aa: f64,
    bb: f64,
    first: Vec<f64>,
    total: Vec<f64>,
    second: Vec<f64>,
}

impl Sums {
    fn new(k: usize, pairs: usize) -> Self {
        Sums {
            m: 0.0,
            a: 0.0,
            b: 0.0,
            aa: 0.0,
            bb: 0.0,
            first: vec![0.0; k],
            total: vec![0.0; k],
            second: vec![0.0; pairs],
        }
    }

    fn clear(&mut self) {
        (self.m, self.a, self.b, self.aa, self.bb) = (0.0, 0.0, 0.0, 0.0, 0.0);
        self.first.iter_mut().chain(&mut self.total).chain(&mut self.second).for_each(|x| *x = 0.0);
    }

    /// Adds base point `block` (its `k + 2` or `2k + 2` outputs in layout order).
    fn add(&mut self, block: &[f64], k: usize, pairs: &[(usize, usize)]) {
        let (fa, fb) = (block[0], block[block.len() - 1]);
        self.m += 1.0;
        self.a += fa;
        self.b += fb;
        self.aa += fa * fa;
        self.bb += fb * fb;
        for g in 0..k {
            let ab = block[1 + g];
            self.first[g] += fb * (ab - fa);
            self.total[g] += (fa - ab) * (fa - ab);
        }
        for (s, &(g, h)) in self.second.iter_mut().zip(pairs) {
            *s += block[1 + k + g] * block[1 + h] - fa * fb;
        }
    }

    /// `(S1, ST, S2)` of the points added, into `out` (`2k` + pairs long).
    fn indices(&self, pairs: &[(usize, usize)], out: &mut [f64]) {
        let n2 = 2.0 * self.m;
        let mean = (self.a + self.b) / n2;
        let var = (self.aa + self.bb) / n2 - mean * mean;
        let k = self.first.len();
        for g in 0..k {
            out[g] = self.first[g] / self.m / var;
            out[k + g] = 0.5 * self.total[g] / self.m / var;
        }
        for (p, (s, &(g, h))) in self.second.iter().zip(pairs).enumerate() {
            out[2 * k + p] = s / self.m / var - out[g] - out[h];
        }
    }
}

/// The pairs `(g, h)`, g < h, of `k` groups in order.
pub fn pairs(k: usize) -> Vec<(usize, usize)> {
    (0..k).flat_map(|g| (g + 1..k).map(move |h| (g, h))).collect()
}

/// The Sobol' indices of output `y` (one value per row of `layout`, NaN where missing).
pub fn sobol_indices(
    layout: &Layout,
    y: &[f64],
    opts: &Options,
) -> Result<SobolIndices, SensitivityError> {
    opts.check()?;
    if y.len() as u64 != layout.len() {
        return Err(SensitivityError::Outputs { got: y.len() as u64, want: layout.len() });
    }
    let (k, per) = (layout.groups, layout.rows_per_point());
    let pairs = if layout.second_order { pairs(k) } else { Vec::new() };
    let blocks: Vec<&[f64]> =
        y.chunks_exact(per).filter(|b| b.iter().all(|v| v.is_finite())).collect();
    let used = blocks.len() as u64;
    let mut out = SobolIndices {
        points_used: used,
        points_dropped: layout.n - used,
        constant: false,
        s1: vec![Estimate::UNDEFINED; k],
        st: vec![Estimate::UNDEFINED; k],
        s2: pairs.iter().map(|&p| (p, Estimate::UNDEFINED)).collect(),
    };
    if used < 2 {
        return Ok(out);
    }
    // Centre and scale by every output used, as SALib does (its `Y = (Y - mean) / std`).
    let count = (used as usize * per) as f64;
    let mean = blocks.iter().flat_map(|b| b.iter()).sum::<f64>() / count;
    let var = blocks.iter().flat_map(|b| b.iter()).map(|v| (v - mean).powi(2)).sum::<f64>() / count;
    let (lo, hi) = blocks
        .iter()
        .flat_map(|b| [b[0], b[per - 1]])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
    if !(var > 0.0) || hi - lo <= f64::EPSILON * mean.abs().max(1.0) {
        out.constant = true;
        return Ok(out);
    }
    let sd = var.sqrt();
    let z: Vec<f64> = blocks.iter().flat_map(|b| b.iter()).map(|v| (v - mean) / sd).collect();
    let block = |j: usize| &z[j * per..(j + 1) * per];
    let n_idx = 2 * k + pairs.len();
    let mut sums = Sums::new(k, pairs.len());
    for j in 0..used as usize {
        sums.add(block(j), k, &pairs);
    }
    let mut point = vec![0.0; n_idx];
    sums.indices(&pairs, &mut point);
    let mut boot = vec![0.0; opts.resamples * n_idx];
    let mut rng = Xoshiro256StarStar::seed_from_u64(mix64(opts.seed ^ 0xB007_5742_0000_0001));
    for r in 0..opts.resamples {
        sums.clear();
        for _ in 0..used {
            sums.add(block(below(&mut rng, used) as usize), k, &pairs);
        }
        sums.indices(&pairs, &mut boot[r * n_idx..(r + 1) * n_idx]);
    }
    let est = |i: usize| {
        let (lo, hi) = interval(boot.iter().skip(i).step_by(n_idx).copied(), opts.confidence);
        Estimate { value: point[i], lo, hi, converged: opts.converged(point[i], lo, hi, 1.0) }
    };
    for g in 0..k {
        out.s1[g] = est(g);
        out.st[g] = est(k + g);
    }
    for p in 0..pairs.len() {
        out.s2[p].1 = est(2 * k + p);
    }
    Ok(out)
}

/// A uniform integer in `0..n` (n > 0), by rejection (no modulo bias).
pub(crate) fn below(rng: &mut Xoshiro256StarStar, n: u64) -> u64 {
    let zone = u64::MAX - u64::MAX % n;
    loop {
        let x = rng.next_u64();
        if x < zone {
            return x % n;
        }
    }
}

/// The percentile interval at `confidence` of bootstrap values (NaN ones left out), with
/// linear interpolation between order statistics (numpy's default).
pub(crate) fn interval(values: impl Iterator<Item = f64>, confidence: f64) -> (f64, f64) {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = p * (v.len() - 1) as f64;
        let (i, f) = (h.floor() as usize, h - h.floor());
        if i + 1 < v.len() { v[i] + f * (v[i + 1] - v[i]) } else { v[i] }
    };
    let tail = (1.0 - confidence) / 2.0;
    (q(tail), q(1.0 - tail))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::functions::{g_function, g_function_indices, ishigami, ishigami_indices};
    use crate::saltelli::Sample;

    fn outputs(s: &Sample, f: &dyn Fn(&[f64]) -> f64) -> Vec<f64> {
        let mut x = vec![0.0; s.factors()];
        (0..s.layout.len())
            .map(|r| {
                s.unit_row_into(r, &mut x);
                f(&x)
            })
            .collect()
    }

    fn within(e: &Estimate, truth: f64, what: &str) {
        assert!(
            e.lo <= truth && truth <= e.hi,
            "{what}: {truth} not in [{}, {}] ({})",
            e.lo,
            e.hi,
            e.value
        );
    }

    /// The documented check (docs/sensitivity.md): at N = 4096 every index of the Ishigami
    /// function, first, total and second order, has its analytic value inside its 95 %
    /// interval, and the estimates are within 0.02 of it.
    #[test]
    fn ishigami_indices_match_the_analytic_values() {
        let s = Sample::new(4096, vec![0, 1, 2], true, 1).unwrap();
        let y = outputs(&s, &ishigami);
        let r = sobol_indices(&s.layout, &y, &Options::default()).unwrap();
        let (s1, st, s13) = ishigami_indices();
        for g in 0..3 {
            within(&r.s1[g], s1[g], &format!("S1[{g}]"));
            within(&r.st[g], st[g], &format!("ST[{g}]"));
            assert!((r.s1[g].value - s1[g]).abs() < 0.02 && (r.st[g].value - st[g]).abs() < 0.02);
        }
        for ((g, h), e) in &r.s2 {
            let truth = if (*g, *h) == (0, 2) { s13 } else { 0.0 };
            within(e, truth, &format!("S2[{g},{h}]"));
        }
        assert_eq!((r.points_used, r.points_dropped, r.constant), (4096, 0, false));
        assert!(r.st.iter().all(|e| e.converged), "{:?}", r.st);
    }

    /// The same for Sobol's G-function with a = (0, 1, 4.5, 9, 99, 99, 99, 99), at N = 4096
    /// (first order; the intervals' coverage over many scramblings is the test below).
    #[test]
    fn g_function_indices_match_the_analytic_values() {
        let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0];
        let s = Sample::new(4096, (0..8).collect(), false, 1).unwrap();
        let y = outputs(&s, &|x| g_function(&a, x));
        let r = sobol_indices(&s.layout, &y, &Options::default()).unwrap();
        let (s1, st) = g_function_indices(&a);
        for g in 0..8 {
            within(&r.s1[g], s1[g], &format!("S1[{g}]"));
            within(&r.st[g], st[g], &format!("ST[{g}]"));
        }
    }

    /// Over 20 scramblings at N = 1024, the 95 % intervals of the Ishigami and G-function
    /// indices hold the analytic values at least as often as they claim to (QMC errors are
    /// mostly smaller than the bootstrap's i.i.d. assumption makes them).
    #[test]
    fn intervals_cover_the_truth_as_often_as_they_claim() {
        let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0];
        let (is1, ist, _) = ishigami_indices();
        let (gs1, gst) = g_function_indices(&a);
        let g = |x: &[f64]| g_function(&a, x);
        type Case<'a> = (&'a dyn Fn(&[f64]) -> f64, &'a [f64], &'a [f64]);
        let cases: [Case<'_>; 2] = [(&ishigami, &is1, &ist), (&g, &gs1, &gst)];
        for (f, s1, st) in cases {
            let (mut inside, mut total) = (0, 0);
            for seed in 0..20 {
                let s = Sample::new(1024, (0..s1.len()).collect(), false, 100 + seed).unwrap();
                let y = outputs(&s, f);
                let opts = Options { resamples: 300, seed, ..Options::default() };
                let r = sobol_indices(&s.layout, &y, &opts).unwrap();
                for g in 0..s1.len() {
                    for (e, t) in [(&r.s1[g], s1[g]), (&r.st[g], st[g])] {
                        total += 1;
                        inside += usize::from(e.lo <= t && t <= e.hi);
                    }
                }
            }
            assert!(inside as f64 >= 0.95 * total as f64, "{inside} of {total}");
        }
    }

    /// A block with a missing output is dropped, never filled: the indices then equal those of
    /// the sample without that base point.
    #[test]
    fn a_block_with_a_missing_output_is_dropped_and_counted() {
        let s = Sample::new(256, vec![0, 1, 2], false, 4).unwrap();
        let mut y = outputs(&s, &ishigami);
        let per = s.layout.rows_per_point();
        let opts = Options { resamples: 50, ..Options::default() };
        y[7 * per + 2] = f64::NAN;
        y[100 * per + 4] = f64::NAN;
        let r = sobol_indices(&s.layout, &y, &opts).unwrap();
        assert_eq!((r.points_used, r.points_dropped), (254, 2));
        let kept: Vec<f64> = y
            .chunks(per)
            .enumerate()
            .filter(|(j, _)| *j != 7 && *j != 100)
            .flat_map(|(_, b)| b.iter().copied())
            .collect();
        let l = Layout { n: 254, ..s.layout };
        let want = sobol_indices(&l, &kept, &opts).unwrap();
        assert_eq!(r.s1, want.s1);
        assert_eq!(r.st, want.st);
    }

    #[test]
    fn constant_and_short_outputs() {
        let l = Layout { n: 8, groups: 2, second_order: false };
        let r = sobol_indices(&l, &[3.0; 32], &Options::default()).unwrap();
        assert!(r.constant && r.st.iter().all(|e| e.value.is_nan() && !e.converged));
        let e = sobol_indices(&l, &[3.0; 31], &Options::default()).unwrap_err().to_string();
        assert!(e.contains("31") && e.contains("32"), "{e}");
        let bad = Options { confidence: 1.0, ..Options::default() };
        let e = sobol_indices(&l, &[3.0; 32], &bad).unwrap_err().to_string();
        assert!(e.contains("confidence") && e.contains("(0, 1)"), "{e}");
    }

    #[test]
    fn percentile_interval_is_numpys_linear_rule() {
        // numpy.percentile([1, 2, 3, 4, 10], [2.5, 97.5]) = [1.1, 9.4].
        let (lo, hi) = interval([4.0, 1.0, 10.0, 3.0, 2.0].into_iter(), 0.95);
        assert!((lo - 1.1).abs() < 1e-12 && (hi - 9.4).abs() < 1e-12, "{lo} {hi}");
    }
}
