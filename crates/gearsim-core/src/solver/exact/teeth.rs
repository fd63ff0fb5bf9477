//! The teeth's own states `w_i` of the exact-split integrator (see `exact`), advanced only
//! where they are needed.
//!
//! Of the paper's 100 teeth at most a dozen are in a contact zone at a time; the others ring
//! freely, and a free tooth's own state obeys `m w'' + c w' + k w = 0`, whose propagator over
//! any duration has a closed form. So a tooth is *held* (advanced every sub-step, like the
//! chains) while something needs it every sub-step: a contact zone it is in, a signal that
//! samples it, a stiffness correction of the manufacturing scatter. Otherwise it is *lazy*: its
//! state is kept at the sub-step clock tick it was released, and is carried to the present by
//! the closed form when it is held again or read.
//!
//! What the power ledger needs of every tooth each step, `sum_i (y' + w_i')^2`, comes for the
//! lazy teeth from their first and second moments, kept per class and advanced by the class's
//! propagator (`M1 <- P M1`, `M2 <- P M2 P^T`): O(1) per class instead of O(teeth). A run
//! that keeps no ledger (a sweep case) drops them ([`OwnStates::forgo_moments`]).
//!
//! Against advancing every tooth every sub-step (the eager path) this changes only rounding:
//! the closed form and the product of per-step propagators agree within a relative 1e-12 of
//! the tooth's free ringing after 20,000 steps (unit test). The impulses, which are where the
//! dynamics couple, are applied to held teeth only, exactly as before.

use std::ops::Range;

use nalgebra::DMatrix;

use super::subcycling::LEVELS;

/// How a tooth's own state is advanced over the sub-steps of each level, and over any duration
/// when it is lazy.
pub(super) struct ToothProp {
    /// The full step \[s\]; level `l` sub-steps it into `2^l`.
    dt: f64,
    /// Bending stiffness \[N/m\], damping \[N s/m\] and mass \[kg\].
    k: f64,
    c: f64,
    m: f64,
    /// [`underdamped`] of them, derived once: the divergence check reads it for every lazy
    /// tooth, and a lazy tooth's catch-up too.
    free: Option<(f64, f64)>,
}

impl ToothProp {
    pub fn new(k: f64, c: f64, m: f64, dt: f64) -> Self {
        Self { dt, k, c, m, free: underdamped(k, c, m) }
    }

    /// Its propagator and impulse filter over a sub-step of `level` (tabulated once by
    /// [`OwnStates::new`]).
    fn sub_step(&self, level: usize) -> SubStep {
        let h = self.dt / (1u64 << level) as f64;
        let prop = exp_2x2(self.k, self.c, self.m, h);
        SubStep { prop, filter: impulse_filter(self.k, self.m, &prop, h) }
    }

    /// The propagator over `h` \[s\], in closed form for an underdamped tooth.
    fn over(&self, h: f64) -> [f64; 4] {
        propagator(self.k, self.c, self.m, self.free, h)
    }

    /// The square of a bound on `|w|` at any time after the free state `(w, w')`: of the
    /// amplitude `sqrt(w^2 + ((w' + sigma w) / w_d)^2)` of the damped oscillation
    /// `e^(-sigma t) (w cos w_d t + (w' + sigma w) / w_d sin w_d t)`. `None` unless
    /// underdamped. Squared, as its one use compares it with a limit: no `hypot` call (1.5 %
    /// of a sweep case), and a square too large for a double is infinite, which no limit
    /// clears.
    fn amplitude_bound_squared(&self, (w, wd): (f64, f64)) -> Option<f64> {
        self.free.map(|(sigma, w_d)| {
            let v = (wd + sigma * w) / w_d;
            w * w + v * v
        })
    }
}

/// The decay rate `sigma = c / 2m` and damped frequency `w_d` \[1/s\] of
/// `m w'' + c w' + k w = 0`, when it is underdamped.
fn underdamped(k: f64, c: f64, m: f64) -> Option<(f64, f64)> {
    let sigma = 0.5 * c / m;
    let wd2 = k / m - sigma * sigma;
    (wd2 > 0.0).then(|| (sigma, wd2.sqrt()))
}

fn exp_2x2(k: f64, c: f64, m: f64, dt: f64) -> [f64; 4] {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]) * dt;
    let e = a.exp();
    [e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]]
}

