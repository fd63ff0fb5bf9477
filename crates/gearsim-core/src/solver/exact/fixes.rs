//! The manufacturing scatter's stiffness fixes: a tooth whose scattered bending stiffness
//! differs from its class's is advanced with its own (its own propagator, `teeth`), and what
//! the class's exact system then gets wrong is applied as impulses at each kick. The fixes are
//! cut into runs of consecutive teeth of one gear and class, whose sums are taken in registers.

use std::ops::Range;

use super::teeth::OwnStates;
use super::train::Train;
use crate::model::Model;

/// The stiffness fixes: a tooth whose bending stiffness `k_i` the manufacturing scatter moved
/// off its class's `k_c` by `dk`. Its own state `w_i` is advanced exactly with `k_i` (its own
/// `ToothProp`, `teeth`), so it rings at its own frequency and a load deflects it by exactly
/// `F / k_i`; the class's exact system carries `y` and `W` with `k_c`. What that leaves out is
/// applied as impulses at each kick, like a contact: `-dk y` on `w_i` (`y`, the class's
/// answer to the rim's acceleration, is a fraction of a micrometre), `-dk u_i` on the class's
/// `W'`, and its reaction `R dk u_i` on the hub. The scatter is a few percent of k, so these
/// explicit parts are second order in the step and small. Its gear and class are its
/// [`FixRun`]'s, and so is its tooth. One column per quantity, a fix's entry in each: the
/// kicks are added to the teeth's own rates as slices.
#[derive(Default)]
struct StiffnessFixes {
    /// Scattered minus class stiffness \[N/m\].
    dk: Vec<f64>,
    /// The half-step velocity kicks of the latest evaluation on the teeth's own states
    /// \[m/s\]: `-dk y h / m` through the tooth's impulse filter. Both half kicks of a
    /// sub-step apply the same, so they are formed once, at the evaluation.
    kick_own: Vec<f64>,
    /// The correction forces `dk u_i` of the latest evaluation \[N\], which the run sums.
    force: Vec<f64>,
}

/// Consecutive fixes of one gear and tooth class on consecutive teeth: they read one `y`,
/// kick one `W'` and load one hub. One sum of its correction forces gives both (its class's
/// `W'` kick, its hub's reaction), taken in four interleaved partial sums ([`sum4`]). Its
/// teeth (and their propagators, see [`OwnStates::props_follow`]) being consecutive, a run
/// reads and kicks their own states as slices, with no index to look up or bounds check per
/// fix.
pub(super) struct FixRun {
    /// Index into the tooth classes (its gear, its chain and `y`'s place in it).
    pub class: usize,
    /// Index of its first fix; its fixes follow, one a tooth.
    first_fix: usize,
    /// The global teeth of its fixes, in the same order.
    pub teeth: Range<usize>,
    /// The half-step kick of the latest evaluation on its class's `W'`: `-h / m sum dk u_i`
    /// \[m/s\].
    kick_class: f64,
}

impl FixRun {
    /// Its fixes' indices (as many as its teeth).
    pub fn fixes(&self) -> Range<usize> {
        self.first_fix..self.first_fix + self.teeth.len()
    }
}

/// Every stiffness fix of the model, in gear and tooth order, and their runs.
pub(super) struct Fixes {
    fixes: StiffnessFixes,
    runs: Vec<FixRun>,
}

impl Fixes {
    /// Every tooth of `model` whose scattered stiffness differs from its class's (each global
    /// tooth's class in `tooth_class`), cut into runs where `own` lays consecutive teeth's
    /// propagators out consecutively.
    pub fn new(model: &Model, tooth_class: &[usize], own: &OwnStates) -> Self {
        let (mut fixes, mut runs) = (StiffnessFixes::default(), Vec::<FixRun>::new());
        for (gi, g) in model.gears.iter().enumerate() {
            let first = crate::solver::first_tooth(model, gi);
            let pairs = g.tooth_stiffness_n_m.iter().zip(g.unscattered_stiffness_n_m());
            for (t, (&k, &k_class)) in pairs.enumerate().filter(|(_, (k, c))| k != c) {
                let (tooth, class) = (first + t, tooth_class[first + t]);
                let i = fixes.dk.len();
                fixes.dk.push(k - k_class);
                fixes.kick_own.push(0.0);
                fixes.force.push(0.0);
                match runs.last_mut() {
                    Some(r)
                        if r.class == class
                            && r.teeth.end == tooth
                            && own.props_follow(tooth - 1) =>
                    {
                        r.teeth.end = tooth + 1;
                    }
                    _ => runs.push(FixRun {
                        class,
                        first_fix: i,
                        teeth: tooth..tooth + 1,
                        kick_class: 0.0,
                    }),
                }
            }
        }
        Self { fixes, runs }
    }

    /// A stiffness fix reads and kicks its tooth at every evaluation: holds them all, for
    /// good, run by run.
    pub fn hold(&self, own: &mut OwnStates) {
        for run in &self.runs {
            own.pin_run(run.teeth.clone());
        }
    }

    /// Number of fixes.
    #[cfg(test)]
    pub fn count(&self) -> usize {
        self.fixes.dk.len()
    }

    /// The runs, in order.
    #[cfg(test)]
    pub fn runs(&self) -> &[FixRun] {
        &self.runs
    }

