//! Designs: how axis values combine into cases, and the seeds that make every case reproducible.
//!
//! A spec lists design *blocks*; each block expands into rows (one value per axis of the block),
//! and the cases are the Cartesian product of the blocks' rows, the first block varying slowest,
//! times `repeats` (fastest). Case `i` is always the same case: the order is a pure function of
//! the spec, and per-case seeds are a pure function of `(master_seed, case_index)`, so results
//! never depend on thread count or sharding.
//!
//! Every kind is lazy: a [`Block`] holds what its rows are made of (the axes' values, a
//! distribution's parameters, the direction numbers of a Sobol' sequence), never the rows, and
//! computes row `r` from its number. The `sobol` and `morris` kinds are the samples of the
//! `sensitivity` crate ([`sensitivity::saltelli::Sample`], [`sensitivity::morris::Design`])
//! mapped through each factor's distribution; [`Design::study`] gives `gearsim sensitivity`
//! their layout back.

use serde::{Deserialize, Serialize};

use crate::value::{ColumnType, Value};

use gearsim_core::rng::{SplitMix64, mix64};
use sensitivity::{morris, saltelli};

/// The column of a trajectory's unit number.
pub const UNIT_AXIS: &str = "unit";
/// The column of a trajectory's step (0, 1, ...: growing severity).
pub const STEP_AXIS: &str = "trajectory_step";

/// The seed of case `case_index`: `splitmix64(master_seed ^ splitmix64(case_index))`, with
/// splitmix64 the one-step output [`mix64`].
pub fn case_seed(master_seed: u64, case_index: u64) -> u64 {
    mix64(master_seed ^ mix64(case_index))
}

/// The default seed of design block `block` (0-based) of a `random` or `lhs` design:
/// `splitmix64(master_seed ^ splitmix64(0x5EED_B10C_0000_0000 + block))`.
pub fn block_seed(master_seed: u64, block: usize) -> u64 {
    mix64(master_seed ^ mix64(0x5EED_B10C_0000_0000 + block as u64))
}

/// The increment of splitmix64's state per draw (Steele, Lea and Flood's golden gamma).
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// Draw `k` (0-based) of the SplitMix64 stream seeded `seed`, without drawing the ones before:
/// the stream's state after `k` draws is `seed + k * GAMMA`. Equal to the `k`-th
/// [`SplitMix64::next_u64`] (tested), so a design row is computed in O(1) from its index.
pub fn draw_at(seed: u64, k: u64) -> u64 {
    mix64(seed.wrapping_add(k.wrapping_mul(GAMMA)))
}

/// [`draw_at`] as a uniform float in [0, 1) with 53 random bits.
pub fn unit_at(seed: u64, k: u64) -> f64 {
    (draw_at(seed, k) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A SplitMix64 stream ([`gearsim_core::rng::SplitMix64`]) with the draws designs need, counting
/// its draws.
#[derive(Debug, Clone)]
pub struct Rng {
    inner: SplitMix64,
    /// Draws made so far.
    pub draws: u64,
}

impl Rng {
    /// A stream starting from `seed`.
    pub fn new(seed: u64) -> Self {
        Rng { inner: SplitMix64(seed), draws: 0 }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.draws += 1;
        self.inner.next_u64()
    }

    /// A uniform float in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        self.draws += 1;
        self.inner.next_f64()
    }

    /// A uniform integer in `0..n` (n > 0), by rejection (no modulo bias).
    pub fn below(&mut self, n: u64) -> u64 {
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let x = self.next_u64();
            if x < zone {
                return x % n;
            }
        }
    }

    /// A uniformly random permutation of `0..n` (Fisher-Yates), `n` < 2^32.
    pub fn permutation(&mut self, n: usize) -> Vec<u32> {
        let mut p: Vec<u32> = (0..n as u32).collect();
        for i in (1..n).rev() {
            let j = self.below(i as u64 + 1) as usize;
            p.swap(i, j);
        }
        p
    }
}

/// A distribution a `random` or `lhs` design draws an axis from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dist {
    /// Uniform on `[lo, hi)`.
    Uniform([f64; 2]),
    /// Log-uniform on `[lo, hi)`, lo > 0.
    Loguniform([f64; 2]),
    /// Normal with `[mean, standard deviation]`.
    Normal([f64; 2]),
    /// Normal with `[mean, standard deviation, lo, hi]`, truncated to `[lo, hi]`.
    Truncnormal([f64; 4]),
    /// Uniform integer in `[lo, hi]`, both inclusive.
    Int([i64; 2]),
    /// One of the listed values, each equally likely.
    Choice(Vec<Value>),
}