/// `exp(A h)` of `m w'' + c w' + k w = 0`, row-major, given its [`underdamped`] `free`: the
/// damped cosine and sine of an underdamped oscillator, the matrix exponential otherwise.
fn propagator(k: f64, c: f64, m: f64, free: Option<(f64, f64)>, h: f64) -> [f64; 4] {
    let Some((sigma, wd)) = free else {
        return exp_2x2(k, c, m, h);
    };
    let wn2 = k / m;
    let (s, co) = (wd * h).sin_cos();
    let e = (-sigma * h).exp();
    [e * (co + sigma / wd * s), e * s / wd, -e * wn2 / wd * s, e * (co - sigma / wd * s)]
}

/// The impulse filter of a tooth class (see `exact`'s module doc): the factor on a half-step
/// impulse `F h / 2` on `w_i` that puts the fixed point of kick, propagate `p` over `h`, kick
/// at the static deflection `F / k`. Undamped it is `tan(x) / x`, `x = w h / 2`.
fn impulse_filter(k: f64, m: f64, p: &[f64; 4], h: f64) -> f64 {
    let x = 0.5 * h * (k / m).sqrt();
    if x < 1e-3 {
        return 1.0 + x * x / 3.0;
    }
    // Fixed point w* of w <- P (w + g) + g with g = (0, a): (I - P) w* = (P + I) g. For a = 1,
    // w*_0 = [(I - P)^-1 (P + I) e_1]_0; the filter scales a so that w*_0 = F / k.
    let (i00, i01, i10, i11) = (1.0 - p[0], -p[1], -p[2], 1.0 - p[3]);
    let (r0, r1) = (p[1], p[3] + 1.0);
    let w0 = (i11 * r0 - i01 * r1) / (i00 * i11 - i01 * i10);
    // a = 1 / (k w0) is the velocity kick per unit force; the plain one is h / (2 m).
    (1.0 / (k * w0)) / (0.5 * h / m)
}

#[inline]
fn apply(p: &[f64; 4], (w, v): (f64, f64)) -> (f64, f64) {
    (p[0] * w + p[1] * v, p[2] * w + p[3] * v)
}

/// First and second moments of a class's lazy teeth's own states at the present tick.
#[derive(Clone, Copy, Default)]
struct Moments {
    count: usize,
    w: f64,
    v: f64,
    ww: f64,
    wv: f64,
    vv: f64,
}

impl Moments {
    fn add(&mut self, (w, v): (f64, f64), sign: f64) {
        self.w += sign * w;
        self.v += sign * v;
        self.ww += sign * w * w;
        self.wv += sign * w * v;
        self.vv += sign * v * v;
    }

    fn propagate(&mut self, p: &[f64; 4]) {
        (self.w, self.v) = apply(p, (self.w, self.v));
        let (a, b, d) = (self.ww, self.wv, self.vv);
        let (r00, r01) = (p[0] * a + p[1] * b, p[0] * b + p[1] * d);
        let (r10, r11) = (p[2] * a + p[3] * b, p[2] * b + p[3] * d);
        self.ww = r00 * p[0] + r01 * p[1];
        self.wv = r00 * p[2] + r01 * p[3];
        self.vv = r10 * p[2] + r11 * p[3];
    }
}

/// The [`SubStep`]s of one level as columns, one entry a propagator: what a pinned run's
/// pass ([`OwnStates::kick_drift_run`]) reads as slices, indexed as its states are.
struct SubStepColumns {
    /// The propagators' entries, row-major: `p00 w + p01 w'`, `p10 w + p11 w'`.
    p00: Vec<f64>,
    p01: Vec<f64>,
    p10: Vec<f64>,
    p11: Vec<f64>,
    filter: Vec<f64>,
}

impl SubStepColumns {
    fn of(steps: &[SubStep]) -> Self {
        let column = |f: fn(&SubStep) -> f64| steps.iter().map(f).collect();
        Self {
            p00: column(|s| s.prop[0]),
            p01: column(|s| s.prop[1]),
            p10: column(|s| s.prop[2]),
            p11: column(|s| s.prop[3]),
            filter: column(|s| s.filter),
        }
    }
}

