//! Morris's elementary-effects screening (Morris 1991), with groups of factors (Campolongo,
//! Cariboni and Saltelli 2007): the design and the indices mu*, mu and sigma.
//!
//! The design is `r` trajectories on a `p`-level grid of the unit hypercube ({0, 1/(p-1),
//! ..., 1}, p even), each of `k + 1` points for `k` groups. The trajectories are Morris's
//! own random ones (not an optimised selection such as Campolongo's): trajectory `t` draws,
//! from a stream of its own keyed by `(seed, t)`, a base point `x*` with every coordinate on
//! one of the lower `p/2` levels, a direction per factor and an order of the groups; its
//! point `s` has moved the first `s` groups of that order by the step `delta = p / (2 (p -
//! 1))`: up from `x*` for a factor whose direction is up, down from `x* + delta` otherwise,
//! so every point stays on the grid. A point is computed from its number alone.
//!
//! A group's elementary effect in a trajectory is `(y_after - y_before) / delta` times the
//! direction of the factor (per unit of the factor's range in the unit cube, as SALib).
//! mu* is the mean of the effects' absolute values, mu their mean and sigma their standard
//! deviation (n - 1); for a group of several factors, whose directions differ, mu is the mean
//! over its factors of their signed means and sigma is not defined (SALib's convention). The
//! interval of mu* is a percentile bootstrap over the trajectories. A trajectory with a missing
//! output is dropped whole and counted.

use gearsim_core::rng::{SplitMix64, Xoshiro256StarStar, mix64};

use crate::SensitivityError;
use crate::indices::{Estimate, Options, below, interval};
use crate::saltelli::check_groups;

/// A Morris design: `r` trajectories on a `levels`-level grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Trajectories.
    pub r: u64,
    /// Grid levels p (even, at least 2).
    pub levels: u32,
    /// Seed of the trajectories.
    pub seed: u64,
    /// The group of each factor.
    group_of: Vec<usize>,
    /// Number of groups k.
    groups: usize,
}

/// One trajectory: its base levels, directions and group order.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Base point `x*` of each factor, as a level in `0..p/2`.
    pub base: Vec<u32>,
    /// Whether each factor moves up (from `x*`) or down (from `x* + delta`).
    pub up: Vec<bool>,
    /// The groups in the order they move.
    pub order: Vec<usize>,
}

impl Design {
    /// The design of `r` (>= 2) trajectories on `levels` (even, >= 2) levels for factors whose
    /// groups are `group_of`.
    pub fn new(
        r: u64,
        levels: u32,
        group_of: Vec<usize>,
        seed: u64,
    ) -> Result<Self, SensitivityError> {
        if r < 2 {
            return Err(SensitivityError::Trajectories { r });
        }
        if levels < 2 || !levels.is_multiple_of(2) {
            return Err(SensitivityError::Levels { levels });
        }
        let groups = check_groups(&group_of)?;
        Ok(Design { r, levels, seed, group_of, groups })
    }

    /// Number of groups k.
    pub fn groups(&self) -> usize {
        self.groups
    }

    /// The group of each factor.
    pub fn group_of(&self) -> &[usize] {
        &self.group_of
    }

    /// The step `p / (2 (p - 1))`.
    pub fn delta(&self) -> f64 {
        f64::from(self.levels) / (2.0 * f64::from(self.levels - 1))
    }

    /// Points per trajectory, `k + 1`.
    pub fn points_per_trajectory(&self) -> usize {
        self.groups + 1
    }

    /// Number of points, `r (k + 1)`.
    pub fn len(&self) -> u64 {
        self.r * self.points_per_trajectory() as u64
    }

    /// Whether the design has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Trajectory `t`.
    pub fn trajectory(&self, t: u64) -> Trajectory {
        let mut rng = SplitMix64(mix64(self.seed ^ mix64(t ^ 0x3077_1551_0000_0000)));
        let mut below = |n: u64| {
            let zone = u64::MAX - u64::MAX % n;
            loop {
                let x = rng.next_u64();
                if x < zone {
                    return x % n;
                }
            }
        };
        let half = u64::from(self.levels / 2);
        let base = self.group_of.iter().map(|_| below(half) as u32).collect();
        let up = self.group_of.iter().map(|_| below(2) == 1).collect();
        let mut order: Vec<usize> = (0..self.groups).collect();
        for i in (1..self.groups).rev() {
            order.swap(i, below(i as u64 + 1) as usize);
        }
        Trajectory { base, up, order }
    }