impl Dist {
    /// The value at quantile `u` in [0, 1) (inverse CDF).
    pub fn quantile(&self, u: f64) -> Value {
        match self {
            Dist::Uniform([lo, hi]) => Value::Float(lo + u * (hi - lo)),
            Dist::Loguniform([lo, hi]) => {
                Value::Float((lo.ln() + u * (hi.ln() - lo.ln())).exp().clamp(*lo, *hi))
            }
            Dist::Normal([mean, sd]) => {
                Value::Float(mean + sd * inverse_normal_cdf(u.clamp(1e-16, 1.0 - 1e-16)))
            }
            Dist::Truncnormal([mean, sd, lo, hi]) => {
                Value::Float(sensitivity::normal::truncated_quantile(*mean, *sd, *lo, *hi, u))
            }
            Dist::Int([lo, hi]) => {
                // i128: `hi - lo + 1` of two i64 may not fit an i64.
                let span = (i128::from(*hi) - i128::from(*lo) + 1) as f64;
                let k = ((u * span).floor() as i128).min(i128::from(*hi) - i128::from(*lo));
                Value::Int((i128::from(*lo) + k) as i64)
            }
            Dist::Choice(values) => {
                let k = ((u * values.len() as f64).floor() as usize).min(values.len() - 1);
                values[k].clone()
            }
        }
    }

    /// The column type of the values this distribution gives.
    pub fn column_type(&self) -> Option<ColumnType> {
        match self {
            Dist::Uniform(_) | Dist::Loguniform(_) | Dist::Normal(_) | Dist::Truncnormal(_) => {
                Some(ColumnType::Float64)
            }
            Dist::Int(_) => Some(ColumnType::Int64),
            Dist::Choice(v) => ColumnType::infer(v),
        }
    }

    /// Checks the parameters; the message says what is allowed.
    pub fn check(&self) -> Result<(), String> {
        let finite = |a: f64, b: f64| a.is_finite() && b.is_finite();
        match self {
            Dist::Uniform([lo, hi]) if !(finite(*lo, *hi) && lo < hi) => {
                Err(format!("uniform = [{lo}, {hi}]: needs finite lo < hi"))
            }
            Dist::Loguniform([lo, hi]) if !(finite(*lo, *hi) && *lo > 0.0 && lo < hi) => {
                Err(format!("loguniform = [{lo}, {hi}]: needs 0 < lo < hi"))
            }
            Dist::Normal([m, sd]) if !(finite(*m, *sd) && *sd > 0.0) => {
                Err(format!("normal = [{m}, {sd}]: needs a finite mean and sd > 0"))
            }
            Dist::Truncnormal([m, sd, lo, hi])
                if !([*m, *sd, *lo, *hi].iter().all(|x| x.is_finite()) && *sd > 0.0 && lo < hi) =>
            {
                Err(format!(
                    "truncnormal = [{m}, {sd}, {lo}, {hi}]: needs [mean, sd, lo, hi], finite, sd > 0 and lo < hi"
                ))
            }
            // Beyond 37 sd the tail's probability is below f64's smallest normal number.
            Dist::Truncnormal([m, sd, lo, hi])
                if (lo - m) / sd > TAIL_SD || (hi - m) / sd < -TAIL_SD =>
            {
                Err(format!(
                    "truncnormal = [{m}, {sd}, {lo}, {hi}]: the window lies more than {TAIL_SD} sd from the mean, where the normal has no probability left; use `uniform`"
                ))
            }
            Dist::Int([lo, hi]) if lo > hi => Err(format!("int = [{lo}, {hi}]: needs lo <= hi")),
            Dist::Choice(v) if v.is_empty() => Err("choice = []: needs at least one value".into()),
            Dist::Choice(v) if ColumnType::infer(v).is_none() => {
                Err("choice: values must all be numbers, all strings or all booleans".into())
            }
            _ => Ok(()),
        }
    }
}

/// How far from its mean (in standard deviations) a truncated normal's window may start.
const TAIL_SD: f64 = 37.0;

impl Dist {
    /// Whether the distribution has finite bounds (what a Morris grid needs: its levels run
    /// from the 0 to the 1 quantile).
    pub fn is_bounded(&self) -> bool {
        !matches!(self, Dist::Normal(_))
    }
}

/// The standard normal quantile function, by Acklam's rational approximation (relative error
/// below 1.2e-9 over (0, 1)), without the refinement of `sensitivity::normal::quantile`.
pub fn inverse_normal_cdf(p: f64) -> f64 {
    sensitivity::normal::acklam(p)
}