/// A tooth's propagator and impulse filter over one sub-step of a level: what the held teeth
/// read every sub-step, laid out by level (see [`OwnStates`]).
#[derive(Clone, Copy)]
struct SubStep {
    /// Exact propagator of `m w'' + c w' + k w = 0` over `dt / 2^level`, row-major 2x2.
    prop: [f64; 4],
    /// Impulse filter on `w_i` (see `exact`'s module doc): 1 + O((w h)^2).
    filter: f64,
}

/// Sub-step clock ticks per full step: the finest sub-step is one tick.
const TICKS_PER_STEP: u64 = 1 << (LEVELS - 1);

/// The teeth's own states, held or lazy (see the module doc). Teeth are numbered globally.
pub(super) struct OwnStates {
    w: Vec<f64>,
    wd: Vec<f64>,
    /// The tick a lazy tooth's stored state refers to.
    tick: Vec<u64>,
    /// How many needs hold the tooth (zones it is in, a probe, a stiffness fix); lazy at 0.
    hold: Vec<u32>,
    /// The held teeth, and each tooth's place in that list.
    held: Vec<usize>,
    held_at: Vec<usize>,
    /// Runs of teeth held for good whose propagators follow one another
    /// ([`Self::pin_run`]): the drift advances them as slices, with no list to follow.
    pinned: Vec<Range<usize>>,
    /// The held teeth outside `pinned`, and each tooth's place in that list (the drift's
    /// list; `held` keeps the order the ledger's sums were taken in).
    loose: Vec<usize>,
    loose_at: Vec<usize>,
    /// The present tick and the tick's duration \[s\].
    now: u64,
    tick_s: f64,
    props: Vec<ToothProp>,
    /// `props`' sub-steps ([`ToothProp::sub_step`]), indexed by level, then by propagator: a
    /// sub-step reads one contiguous row (40 bytes a tooth) instead of one line of every
    /// tooth's 288-byte `ToothProp`; with the scatter's 100 held teeth those did not stay in
    /// the L1 cache.
    sub_steps: Vec<Vec<SubStep>>,
    /// The same as columns, by level ([`Self::kick_drift_run`]).
    columns: Vec<SubStepColumns>,
    prop_of: Vec<usize>,
    class_of: Vec<usize>,
    /// Each class's propagator (its lazy teeth's), and the moments of its lazy teeth.
    class_prop: Vec<usize>,
    lazy: Vec<Moments>,
    /// Whether the moments are kept (see [`Self::forgo_moments`]).
    moments: bool,
}

impl OwnStates {
    /// All teeth at rest and lazy. `class_of` gives each tooth's class, `class_prop` each
    /// class's propagator in `props`, `prop_of` each tooth's (its class's unless the scatter
    /// gave it its own stiffness: such a tooth must be held for good).
    pub fn new(
        props: Vec<ToothProp>,
        prop_of: Vec<usize>,
        class_of: Vec<usize>,
        class_prop: Vec<usize>,
        dt: f64,
    ) -> Self {
        let teeth = prop_of.len();
        let mut lazy = vec![Moments::default(); class_prop.len()];
        for &c in &class_of {
            lazy[c].count += 1;
        }
        let sub_steps: Vec<Vec<SubStep>> =
            (0..LEVELS).map(|l| props.iter().map(|p| p.sub_step(l)).collect()).collect();
        let columns = sub_steps.iter().map(|level| SubStepColumns::of(level)).collect();
        Self {
            w: vec![0.0; teeth],
            wd: vec![0.0; teeth],
            tick: vec![0; teeth],
            hold: vec![0; teeth],
            held: Vec::with_capacity(teeth),
            held_at: vec![usize::MAX; teeth],
            pinned: Vec::new(),
            loose: Vec::with_capacity(teeth),
            loose_at: vec![usize::MAX; teeth],
            now: 0,
            tick_s: dt / TICKS_PER_STEP as f64,
            props,
            sub_steps,
            columns,
            prop_of,
            class_of,
            class_prop,
            lazy,
            moments: true,
        }
    }

    /// Stops keeping the lazy teeth's moments, which only [`Self::rate_square_sums`] reads
    /// (for the power ledger), so that may not be called after this. The teeth's states are
    /// unchanged to the bit: the moments never feed back into them.
    pub fn forgo_moments(&mut self) {
        self.moments = false;
    }

    /// Whether the lazy teeth's moments are kept.
    pub fn keeps_moments(&self) -> bool {
        self.moments
    }