    /// Point `row` (< len) in [0, 1]^D, into `out` (D long).
    pub fn unit_row_into(&self, row: u64, out: &mut [f64]) {
        let per = self.points_per_trajectory() as u64;
        let (t, s) = (row / per, (row % per) as usize);
        let tr = self.trajectory(t);
        let step = f64::from(self.levels - 1);
        let moved: Vec<bool> = {
            let mut m = vec![false; self.groups];
            tr.order[..s].iter().for_each(|&g| m[g] = true);
            m
        };
        for (i, o) in out.iter_mut().enumerate() {
            let high = moved[self.group_of[i]] == tr.up[i];
            let level = tr.base[i] + if high { self.levels / 2 } else { 0 };
            *o = f64::from(level) / step;
        }
    }
}

/// The Morris indices of one output.
#[derive(Debug, Clone, PartialEq)]
pub struct MorrisIndices {
    /// Trajectories whose every point has an output.
    pub trajectories_used: u64,
    /// Trajectories dropped for a missing output.
    pub trajectories_dropped: u64,
    /// mu* per group, with its interval.
    pub mu_star: Vec<Estimate>,
    /// mu per group.
    pub mu: Vec<f64>,
    /// sigma per group (NaN for a group of several factors).
    pub sigma: Vec<f64>,
}