/// An axis with explicit values (grid and zip designs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisValues {
    /// Axis name as in the spec.
    pub name: String,
    /// Values, in order.
    pub values: Vec<Value>,
}

/// An axis drawn from a distribution (random and lhs designs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisDist {
    /// Axis name as in the spec.
    pub name: String,
    /// Distribution.
    pub dist: Dist,
}

/// One design block, in canonical (resolved) form: generators are expanded to lists, seeds are
/// explicit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Design {
    /// Full factorial over the axes, the first axis varying slowest.
    Grid {
        /// Axes.
        axes: Vec<AxisValues>,
    },
    /// Linked axes of equal length: row i takes the i-th value of each.
    Zip {
        /// Axes.
        axes: Vec<AxisValues>,
    },
    /// Explicit cases; an axis a case leaves out keeps the base value (a null in its column).
    List {
        /// Axis names (the union of the cases' keys, in order of first appearance).
        axes: Vec<String>,
        /// One entry per case and axis.
        cases: Vec<Vec<Option<Value>>>,
    },
    /// `n` independent draws per axis.
    Random {
        /// Number of rows.
        n: usize,
        /// Seed of the draws.
        seed: u64,
        /// Axes.
        axes: Vec<AxisDist>,
    },
    /// Latin hypercube: `n` rows, each axis's range cut into `n` equal-probability strata, each
    /// stratum used once, strata paired at random across axes.
    Lhs {
        /// Number of rows.
        n: usize,
        /// Seed of the permutations and jitter.
        seed: u64,
        /// Axes.
        axes: Vec<AxisDist>,
    },
    /// Run-to-failure sequences: each unit through every step of the zipped `steps` axes,
    /// unit after unit. Its axes are [`UNIT_AXIS`], [`STEP_AXIS`] (the 0-based step) and the
    /// steps' axes.
    Trajectory {
        /// Unit numbers (integers).
        units: Vec<Value>,
        /// The zipped step axes (equal lengths).
        steps: Vec<AxisValues>,
    },
    /// Saltelli's sample for Sobol' indices on a scrambled Sobol' sequence: `n` base points,
    /// `n (k + 2)` rows for `k` groups, `n (2k + 2)` with second order
    /// ([`sensitivity::saltelli`]).
    Sobol {
        /// Base points N (a power of two).
        n: u64,
        /// Seed of the scrambling.
        seed: u64,
        /// Whether the rows for second-order indices are there.
        second_order: bool,
        /// The factors, in column order.
        axes: Vec<AxisDist>,
        /// The factor groups, in index order: every axis in exactly one.
        groups: Vec<FactorGroup>,
    },
    /// Morris trajectories: `r` of them, each of `k + 1` rows for `k` groups, on a
    /// `levels`-level grid of the factors' quantiles ([`sensitivity::morris`]).
    Morris {
        /// Trajectories.
        r: u64,
        /// Grid levels p (even).
        levels: u32,
        /// Seed of the trajectories.
        seed: u64,
        /// The factors, in column order.
        axes: Vec<AxisDist>,
        /// The factor groups, in index order: every axis in exactly one.
        groups: Vec<FactorGroup>,
    },
}

/// A group of factors that a sensitivity design treats as one (one index for all of them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FactorGroup {
    /// The group's name: an axis's own for a factor alone, else the name the spec gives.
    pub name: String,
    /// Its axes.
    pub axes: Vec<String>,
}

/// What a sensitivity design's rows are, for the analysis of its outputs.
#[derive(Debug, Clone, PartialEq)]
pub enum Study {
    /// A Saltelli sample (`sobol` design).
    Sobol(saltelli::Sample),
    /// Morris trajectories (`morris` design).
    Morris(morris::Design),
}

/// The group of each axis of a sensitivity design (indices into `groups`).
fn group_of(axes: &[AxisDist], groups: &[FactorGroup]) -> Vec<usize> {
    axes.iter()
        .map(|a| groups.iter().position(|g| g.axes.contains(&a.name)).unwrap_or(usize::MAX))
        .collect()
}

/// A design block ready to give any of its rows in O(1): grid, zip, list and trajectory rows are
/// computed from the row number, random draws by [`draw_at`], Sobol' and Morris rows from
/// their sequence or trajectory; a Latin hypercube keeps one permutation per axis (4 bytes per
/// row). Nothing grows with the number of cases but a Latin hypercube's `n`.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Axis names of the block.
    pub axes: Vec<String>,
    rows: Rows,
}