    /// Own deflection and rate of tooth `t` at the present.
    #[inline]
    pub fn state(&self, t: usize) -> (f64, f64) {
        let s = (self.w[t], self.wd[t]);
        if self.hold[t] > 0 || self.tick[t] == self.now {
            return s;
        }
        apply(&self.props[self.prop_of[t]].over(self.lapse_s(t)), s)
    }

    /// Whether `|w_t|` now is certainly below `limit` without carrying a lazy tooth to the
    /// present (its free ringing never exceeds its amplitude at release); when this cannot
    /// tell, the present state decides.
    pub fn surely_below(&self, t: usize, limit: f64) -> bool {
        if self.hold[t] == 0 && self.tick[t] != self.now {
            let p = &self.props[self.prop_of[t]];
            // The margin is far above the squares' rounding, so a tooth cleared here is
            // surely below; one within it is left to the exact check below.
            let bound = p.amplitude_bound_squared((self.w[t], self.wd[t]));
            if bound.is_some_and(|b2| b2 < limit * limit * (1.0 - 1e-9)) {
                return true;
            }
        }
        self.state(t).0.abs() < limit
    }

    fn lapse_s(&self, t: usize) -> f64 {
        (self.now - self.tick[t]) as f64 * self.tick_s
    }

    /// Brings a lazy tooth's stored state to the present (its moments are unchanged: they
    /// already stand at the present).
    fn catch_up(&mut self, t: usize) {
        if self.hold[t] == 0 && self.tick[t] != self.now {
            (self.w[t], self.wd[t]) = self.state(t);
            self.tick[t] = self.now;
        }
    }

    /// One more need holds tooth `t`: from now on it is advanced every sub-step.
    pub fn hold(&mut self, t: usize) {
        if self.hold[t] == 0 {
            self.catch_up(t);
            let s = (self.w[t], self.wd[t]);
            let m = &mut self.lazy[self.class_of[t]];
            if self.moments {
                m.add(s, -1.0);
            }
            m.count -= 1;
            self.held_at[t] = self.held.len();
            self.held.push(t);
            self.loose_at[t] = self.loose.len();
            self.loose.push(t);
        }
        self.hold[t] += 1;
    }

    /// Holds the teeth `teeth` for good, each tooth's propagator the next after the one
    /// before's ([`Self::props_follow`]): the drift then advances them as one slice.
    pub fn pin_run(&mut self, teeth: Range<usize>) {
        debug_assert!((teeth.start..teeth.end - 1).all(|t| self.props_follow(t)), "{teeth:?}");
        for t in teeth.clone() {
            self.hold(t);
            // A pinned tooth is never released to lazy (its pin holds it): it leaves the
            // drift's list for the run.
            let at = self.loose_at[t];
            if at != usize::MAX {
                Self::swap_out(&mut self.loose, &mut self.loose_at, at);
                self.loose_at[t] = usize::MAX;
            }
        }
        self.pinned.push(teeth);
    }

    /// Removes entry `at` of a list of teeth whose places `list_at` keeps.
    fn swap_out(list: &mut Vec<usize>, list_at: &mut [usize], at: usize) {
        list.swap_remove(at);
        if let Some(&moved) = list.get(at) {
            list_at[moved] = at;
        }
    }

    /// One need of tooth `t` ends; with none left it turns lazy at the present tick.
    pub fn release(&mut self, t: usize) {
        debug_assert!(self.hold[t] > 0, "tooth {t} released but not held");
        self.hold[t] -= 1;
        if self.hold[t] == 0 {
            // A lazy tooth rides its class's moments, so it must have its class's propagator.
            debug_assert_eq!(self.prop_of[t], self.class_prop[self.class_of[t]]);
            let s = (self.w[t], self.wd[t]);
            let m = &mut self.lazy[self.class_of[t]];
            if self.moments {
                m.add(s, 1.0);
            }
            m.count += 1;
            self.tick[t] = self.now;
            let (at, loose_at) = (self.held_at[t], self.loose_at[t]);
            Self::swap_out(&mut self.held, &mut self.held_at, at);
            self.held_at[t] = usize::MAX;
            Self::swap_out(&mut self.loose, &mut self.loose_at, loose_at);
            self.loose_at[t] = usize::MAX;
        }
    }