    /// The scatter's stiffness corrections at the current deflections, and their hub
    /// reactions added to `hub_torque` \[N m\], per gear; their kicks for half a step `h`
    /// \[s\] at sub-cycling `level` (the step's kicks read them).
    #[inline]
    pub fn evaluate(&mut self, train: &Train, hub_torque: &mut [f64], h: f64, level: usize) {
        let StiffnessFixes { dk, kick_own, force } = &mut self.fixes;
        for run in &mut self.runs {
            let c = &train.classes[run.class];
            // The teeth are held: their own states are current.
            let y = train.chains[c.chain].x[c.base];
            let inv_m = h / train.gears[c.gear].m;
            let own_w = train.own.held_w_run(run.teeth.clone());
            let filters = train.own.filter_run(run.teeth.clone(), level);
            let fixes = run.fixes();
            let kicks = kick_own[fixes.clone()].iter_mut().zip(&mut force[fixes.clone()]);
            for (((&dk, &w), &filter), (own, force)) in
                dk[fixes.clone()].iter().zip(own_w).zip(filters).zip(kicks)
            {
                (*own, *force) = correction(dk, y, w, inv_m, filter);
            }
        }
        self.add_reactions(train, hub_torque, h);
    }

    /// A sub-step's drift of the fixed teeth with what the fixes do around it, in one pass a
    /// run: the first half kick's corrections on their own states (which [`Self::half_kick`]
    /// with `teeth: false` left out), the drift over a sub-step of `level`, and the
    /// corrections at the drifted state for half a step `h` \[s\] (what [`Self::evaluate`]
    /// would form from it). The chains must have drifted already (it reads their `y`); the
    /// evaluation that follows adds the reactions ([`Self::add_reactions`]). The same bits as
    /// the three apart.
    #[inline]
    pub fn kick_drift(&mut self, train: &mut Train, h: f64, level: usize) {
        let StiffnessFixes { dk, kick_own, force } = &mut self.fixes;
        let Train { chains, classes, gears, own, .. } = train;
        for run in &self.runs {
            let c = &classes[run.class];
            let y = chains[c.chain].x[c.base];
            let inv_m = h / gears[c.gear].m;
            let fixes = run.fixes();
            let (dk, kick_own, force) =
                (&dk[fixes.clone()], &mut kick_own[fixes.clone()], &mut force[fixes]);
            own.kick_drift_run(run.teeth.clone(), level, kick_own, dk, force, |w, filter, dk| {
                correction(dk, y, w, inv_m, filter)
            });
        }
    }

    /// The hub reactions of the latest corrections, added to `hub_torque` \[N m\], and
    /// their kicks on the classes' `W'` for half a step `h` \[s\]: one sum a run.
    #[inline]
    pub fn add_reactions(&mut self, train: &Train, hub_torque: &mut [f64], h: f64) {
        for run in &mut self.runs {
            let c = &train.classes[run.class];
            let gear = &train.gears[c.gear];
            let sum = sum4(&self.fixes.force[run.fixes()]);
            hub_torque[c.gear] += gear.r * sum;
            run.kick_class = -sum * (h / gear.m);
        }
    }

    /// Half a step of the latest evaluation's corrections: summed over each run, on its
    /// class's `W'`, and, with `teeth`, on each tooth's own state (a sub-step's first half
    /// kick leaves those to [`Self::kick_drift`]).
    #[inline]
    pub fn half_kick(&self, train: &mut Train, teeth: bool) {
        for run in &self.runs {
            let c = &train.classes[run.class];
            train.chains[c.chain].x[c.base + 3] += run.kick_class;
            if teeth {
                train.own.kick_run(run.teeth.clone(), &self.fixes.kick_own[run.fixes()]);
            }
        }
    }
}

/// A fix's half-step kick on its tooth's own state \[m/s\], `-dk y h / m` through the
/// tooth's impulse filter (`inv_m` is `h / m`), and its correction force `dk u_i` \[N\].
#[inline(always)]
fn correction(dk: f64, y: f64, w: f64, inv_m: f64, filter: f64) -> (f64, f64) {
    (-dk * y * inv_m * filter, dk * (y + w))
}

/// The sum of `xs` in four interleaved partial sums, `((s0 + s1) + (s2 + s3))` and then the
/// tail in order. A sum in one register waits at every term for the addition before it; four
/// independent ones overlap (with the run's two sums made one, a `rig` case with scatter runs
/// in about 0.93 of the time). Its rounding errors are of the size of the sum in order's,
/// but not the same ones.
#[inline]
fn sum4(xs: &[f64]) -> f64 {
    let mut chunks = xs.chunks_exact(4);
    let mut s = [0.0f64; 4];
    for c in &mut chunks {
        s[0] += c[0];
        s[1] += c[1];
        s[2] += c[2];
        s[3] += c[3];
    }
    chunks.remainder().iter().fold((s[0] + s[1]) + (s[2] + s[3]), |acc, x| acc + x)
}

#[cfg(test)]
mod tests {
    use super::sum4;

    #[test]
    fn sum4_is_the_sum_in_its_order() {
        // Integers below 2^53 add exactly in any order: the partial sums must cover every
        // term once, whatever the length's remainder.
        for n in 0..13 {
            let xs: Vec<f64> = (0..n).map(|i| f64::from(1u32 << i)).collect();
            assert_eq!(sum4(&xs), f64::from((1u32 << n) - 1), "{n} terms");
        }
        // The order: (1 - 1e16) + (1e16 + 1) loses both ones (the spacing at 1e16 is 2); the
        // sum in order, ((1 - 1e16) + 1e16) + 1, keeps the last.
        let xs = [1.0, -1e16, 1e16, 1.0];
        assert_eq!(xs.iter().sum::<f64>(), 1.0);
        assert_eq!(sum4(&xs), 0.0);
    }
}