#[derive(Debug, Clone, PartialEq)]
enum Rows {
    Grid(Vec<Vec<Value>>),
    Zip(Vec<Vec<Value>>),
    List(Vec<Vec<Option<Value>>>),
    Random { n: usize, seed: u64, dists: Vec<Dist> },
    Lhs { n: usize, seed: u64, dists: Vec<Dist>, perms: Vec<Vec<u32>>, jitter_at: Vec<u64> },
    Trajectory { units: Vec<Value>, steps: Vec<Vec<Value>> },
    Sobol { sample: saltelli::Sample, dists: Vec<Dist> },
    Morris { design: morris::Design, dists: Vec<Dist> },
}

impl Block {
    /// Number of rows.
    pub fn len(&self) -> usize {
        match &self.rows {
            Rows::Grid(v) => v.iter().map(Vec::len).product(),
            Rows::Zip(v) => v.first().map_or(0, Vec::len),
            Rows::List(c) => c.len(),
            Rows::Random { n, .. } | Rows::Lhs { n, .. } => *n,
            Rows::Trajectory { units, steps } => units.len() * steps[0].len(),
            Rows::Sobol { sample, .. } => sample.layout.len() as usize,
            Rows::Morris { design, .. } => design.len() as usize,
        }
    }

    /// Whether the block has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `r` (< len), one value (or none: the base value) per axis, written into `out`.
    pub fn row_into(&self, r: usize, out: &mut [Option<Value>]) {
        match &self.rows {
            Rows::Grid(axes) => {
                let mut i = r;
                for (k, a) in axes.iter().enumerate().rev() {
                    out[k] = Some(a[i % a.len()].clone());
                    i /= a.len();
                }
            }
            Rows::Zip(axes) => axes.iter().zip(out).for_each(|(a, o)| *o = Some(a[r].clone())),
            Rows::List(cases) => out.clone_from_slice(&cases[r]),
            Rows::Random { seed, dists, .. } => {
                let k0 = (r * dists.len()) as u64;
                for (j, (d, o)) in dists.iter().zip(out).enumerate() {
                    *o = Some(d.quantile(unit_at(*seed, k0 + j as u64)));
                }
            }
            Rows::Lhs { n, seed, dists, perms, jitter_at } => {
                for (a, o) in out.iter_mut().enumerate() {
                    let u = (f64::from(perms[a][r]) + unit_at(*seed, jitter_at[a] + r as u64))
                        / *n as f64;
                    *o = Some(dists[a].quantile(u));
                }
            }
            Rows::Trajectory { units, steps } => {
                let n = steps[0].len();
                out[0] = Some(units[r / n].clone());
                out[1] = Some(Value::Int((r % n) as i64));
                for (o, a) in out[2..].iter_mut().zip(steps) {
                    *o = Some(a[r % n].clone());
                }
            }
            Rows::Sobol { sample, dists } => {
                let mut u = vec![0.0; dists.len()];
                sample.unit_row_into(r as u64, &mut u);
                for ((o, d), u) in out.iter_mut().zip(dists).zip(u) {
                    *o = Some(d.quantile(u));
                }
            }
            Rows::Morris { design, dists } => {
                let mut u = vec![0.0; dists.len()];
                design.unit_row_into(r as u64, &mut u);
                for ((o, d), u) in out.iter_mut().zip(dists).zip(u) {
                    *o = Some(d.quantile(u));
                }
            }
        }
    }

    /// Row `r` as a vector.
    pub fn row(&self, r: usize) -> Vec<Option<Value>> {
        let mut out = vec![None; self.axes.len()];
        self.row_into(r, &mut out);
        out
    }
}

impl Design {
    /// Names of the axes this block sets.
    pub fn axis_names(&self) -> Vec<String> {
        match self {
            Design::Grid { axes } | Design::Zip { axes } => {
                axes.iter().map(|a| a.name.clone()).collect()
            }
            Design::List { axes, .. } => axes.clone(),
            Design::Random { axes, .. }
            | Design::Lhs { axes, .. }
            | Design::Sobol { axes, .. }
            | Design::Morris { axes, .. } => axes.iter().map(|a| a.name.clone()).collect(),
            Design::Trajectory { steps, .. } => [UNIT_AXIS, STEP_AXIS]
                .into_iter()
                .map(String::from)
                .chain(steps.iter().map(|a| a.name.clone()))
                .collect(),
        }
    }