    /// Own deflections of the held teeth `teeth` (current by construction).
    #[inline]
    pub fn held_w_run(&self, teeth: Range<usize>) -> &[f64] {
        debug_assert!(teeth.clone().all(|t| self.hold[t] > 0), "{teeth:?} read as held");
        &self.w[teeth]
    }

    /// A velocity kick `dv` \[m/s\] on a held tooth's own state, through its impulse filter at
    /// sub-cycling `level`.
    #[inline]
    pub fn kick(&mut self, t: usize, dv: f64, level: usize) {
        debug_assert!(self.hold[t] > 0, "tooth {t} kicked while lazy");
        self.wd[t] += dv * self.sub_steps[level][self.prop_of[t]].filter;
    }

    /// Whether tooth `t + 1`'s propagator is the next after tooth `t`'s, so that a run of such
    /// teeth may be kicked by [`Self::kick_run`].
    pub fn props_follow(&self, t: usize) -> bool {
        self.prop_of[t + 1] == self.prop_of[t] + 1
    }

    /// The impulse filters at sub-cycling `level` of the held teeth `teeth`, each tooth's
    /// propagator following the one before's ([`Self::props_follow`]): a slice of the level's
    /// columns, as [`Self::kick_drift_run`] reads them.
    #[inline]
    pub fn filter_run(&self, teeth: Range<usize>, level: usize) -> &[f64] {
        let p = self.prop_of[teeth.start];
        debug_assert!((teeth.start..teeth.end - 1).all(|t| self.props_follow(t)), "{teeth:?}");
        &self.columns[level].filter[p..p + teeth.len()]
    }

    /// Velocity kicks `dvs` \[m/s\], already through their impulse filters
    /// ([`Self::filter_run`]), on the held teeth `teeth`, one a tooth.
    #[inline]
    pub fn kick_run(&mut self, teeth: Range<usize>, dvs: &[f64]) {
        debug_assert!(teeth.clone().all(|t| self.hold[t] > 0), "{teeth:?} kicked while lazy");
        for (wd, dv) in self.wd[teeth].iter_mut().zip(dvs) {
            *wd += dv;
        }
    }

    /// Adds `(dw, dv)` to tooth `t`'s own state (tests, initial conditions).
    pub fn shift(&mut self, t: usize, dw: f64, dv: f64) {
        self.catch_up(t);
        let in_moments = self.hold[t] == 0 && self.moments;
        let m = &mut self.lazy[self.class_of[t]];
        if in_moments {
            m.add((self.w[t], self.wd[t]), -1.0);
        }
        self.w[t] += dw;
        self.wd[t] += dv;
        if in_moments {
            m.add((self.w[t], self.wd[t]), 1.0);
        }
    }

    /// Advances the held teeth and the lazy teeth's moments over one sub-step of `level`
    /// (the step drifts the pinned runs with their fixes' kicks instead:
    /// [`Self::kick_drift_run`], [`Self::drift_unpinned`]).
    #[cfg(test)]
    pub fn drift(&mut self, level: usize) {
        let sub_step = &self.sub_steps[level];
        // Each tooth on its own: the order of the teeth moves no bit.
        for run in &self.pinned {
            let p = self.prop_of[run.start];
            let steps = &sub_step[p..p + run.len()];
            let (w, wd) = (&mut self.w[run.clone()], &mut self.wd[run.clone()]);
            for ((w, wd), s) in w.iter_mut().zip(wd.iter_mut()).zip(steps) {
                (*w, *wd) = apply(&s.prop, (*w, *wd));
            }
        }
        self.drift_unpinned(level);
    }