/// The Morris indices of output `y` (one value per point of `design`, NaN where missing).
pub fn morris_indices(
    design: &Design,
    y: &[f64],
    opts: &Options,
) -> Result<MorrisIndices, SensitivityError> {
    opts.check()?;
    if y.len() as u64 != design.len() {
        return Err(SensitivityError::Outputs { got: y.len() as u64, want: design.len() });
    }
    let (k, per, delta) = (design.groups, design.points_per_trajectory(), design.delta());
    let members: Vec<Vec<usize>> = (0..k)
        .map(|g| (0..design.group_of.len()).filter(|&i| design.group_of[i] == g).collect())
        .collect();
    // Per kept trajectory and group: the unsigned effect and the mean sign of its factors.
    let mut effects: Vec<(f64, f64)> = Vec::new();
    for (t, ys) in y.chunks_exact(per).enumerate() {
        if !ys.iter().all(|v| v.is_finite()) {
            continue;
        }
        let tr = design.trajectory(t as u64);
        let mut row = vec![(0.0, 0.0); k];
        for (s, &g) in tr.order.iter().enumerate() {
            let d = (ys[s + 1] - ys[s]) / delta;
            let sign = members[g].iter().map(|&i| if tr.up[i] { 1.0 } else { -1.0 }).sum::<f64>()
                / members[g].len() as f64;
            row[g] = (d, sign);
        }
        effects.extend(row);
    }
    let used = (effects.len() / k.max(1)) as u64;
    let mut out = MorrisIndices {
        trajectories_used: used,
        trajectories_dropped: design.r - used,
        mu_star: vec![Estimate::UNDEFINED; k],
        mu: vec![f64::NAN; k],
        sigma: vec![f64::NAN; k],
    };
    if used < 2 {
        return Ok(out);
    }
    let at = |t: usize, g: usize| effects[t * k + g];
    let n = used as f64;
    let mu_star: Vec<f64> =
        (0..k).map(|g| (0..used as usize).map(|t| at(t, g).0.abs()).sum::<f64>() / n).collect();
    let largest = mu_star.iter().copied().fold(0.0, f64::max);
    let mut rng = Xoshiro256StarStar::seed_from_u64(mix64(opts.seed ^ 0xB007_5742_0000_0002));
    let mut boot = vec![0.0; opts.resamples * k];
    for r in 0..opts.resamples {
        for _ in 0..used {
            let t = below(&mut rng, used) as usize;
            for g in 0..k {
                boot[r * k + g] += at(t, g).0.abs() / n;
            }
        }
    }
    for g in 0..k {
        out.mu[g] = (0..used as usize).map(|t| at(t, g).0 * at(t, g).1).sum::<f64>() / n;
        if members[g].len() == 1 {
            let ee: Vec<f64> = (0..used as usize).map(|t| at(t, g).0 * at(t, g).1).collect();
            let m = out.mu[g];
            out.sigma[g] = (ee.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        }
        let (lo, hi) = interval(boot.iter().skip(g).step_by(k).copied(), opts.confidence);
        let v = mu_star[g];
        out.mu_star[g] =
            Estimate { value: v, lo, hi, converged: opts.converged(v, lo, hi, largest) };
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outputs(d: &Design, f: &dyn Fn(&[f64]) -> f64) -> Vec<f64> {
        let mut x = vec![0.0; d.group_of().len()];
        (0..d.len())
            .map(|r| {
                d.unit_row_into(r, &mut x);
                f(&x)
            })
            .collect()
    }

    /// Every trajectory moves each group once, by exactly delta, along the grid.
    #[test]
    fn trajectories_move_each_group_once_by_delta_on_the_grid() {
        let d = Design::new(30, 6, vec![0, 1, 1, 2, 3], 5).unwrap();
        let (mut a, mut b) = (vec![0.0; 5], vec![0.0; 5]);
        for t in 0..30 {
            let mut moved = Vec::new();
            for s in 0..4 {
                d.unit_row_into(t * 5 + s, &mut a);
                d.unit_row_into(t * 5 + s + 1, &mut b);
                for x in a.iter().chain(&b) {
                    let l = x * 5.0;
                    assert!((0.0..=1.0).contains(x) && (l - l.round()).abs() < 1e-12, "{x}");
                }
                let changed: Vec<usize> = (0..5).filter(|&i| a[i] != b[i]).collect();
                assert!(changed.iter().all(|&i| ((a[i] - b[i]).abs() - d.delta()).abs() < 1e-12));
                let g: Vec<usize> = changed.iter().map(|&i| d.group_of()[i]).collect();
                assert!(!g.is_empty() && g.iter().all(|&x| x == g[0]), "{changed:?}");
                assert_eq!(changed.len(), if g[0] == 1 { 2 } else { 1 });
                moved.push(g[0]);
            }
            moved.sort_unstable();
            assert_eq!(moved, vec![0, 1, 2, 3]);
        }
    }

    /// For a linear function every elementary effect is its coefficient (in unit-cube units):
    /// mu = mu* = |c| exactly and sigma = 0; a grouped pair of factors moves together.
    #[test]
    fn a_linear_function_has_its_coefficients_as_effects() {
        let c = [2.0, -3.0, 0.5, 0.0];
        let d = Design::new(12, 4, vec![0, 1, 2, 3], 9).unwrap();
        let y = outputs(&d, &|x| c.iter().zip(x).map(|(c, x)| c * x).sum());
        let r = morris_indices(&d, &y, &Options::default()).unwrap();
        for g in 0..4 {
            assert!((r.mu[g] - c[g]).abs() < 1e-12, "{:?}", r.mu);
            assert!((r.mu_star[g].value - c[g].abs()).abs() < 1e-12);
            assert!(r.sigma[g].abs() < 1e-12);
        }
        // An interaction: y = x0 x1 gives sigma > 0 for both.
        let y = outputs(&d, &|x| x[0] * x[1]);
        let r = morris_indices(&d, &y, &Options::default()).unwrap();
        assert!(r.sigma[0] > 0.05 && r.sigma[1] > 0.05 && r.mu_star[2].value == 0.0);
    }

    #[test]
    fn a_trajectory_with_a_missing_output_is_dropped() {
        let d = Design::new(10, 4, vec![0, 1], 1).unwrap();
        let mut y = outputs(&d, &|x| x[0] + 2.0 * x[1]);
        y[4] = f64::NAN;
        let r = morris_indices(&d, &y, &Options::default()).unwrap();
        assert_eq!((r.trajectories_used, r.trajectories_dropped), (9, 1));
        assert!((r.mu[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bad_designs_are_errors() {
        assert!(Design::new(10, 3, vec![0], 0).unwrap_err().to_string().contains("3"));
        assert!(Design::new(1, 4, vec![0], 0).is_err());
        assert!(Design::new(4, 4, vec![1], 0).is_err());
    }
}