    /// The kind as a spec writes it.
    pub fn kind(&self) -> &'static str {
        match self {
            Design::Grid { .. } => "grid",
            Design::Zip { .. } => "zip",
            Design::List { .. } => "list",
            Design::Random { .. } => "random",
            Design::Lhs { .. } => "lhs",
            Design::Trajectory { .. } => "trajectory",
            Design::Sobol { .. } => "sobol",
            Design::Morris { .. } => "morris",
        }
    }

    /// The sample of a `sobol` or `morris` design (None for the other kinds), or why its
    /// parameters are not a valid one.
    pub fn study(&self) -> Option<Result<Study, String>> {
        let study = match self {
            Design::Sobol { n, seed, second_order, axes, groups } => {
                saltelli::Sample::new(*n, group_of(axes, groups), *second_order, *seed)
                    .map(Study::Sobol)
            }
            Design::Morris { r, levels, seed, axes, groups } => {
                morris::Design::new(*r, *levels, group_of(axes, groups), *seed).map(Study::Morris)
            }
            _ => return None,
        };
        Some(study.map_err(|e| format!("`{}` design: {e}", self.kind())))
    }

    /// Checks what the spec reader checks and a stored spec could still get wrong: a valid
    /// sensitivity sample, equal step lengths of a trajectory.
    pub fn check(&self) -> Result<(), String> {
        if let Some(study) = self.study() {
            study?;
        }
        if let Design::Trajectory { units, steps } = self
            && (units.is_empty()
                || steps.is_empty()
                || steps
                    .iter()
                    .any(|a| a.values.is_empty() || a.values.len() != steps[0].values.len()))
        {
            return Err("`trajectory` design: needs units and steps of one non-zero length".into());
        }
        Ok(())
    }

    /// Number of rows without expanding.
    pub fn len(&self) -> usize {
        match self {
            Design::Grid { axes } => axes.iter().map(|a| a.values.len()).product(),
            Design::Zip { axes } => axes.first().map_or(0, |a| a.values.len()),
            Design::List { cases, .. } => cases.len(),
            Design::Random { n, .. } | Design::Lhs { n, .. } => *n,
            Design::Trajectory { units, steps } => {
                units.len() * steps.first().map_or(0, |a| a.values.len())
            }
            Design::Sobol { n, groups, second_order, .. } => {
                let per = if *second_order { 2 * groups.len() + 2 } else { groups.len() + 2 };
                (*n as usize).saturating_mul(per)
            }
            Design::Morris { r, groups, .. } => (*r as usize).saturating_mul(groups.len() + 1),
        }
    }

    /// Whether the block has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The block, ready to give rows. Deterministic: the same design always gives the same rows.
    pub fn expand(&self) -> Block {
        let axes = self.axis_names();
        let values = |a: &[AxisValues]| a.iter().map(|x| x.values.clone()).collect();
        let rows = match self {
            Design::Grid { axes } => Rows::Grid(values(axes)),
            Design::Zip { axes } => Rows::Zip(values(axes)),
            Design::List { cases, .. } => Rows::List(cases.clone()),
            Design::Random { n, seed, axes } => Rows::Random {
                n: *n,
                seed: *seed,
                dists: axes.iter().map(|a| a.dist.clone()).collect(),
            },
            Design::Lhs { n, seed, axes } => {
                // Axis by axis: a permutation of the strata, then n jitter draws (rows in order).
                let mut rng = Rng::new(*seed);
                let (mut perms, mut jitter_at) = (Vec::new(), Vec::new());
                for _ in axes {
                    perms.push(rng.permutation(*n));
                    jitter_at.push(rng.draws);
                    rng = Rng {
                        inner: SplitMix64(
                            seed.wrapping_add((rng.draws + *n as u64).wrapping_mul(GAMMA)),
                        ),
                        draws: rng.draws + *n as u64,
                    };
                }
                let dists = axes.iter().map(|a| a.dist.clone()).collect();
                Rows::Lhs { n: *n, seed: *seed, dists, perms, jitter_at }
            }
            Design::Trajectory { units, steps } => Rows::Trajectory {
                units: units.clone(),
                steps: steps.iter().map(|a| a.values.clone()).collect(),
            },
            Design::Sobol { axes, .. } | Design::Morris { axes, .. } => {
                let dists = axes.iter().map(|a| a.dist.clone()).collect();
                match self.study().expect("a sensitivity design").expect("checked by Design::check")
                {
                    Study::Sobol(sample) => Rows::Sobol { sample, dists },
                    Study::Morris(design) => Rows::Morris { design, dists },
                }
            }
        };
        Block { axes, rows }
    }
}

/// Evenly spaced values from `a` to `b` inclusive (`b` exact).
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![a],
        _ => (0..n)
            .map(|i| if i + 1 == n { b } else { a + (b - a) * i as f64 / (n - 1) as f64 })
            .collect(),
    }
}