    /// [`Self::kick_run`] of `kicks` on the pinned run `teeth`, then its drift over a sub-step
    /// of `level`, tooth by tooth: then `(kicks[i], outs[i]) = after(w, filter, ins[i])`,
    /// given the tooth's drifted own deflection, its impulse filter at `level` and its entry
    /// of `ins` (one a tooth, as `outs`: what the caller keeps per tooth). One pass where a
    /// stiffness fix took three (its half kick, the drift, its correction at the drifted
    /// state), each tooth with the same operations in the same order: the same bits. Every
    /// operand is a slice of the run's length, the propagators' columns too, so the loop has
    /// no bounds check (read through zipped iterators, it took more instructions).
    #[inline]
    pub fn kick_drift_run(
        &mut self,
        teeth: Range<usize>,
        level: usize,
        kicks: &mut [f64],
        ins: &[f64],
        outs: &mut [f64],
        after: impl Fn(f64, f64, f64) -> (f64, f64),
    ) {
        debug_assert!(self.pinned.contains(&teeth), "{teeth:?} is no pinned run");
        let n = teeth.len();
        let p = self.prop_of[teeth.start];
        let c = &self.columns[level];
        let (p00, p01, p10, p11) =
            (&c.p00[p..][..n], &c.p01[p..][..n], &c.p10[p..][..n], &c.p11[p..][..n]);
        let filter = &c.filter[p..][..n];
        let (w, wd) = (&mut self.w[teeth.clone()], &mut self.wd[teeth]);
        let (kicks, ins, outs) = (&mut kicks[..n], &ins[..n], &mut outs[..n]);
        for i in 0..n {
            wd[i] += kicks[i];
            // `apply`'s operations, in its order.
            (w[i], wd[i]) = (p00[i] * w[i] + p01[i] * wd[i], p10[i] * w[i] + p11[i] * wd[i]);
            (kicks[i], outs[i]) = after(w[i], filter[i], ins[i]);
        }
    }

    /// [`Self::drift`] of everything but the pinned runs, which the caller advances with
    /// [`Self::kick_drift_run`] in the same sub-step (before or after this).
    pub fn drift_unpinned(&mut self, level: usize) {
        let sub_step = &self.sub_steps[level];
        for &t in &self.loose {
            let p = &sub_step[self.prop_of[t]].prop;
            (self.w[t], self.wd[t]) = apply(p, (self.w[t], self.wd[t]));
        }
        if self.moments {
            for (m, &p) in self.lazy.iter_mut().zip(&self.class_prop) {
                if m.count > 0 {
                    m.propagate(&sub_step[p].prop);
                }
            }
        }
        self.now += TICKS_PER_STEP >> level;
    }

    /// For every class, `sum over its teeth of (y_rate + w_i')^2` \[m^2/s^2\] into `out`, given
    /// each class's rim-following rate `y_rate` \[m/s\]: the lazy teeth from their moments,
    /// the held ones in one pass.
    pub fn rate_square_sums(&self, y_rate: &[f64], out: &mut [f64]) {
        debug_assert!(self.moments, "the lazy teeth's moments were forgone");
        for ((o, m), &y) in out.iter_mut().zip(&self.lazy).zip(y_rate) {
            *o = m.count as f64 * y * y + 2.0 * y * m.v + m.vv;
        }
        for &t in &self.held {
            let c = self.class_of[t];
            out[c] += (y_rate[c] + self.wd[t]).powi(2);
        }
    }

    #[cfg(test)]
    fn held_count(&self) -> usize {
        self.held.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-5;

    fn paper_like() -> ToothProp {
        // A paper-sized tooth: k 5e8 N/m, m 0.013 kg, damping ratio 1e-3 (it rings through
        // the test's 0.2 s).
        let (k, m) = (5.0e8, 0.013);
        ToothProp::new(k, 2e-3 * (k * m).sqrt(), m, DT)
    }

    #[test]
    fn the_closed_form_is_the_matrix_exponential() {
        let p = paper_like();
        for l in 0..LEVELS {
            let h = DT / (1u64 << l) as f64;
            let c = p.over(h);
            for (a, b) in c.iter().zip(&p.sub_step(l).prop) {
                assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "level {l}: {a} vs {b}");
            }
        }
        // Overdamped falls back to the exponential.
        let o = propagator(1.0, 10.0, 1.0, underdamped(1.0, 10.0, 1.0), 0.1);
        let e = exp_2x2(1.0, 10.0, 1.0, 0.1);
        assert_eq!(o, e);
    }

    /// The amplitude bound is the envelope of the free ringing: never exceeded over many
    /// periods and reached at the first crest, to the decay of half a period; and
    /// `surely_below` agrees with the present state wherever the bound clears it.
    #[test]
    fn a_free_tooth_never_rings_beyond_its_amplitude_bound() {
        let p = paper_like();
        let omega = (5.0e8f64 / 0.013).sqrt();
        for (w, wd) in [(1e-6, 0.0), (0.0, 0.05), (-3e-6, 0.2), (2e-6, -0.1)] {
            let bound = p.amplitude_bound_squared((w, wd)).expect("underdamped").sqrt();
            let (sigma, w_d) = p.free.expect("underdamped");
            let amplitude = w.hypot((wd + sigma * w) / w_d);
            assert!((bound - amplitude).abs() <= 4.0 * f64::EPSILON * amplitude);
            let mut peak = 0.0f64;
            for i in 0..20_000 {
                let (x, _) = apply(&p.over(i as f64 * 1e-7), (w, wd));
                assert!(x.abs() <= bound * (1.0 + 1e-12), "{x} beyond {bound}");
                peak = peak.max(x.abs());
            }
            // 20,000 x 0.1 us covers 2 ms, about 62 periods: the first crest is in it.
            assert!(peak > bound * (1.0 - 2e-3 * std::f64::consts::PI), "{peak} vs {bound}");
            assert!(2e-3 > 2.0 * std::f64::consts::PI / omega);
        }
        assert!(ToothProp::new(1.0, 10.0, 1.0, DT).amplitude_bound_squared((1.0, 0.0)).is_none());
        let mut own = OwnStates::new(vec![paper_like()], vec![0; 1], vec![0; 1], vec![0], DT);
        own.shift(0, 1e-6, 0.0);
        for _ in 0..7 {
            own.drift(0);
        }
        let now = own.state(0).0.abs();
        assert!(now > 0.1e-6 && now < 0.9e-6, "{now}");
        assert!(own.surely_below(0, 1.01e-6));
        for limit in [0.1e-6, 0.5e-6, 0.9e-6] {
            assert_eq!(own.surely_below(0, limit), now < limit, "{limit} vs {now}");
        }
    }