/// Geometrically spaced values from `a` to `b` inclusive (both > 0; endpoints exact):
/// `10^(log10 a + i (log10 b - log10 a) / (n - 1))`.
pub fn logspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![a],
        _ => {
            let (la, lb) = (a.log10(), b.log10());
            (0..n)
                .map(|i| match i {
                    0 => a,
                    i if i + 1 == n => b,
                    i => 10f64.powf(la + (lb - la) * i as f64 / (n - 1) as f64),
                })
                .collect()
        }
    }
}

/// The case list of a spec: the product of the blocks times `repeats`.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Expanded blocks, first varies slowest.
    pub blocks: Vec<Block>,
    /// For each block and each of its axes, the index of the axis in the global axis list.
    pub axis_index: Vec<Vec<usize>>,
    /// Number of global axes.
    pub n_axes: usize,
    /// Noise repeats per parameter point (fastest-varying).
    pub repeats: u32,
    /// Master seed.
    pub master_seed: u64,
}

/// The parameters of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseParams {
    /// Position in the deterministic case order.
    pub index: u64,
    /// Repeat number in `0..repeats`.
    pub repeat: u32,
    /// Seed (see [`case_seed`]).
    pub seed: u64,
    /// One value per global axis; `None`: the base value.
    pub values: Vec<Option<Value>>,
}

impl Plan {
    /// Builds the plan; `axes` is the global axis order (names).
    pub fn new(designs: &[Design], axes: &[String], repeats: u32, master_seed: u64) -> Self {
        let blocks: Vec<Block> = designs.iter().map(Design::expand).collect();
        let axis_index = blocks
            .iter()
            .map(|b| {
                b.axes
                    .iter()
                    .map(|n| axes.iter().position(|a| a == n).expect("axis listed"))
                    .collect()
            })
            .collect();
        Plan { blocks, axis_index, n_axes: axes.len(), repeats: repeats.max(1), master_seed }
    }

    /// Number of cases.
    pub fn len(&self) -> u64 {
        self.blocks.iter().map(|b| b.len() as u64).product::<u64>() * u64::from(self.repeats)
    }

    /// Whether there are no cases.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The case index whose block rows are `rows` (one per block) and repeat `repeat`.
    pub fn index_of(&self, rows: &[usize], repeat: u32) -> u64 {
        let mut i = 0u64;
        for (b, &r) in self.blocks.iter().zip(rows) {
            i = i * b.len() as u64 + r as u64;
        }
        i * u64::from(self.repeats) + u64::from(repeat)
    }

    /// Case `index` (< len).
    pub fn case(&self, index: u64) -> CaseParams {
        let repeat = (index % u64::from(self.repeats)) as u32;
        let mut p = index / u64::from(self.repeats);
        let mut values = vec![None; self.n_axes];
        let mut row = Vec::new();
        for (b, block) in self.blocks.iter().enumerate().rev() {
            let n = block.len() as u64;
            row.clear();
            row.resize(block.axes.len(), None);
            block.row_into((p % n) as usize, &mut row);
            p /= n;
            for (k, v) in row.drain(..).enumerate() {
                values[self.axis_index[b][k]] = v;
            }
        }
        CaseParams { index, repeat, seed: case_seed(self.master_seed, index), values }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(v: &[f64]) -> Vec<Value> {
        v.iter().map(|&x| Value::Float(x)).collect()
    }

    #[test]
    fn grid_order_first_axis_slowest() {
        let d = Design::Grid {
            axes: vec![
                AxisValues { name: "a".into(), values: f(&[1.0, 2.0]) },
                AxisValues { name: "b".into(), values: f(&[10.0, 20.0, 30.0]) },
            ],
        };
        let b = d.expand();
        assert_eq!(b.len(), 6);
        let pairs: Vec<(f64, f64)> = (0..6)
            .map(|i| b.row(i))
            .map(|r| {
                (r[0].as_ref().unwrap().as_f64().unwrap(), r[1].as_ref().unwrap().as_f64().unwrap())
            })
            .collect();
        assert_eq!(
            pairs,
            vec![(1.0, 10.0), (1.0, 20.0), (1.0, 30.0), (2.0, 10.0), (2.0, 20.0), (2.0, 30.0)]
        );
    }

    #[test]
    fn product_of_blocks_and_repeats() {
        let g =
            Design::Grid { axes: vec![AxisValues { name: "a".into(), values: f(&[1.0, 2.0]) }] };
        let z = Design::Zip {
            axes: vec![
                AxisValues { name: "b".into(), values: f(&[5.0, 6.0, 7.0]) },
                AxisValues { name: "c".into(), values: f(&[8.0, 9.0, 10.0]) },
            ],
        };
        let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let plan = Plan::new(&[g, z], &names, 2, 7);
        assert_eq!(plan.len(), 2 * 3 * 2);
        let c = plan.case(0);
        assert_eq!(
            c.values,
            vec![Some(Value::Float(1.0)), Some(Value::Float(5.0)), Some(Value::Float(8.0))]
        );
        assert_eq!(plan.case(1).values, c.values, "repeats vary fastest");
        assert_eq!(plan.case(1).repeat, 1);
        assert_ne!(plan.case(1).seed, c.seed);
        assert_eq!(plan.case(2).values[1], Some(Value::Float(6.0)));
        assert_eq!(plan.case(6).values[0], Some(Value::Float(2.0)));
        assert_eq!(plan.case(11).values[2], Some(Value::Float(10.0)));
        assert_eq!(plan.case(3).seed, case_seed(7, 3));
    }

    #[test]
    fn random_and_lhs_are_reproducible_and_stratified() {
        let axes = vec![
            AxisDist { name: "u".into(), dist: Dist::Uniform([0.0, 1.0]) },
            AxisDist { name: "k".into(), dist: Dist::Loguniform([1e9, 1e11]) },
        ];
        let lhs = Design::Lhs { n: 50, seed: 42, axes: axes.clone() };
        assert_eq!(lhs.expand(), lhs.expand());
        let other = Design::Lhs { n: 50, seed: 43, axes: axes.clone() };
        assert_ne!(lhs.expand(), other.expand());
        // Each of the 50 strata of `u` holds exactly one point.
        let b = lhs.expand();
        let mut strata: Vec<usize> = (0..50)
            .map(|i| (b.row(i)[0].as_ref().unwrap().as_f64().unwrap() * 50.0).floor() as usize)
            .collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..50).collect::<Vec<_>>());
        let rnd = Design::Random { n: 20, seed: 1, axes };
        let rows: Vec<_> = (0..20).map(|i| rnd.expand().row(i)).collect();
        for r in &rows {
            let k = r[1].as_ref().unwrap().as_f64().unwrap();
            assert!((1e9..1e11).contains(&k), "{k}");
        }
    }

    /// The rows as the eager expansion of the first gearsim release drew them: sequential draws
    /// of one SplitMix64 stream. The lazy rows must be these, bit for bit.
    fn eager(d: &Design) -> Vec<Vec<Option<Value>>> {
        match d {
            Design::Random { n, seed, axes } => {
                let mut rng = SplitMix64(*seed);
                (0..*n)
                    .map(|_| axes.iter().map(|a| Some(a.dist.quantile(rng.next_f64()))).collect())
                    .collect()
            }
            Design::Lhs { n, seed, axes } => {
                let mut rng = Rng::new(*seed);
                let cols: Vec<Vec<Value>> = axes
                    .iter()
                    .map(|a| {
                        let perm = rng.permutation(*n);
                        perm.iter()
                            .map(|&s| a.dist.quantile((f64::from(s) + rng.next_f64()) / *n as f64))
                            .collect()
                    })
                    .collect();
                (0..*n).map(|i| cols.iter().map(|c| Some(c[i].clone())).collect()).collect()
            }
            _ => unreachable!(),
        }
    }

    #[test]
    fn lazy_rows_are_the_sequential_draws() {
        let mut rng = SplitMix64(99);
        for k in 0..1000 {
            assert_eq!(draw_at(99, k), rng.next_u64(), "draw {k}");
        }
        let axes = vec![
            AxisDist { name: "u".into(), dist: Dist::Uniform([0.0, 1.0]) },
            AxisDist { name: "n".into(), dist: Dist::Normal([0.0, 2.0]) },
            AxisDist { name: "i".into(), dist: Dist::Int([-5, 5]) },
        ];
        for d in [
            Design::Random { n: 37, seed: 5, axes: axes.clone() },
            Design::Lhs { n: 37, seed: 5, axes: axes.clone() },
            Design::Lhs { n: 1, seed: 8, axes },
        ] {
            let b = d.expand();
            let want = eager(&d);
            let got: Vec<_> = (0..d.len()).map(|i| b.row(i)).collect();
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "{d:?}");
        }
    }

    /// A trajectory's rows are its units in turn, each through every step: the rows the eager
    /// expansion (a `list` of unit x step rows) gave, computed from the row number.
    #[test]
    fn trajectory_rows_are_unit_after_unit_through_every_step() {
        let units = vec![Value::Int(4), Value::Int(9), Value::Int(2)];
        let steps = vec![
            AxisValues { name: "defect_size".into(), values: f(&[0.0, 0.3, 0.6, 0.9]) },
            AxisValues { name: "gap_m".into(), values: f(&[1e-5, 2e-5, 3e-5, 4e-5]) },
        ];
        let d = Design::Trajectory { units: units.clone(), steps: steps.clone() };
        assert_eq!(d.axis_names(), ["unit", "trajectory_step", "defect_size", "gap_m"]);
        let b = d.expand();
        assert_eq!((b.len(), d.len()), (12, 12));
        let mut eager = Vec::new();
        for u in &units {
            for k in 0..4 {
                let mut row = vec![Some(u.clone()), Some(Value::Int(k as i64))];
                row.extend(steps.iter().map(|a| Some(a.values[k].clone())));
                eager.push(row);
            }
        }
        assert_eq!((0..12).map(|r| b.row(r)).collect::<Vec<_>>(), eager);
    }

    /// A `sobol` block's rows are its Saltelli sample's rows mapped through each factor's
    /// distribution, and the study it gives back is that sample.
    #[test]
    fn sobol_rows_are_the_saltelli_sample_through_the_distributions() {
        let axes = vec![
            AxisDist { name: "a".into(), dist: Dist::Uniform([2.0, 4.0]) },
            AxisDist { name: "b".into(), dist: Dist::Int([1, 3]) },
            AxisDist { name: "c".into(), dist: Dist::Truncnormal([0.0, 1.0, -0.5, 2.0]) },
        ];
        let groups = vec![
            FactorGroup { name: "a".into(), axes: vec!["a".into()] },
            FactorGroup { name: "bc".into(), axes: vec!["b".into(), "c".into()] },
        ];
        let d = Design::Sobol {
            n: 16,
            seed: 5,
            second_order: true,
            axes: axes.clone(),
            groups: groups.clone(),
        };
        assert_eq!(d.len(), 16 * 6);
        let Some(Ok(Study::Sobol(sample))) = d.study() else { panic!("a sobol study") };
        assert_eq!(sample.layout.groups, 2);
        let b = d.expand();
        let mut u = [0.0; 3];
        for r in 0..d.len() {
            sample.unit_row_into(r as u64, &mut u);
            let want: Vec<Option<Value>> =
                axes.iter().zip(u).map(|(a, u)| Some(a.dist.quantile(u))).collect();
            assert_eq!(b.row(r), want, "row {r}");
        }
        let x = b.row(7);
        let c = x[2].as_ref().unwrap().as_f64().unwrap();
        assert!((-0.5..=2.0).contains(&c), "{c}");
        // A bad stored sample is an error, not a panic.
        let bad = Design::Sobol { n: 12, seed: 5, second_order: true, axes, groups };
        assert!(bad.check().unwrap_err().contains("N = 12"));
    }

    #[test]
    fn morris_rows_are_grid_levels_of_the_quantiles() {
        let axes = vec![
            AxisDist { name: "a".into(), dist: Dist::Uniform([0.0, 3.0]) },
            AxisDist { name: "b".into(), dist: Dist::Loguniform([1.0, 1000.0]) },
        ];
        let groups = axes
            .iter()
            .map(|a| FactorGroup { name: a.name.clone(), axes: vec![a.name.clone()] })
            .collect();
        let d = Design::Morris { r: 5, levels: 4, seed: 1, axes, groups };
        assert_eq!(d.len(), 15);
        let b = d.expand();
        for r in 0..15 {
            let row = b.row(r);
            let a = row[0].as_ref().unwrap().as_f64().unwrap();
            let l = row[1].as_ref().unwrap().as_f64().unwrap().log10();
            assert!([0.0, 1.0, 2.0, 3.0].contains(&a), "{a}");
            assert!([0.0, 1.0, 2.0, 3.0].iter().any(|x| (x - l).abs() < 1e-12), "{l}");
        }
    }

    #[test]
    fn generators() {
        assert_eq!(linspace(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(logspace(1e9, 1e11, 3), vec![1e9, 1e10, 1e11]);
        assert_eq!(linspace(2.0, 3.0, 1), vec![2.0]);
    }

    #[test]
    fn normal_quantiles() {
        assert!(inverse_normal_cdf(0.5).abs() < 1e-12);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_984_540_054).abs() < 1e-8);
        assert!((inverse_normal_cdf(0.001) + 3.090_232_306_167_813_5).abs() < 1e-8);
        let d = Dist::Int([1, 3]);
        assert_eq!(d.quantile(0.0), Value::Int(1));
        assert_eq!(d.quantile(0.999_999), Value::Int(3));
    }
}