    /// Teeth pinned as a run drift to the same bits as teeth held one by one, with other
    /// teeth held and released around them, and their ledger sums are taken in the same order.
    #[test]
    fn a_pinned_run_drifts_as_its_teeth_held_one_by_one() {
        let (k, m) = (5.0e8f64, 0.013);
        let c = 2e-3 * (k * m).sqrt();
        // Tooth 0 and 3 ride their class's propagator; 1 and 2 have their own (a fix run).
        let props = || {
            vec![
                ToothProp::new(k, c, m, DT),
                ToothProp::new(1.03 * k, c, m, DT),
                ToothProp::new(0.98 * k, c, m, DT),
            ]
        };
        let (prop_of, class_of) = (vec![0, 1, 2, 0], vec![0; 4]);
        let mut one = OwnStates::new(props(), prop_of.clone(), class_of.clone(), vec![0], DT);
        let mut run = OwnStates::new(props(), prop_of, class_of, vec![0], DT);
        for own in [&mut one, &mut run] {
            own.hold(3);
            for t in 0..4 {
                own.shift(t, 1e-6 * (t as f64 + 1.0), 0.01);
            }
        }
        one.hold(1);
        one.hold(2);
        run.pin_run(1..3);
        for i in 0..5_000 {
            for own in [&mut one, &mut run] {
                match i % 300 {
                    0 => own.hold(0),
                    100 => own.release(3),
                    150 => own.hold(3),
                    200 => own.release(0),
                    _ => {}
                }
                if i % 300 < 200 {
                    own.kick(0, 1e-4, 0);
                }
                own.kick(1, -2e-4, 0);
                own.kick(2, 3e-4, 0);
                own.drift(i % 3);
            }
            for t in 0..4 {
                let (a, b) = (one.state(t), run.state(t));
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()));
            }
            let (mut sa, mut sb) = ([0.0], [0.0]);
            one.rate_square_sums(&[0.3], &mut sa);
            run.rate_square_sums(&[0.3], &mut sb);
            assert_eq!(sa[0].to_bits(), sb[0].to_bits(), "step {i}");
        }
    }

    /// A pinned run kicked and drifted in one pass ([`OwnStates::kick_drift_run`]) takes the
    /// bits of its kicks ([`OwnStates::kick_run`]) and then the drift, at every level, and
    /// hands its `after` each tooth's drifted deflection, filter and item.
    #[test]
    fn a_run_kicked_and_drifted_in_one_pass_keeps_the_bits_of_the_two() {
        let (k, m) = (5.0e8f64, 0.013);
        let c = 2e-3 * (k * m).sqrt();
        let props = || (0..3).map(|i| ToothProp::new((0.97 + 0.03 * i as f64) * k, c, m, DT));
        let apart_props: Vec<_> = props().collect();
        let mut apart = OwnStates::new(apart_props, vec![0, 1, 2], vec![0; 3], vec![0], DT);
        let mut fused = OwnStates::new(props().collect(), vec![0, 1, 2], vec![0; 3], vec![0], DT);
        for own in [&mut apart, &mut fused] {
            own.pin_run(0..3);
            for t in 0..3 {
                own.shift(t, 1e-6 * (t as f64 + 1.0), -0.01 * t as f64);
            }
        }
        // Each tooth's next kick depends on its drifted state, as a fix's correction does.
        let next = |w: f64, filter: f64| -3e2 * w * filter + 1e-5;
        let (mut kicks_apart, mut kicks_fused) = ([2e-4, -1e-4, 3e-5], [2e-4, -1e-4, 3e-5]);
        for i in 0..3_000 {
            let level = i % 3;
            apart.kick_run(0..3, &kicks_apart);
            apart.drift(level);
            let filters = apart.filter_run(0..3, level).to_vec();
            for t in 0..3 {
                kicks_apart[t] = next(apart.held_w_run(0..3)[t], filters[t]);
            }
            // What goes out: each tooth's drifted deflection, plus its filter times its `in`.
            let (ins, mut outs) = ([1.0, 2.0, 3.0], [0.0; 3]);
            fused.kick_drift_run(0..3, level, &mut kicks_fused, &ins, &mut outs, |w, f, x| {
                (next(w, f), w + f * x)
            });
            for t in 0..3 {
                let (a, b) = (apart.state(t), fused.state(t));
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()));
                assert_eq!(kicks_apart[t].to_bits(), kicks_fused[t].to_bits(), "step {i}");
                assert_eq!(outs[t].to_bits(), (a.0 + filters[t] * ins[t]).to_bits());
            }
            // The unpinned drift moves the clock alone here: the run has drifted.
            fused.drift_unpinned(level);
            assert_eq!(fused.now, apart.now);
        }
    }

    /// Lazy teeth give the eager path's states to a stated rounding bound, and their moments
    /// the eager sums.
    #[test]
    fn lazy_teeth_follow_the_eager_path_to_rounding() {
        let props = || vec![paper_like()];
        let teeth = 6;
        let mut lazy = OwnStates::new(props(), vec![0; teeth], vec![0; teeth], vec![0], DT);
        let mut eager = OwnStates::new(props(), vec![0; teeth], vec![0; teeth], vec![0], DT);
        let omega = (5.0e8f64 / 0.013).sqrt();
        let mut amplitude = vec![0.0; teeth];
        for t in 0..teeth {
            eager.hold(t);
            let dv = 0.01 * (t as f64 + 1.0);
            eager.shift(t, 1e-6, dv);
            lazy.shift(t, 1e-6, dv);
            amplitude[t] = 1e-6f64.hypot(dv / omega);
        }
        let level_of = |i: usize| if i % 7 == 3 { 2 } else { 0 };
        for i in 0..20_000 {
            // Teeth come and go, as pairs through a zone.
            if i % 500 == 0 {
                lazy.hold(i / 500 % teeth);
            }
            if i % 500 == 250 {
                lazy.release(i / 500 % teeth);
            }
            let l = level_of(i);
            for _ in 0..1u64 << l {
                lazy.drift(l);
                eager.drift(l);
            }
            if i % 97 == 0 {
                for t in 0..teeth {
                    // Against the tooth's initial amplitude: a relative 1e-12 after 20,000
                    // steps of 10 us.
                    let (a, b, r) = (lazy.state(t), eager.state(t), amplitude[t]);
                    assert!((a.0 - b.0).abs() < 1e-12 * r, "step {i} tooth {t}");
                    assert!((a.1 - b.1).abs() < 1e-12 * r * omega, "step {i} tooth {t}");
                }
                let (mut sl, mut se) = ([0.0], [0.0]);
                lazy.rate_square_sums(&[0.3], &mut sl);
                eager.rate_square_sums(&[0.3], &mut se);
                let (sl, se) = (sl[0], se[0]);
                assert!((sl - se).abs() < 1e-10 * se, "step {i}: {sl} vs {se}");
            }
        }
        assert!(lazy.held_count() <= 1);
        assert_eq!(eager.held_count(), teeth);
    }
}
