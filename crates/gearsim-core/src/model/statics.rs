//! Quasi-static load sharing of a mesh, and the loaded operating point it gives: what the
//! linear modes ([`crate::modes`]) and the operating-point start both need.
//!
//! At each roll position `s` of one base pitch the pairs in the zone (`sigma = s + j`, tip
//! relief as the model has it) share the mesh's load along the line of action; a pair is the
//! series of its two teeth (at their mean compliance over each gear) and its Hertz contact,
//! `y = F c_teeth + (F / K)^(1/n)`. The common approach `x` that carries the load is found by
//! bisection, each pair's force at its own `x - e(sigma)` by Newton's method ([`pair_force`]).
//!
//! The operating point adds what the load alone leaves out: the Coulomb flank friction's
//! mean loss. On the drive flank the friction `mu F` slides at `(omega_a + omega_b) |sigma -
//! sigma_pitch| p_b`, so each mesh dissipates `mu (omega_a + omega_b) S` with `S` the mean of
//! `sum_j F_j |sigma_j - sigma_pitch| p_b` over the pitch ([`MeshStatics::sliding_moment_n_m`]).
//! That loss is proportional to speed, so as a torque at the motor it does not depend on the
//! speed, and the balance `M_s(omega) = T_load r_load + sum mu (r_a + r_b) S` is solved once
//! for omega on the motor's characteristic. Without it the train started at the lossless
//! balance and relaxed with the motor's mechanical time constant (0.7 s on the `rig`) through
//! the whole steady window.

use super::{Gear, Mesh};

/// Roll positions per base pitch.
pub const ROLL_POSITIONS: usize = 512;

/// The series law of a pair whose teeth have compliance `c_teeth` in all: its combined
/// deflection \[m\] under force `f_n` \[N\], `F c_teeth + (F / K)^(1/n)`.
pub fn pair_deflection(mesh: &Mesh, c_teeth: f64, f_n: f64) -> f64 {
    f_n * c_teeth + (f_n / mesh.hertz_k).powf(1.0 / mesh.exponent)
}

/// Pair force \[N\] at combined deflection `y` \[m\]: the inverse of [`pair_deflection`].
///
/// Solved for the contact's own approach `u = (F / K)^(1/n)`, where `h(u) = c K u^n + u - y`
/// is convex and increasing (`n >= 1`): Newton's method from above never overshoots the root,
/// so it falls monotonically, quadratically once near it. Each of the spring laws alone bounds
/// `u` from above (`u <= y`, `c K u^n <= y`); the smaller is the start, within a factor of 2
/// of the root, so 5 to 7 steps reach it to rounding, one `powf` each, where a bisection to
/// 1e-13 took about 43 (the operating point solves this about 10^5 times per model).
pub fn pair_force(mesh: &Mesh, c_teeth: f64, y: f64) -> f64 {
    if y <= 0.0 {
        return 0.0;
    }
    let (n, k) = (mesh.exponent, mesh.hertz_k);
    let ck = c_teeth * k;
    let mut u = y.min((y / ck).powf(1.0 / n));
    for _ in 0..100 {
        let un1 = u.powf(n - 1.0);
        let h = ck * un1 * u + u - y;
        let step = h / (n * ck * un1 + 1.0);
        // Rounding can leave `h` a hair below 0 at the root: the fall has ended.
        if step <= 0.0 {
            break;
        }
        u -= step;
        if step <= 1e-15 * u {
            break;
        }
    }
    k * u.powf(n)
}

/// The `x` in `[0, hi]` where the increasing `f` reaches `target`, by bisection: at most
/// `iterations` halvings, stopped once the bracket is within `rel_tol` of its upper end.
///
/// A halving whose midpoint lies outside `sure` = `(below, above)` is taken without
/// evaluating `f`: every `x <= below` has `f(x) < target` and every `x >= above` has
/// `f(x) >= target`, as the caller has made certain. The halvings and the result are those
/// of the plain bisection (`sure = None`), to the bit; only the last few, inside `sure`,
/// evaluate `f`.
fn bisect_increasing(
    f: impl Fn(f64) -> f64,
    target: f64,
    hi: f64,
    iterations: usize,
    rel_tol: f64,
    sure: Option<(f64, f64)>,
) -> f64 {
    let (below, above) = sure.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let (mut lo, mut hi) = (0.0, hi);
    for _ in 0..iterations {
        let mid = 0.5 * (lo + hi);
        let under = if mid <= below {
            true
        } else if mid >= above {
            false
        } else {
            f(mid) < target
        };
        if under {
            lo = mid
        } else {
            hi = mid
        }
        if hi - lo <= rel_tol * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Relative margin of [`surely_around`]'s interval about the root, and the relative margin
/// its ends' forces must clear the load by. The pair forces are computed to a few parts in
/// 1e16 (Newton's method to rounding, a sum of at most four), so a force 1e-13 below or above
/// the load is so in exact arithmetic too, and then at every approach beyond (the exact
/// forces increase with the approach).
const SURE_SPAN: f64 = 1e-11;
const SURE_FORCE: f64 = 1e-13;

/// An interval `(below, above)` about the approach at which the pairs `(sigma, _)` carry
/// `load_n`, outside which the computed total force is certainly below (at and under
/// `below`) or at or above (at and over `above`) the load; `None` when its ends do not show
/// that. Found by Newton's method on the total force, which is convex and increasing in the
/// approach (each pair's series law is), from `hi`, where it is at least the load: from above
/// a convex increasing function's Newton steps never overshoot. A handful of evaluations
/// instead of the bisection's forty halvings, which then evaluate only inside the interval.
fn surely_around(
    mesh: &Mesh,
    c_teeth: f64,
    pairs: &[(f64, f64)],
    relief: &impl Fn(f64) -> f64,
    total: &impl Fn(f64) -> f64,
    load_n: f64,
    hi: f64,
) -> Option<(f64, f64)> {
    // The total and its slope: a pair's dF / dy from its force, as y = F c + (F / K)^(1/n)
    // gives dy / dF = c + u / (n F), u = (F / K)^(1/n).
    let with_slope = |x: f64| -> (f64, f64) {
        pairs.iter().fold((0.0, 0.0), |(sum, slope), &(sg, _)| {
            let f = pair_force(mesh, c_teeth, x - relief(sg));
            if f > 0.0 {
                let u = (f / mesh.hertz_k).powf(1.0 / mesh.exponent);
                (sum + f, slope + 1.0 / (c_teeth + u / (mesh.exponent * f)))
            } else {
                (sum, slope)
            }
        })
    };
    let mut x = hi;
    for _ in 0..60 {
        let (f, d) = with_slope(x);
        if !(d > 0.0) {
            return None;
        }
        let step = (f - load_n) / d;
        x -= step;
        if step.abs() <= 1e-15 * x {
            break;
        }
    }
    let (below, above) = (x * (1.0 - SURE_SPAN), x * (1.0 + SURE_SPAN));
    let certain =
        total(below) < load_n * (1.0 - SURE_FORCE) && total(above) > load_n * (1.0 + SURE_FORCE);
    certain.then_some((below, above))
}

/// The sum of both teeth's mean compliances over their gears \[m/N\].
pub fn teeth_compliance(mesh: &Mesh, gears: &[Gear]) -> f64 {
    let mean = |g: usize| {
        let k = &gears[g].tooth_stiffness_n_m;
        k.iter().map(|k| 1.0 / k).sum::<f64>() / k.len() as f64
    };
    mean(mesh.driving) + mean(mesh.driven)
}

/// One roll position of a mesh carrying its load quasi-statically.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollState {
    /// The common approach of the hubs along the line of action \[m\].
    pub approach_m: f64,
    /// The pairs in the zone: roll position `sigma` \[base pitches\] and force \[N\]; the
    /// first `len` entries are used.
    pub pairs: [(f64, f64); 4],
    /// How many entries of `pairs` are in the zone.
    pub len: usize,
}

impl RollState {
    /// The pairs in the zone, `(sigma, force_n)`.
    pub fn pairs(&self) -> &[(f64, f64)] {
        &self.pairs[..self.len]
    }
}

/// Mesh `mesh` carrying `load_n` at roll position `s` in `[0, 1)` \[base pitches\], its teeth
/// of compliance `c_teeth` ([`teeth_compliance`]).
pub fn roll_state(mesh: &Mesh, c_teeth: f64, load_n: f64, s: f64) -> RollState {
    solve_roll(mesh, c_teeth, load_n, s, true)
}

/// [`roll_state`], its bisection told where the root surely is (`known`) or not: the same
/// bits either way (a unit test holds them equal), with half the force evaluations (27 a pair
/// instead of 55 on the rig at 50 N m).
fn solve_roll(mesh: &Mesh, c_teeth: f64, load_n: f64, s: f64, known: bool) -> RollState {
    let eps = mesh.contact_ratio;
    let relief = |sigma: f64| mesh.relief.map_or(0.0, |r| r.at(sigma, eps).0);
    let mut st = RollState { approach_m: 0.0, pairs: [(0.0, 0.0); 4], len: 0 };
    for j in 0..4 {
        let sigma = s + j as f64;
        if sigma < eps {
            st.pairs[st.len] = (sigma, 0.0);
            st.len += 1;
        }
    }
    let total = |x: f64| -> f64 {
        st.pairs[..st.len].iter().map(|&(sg, _)| pair_force(mesh, c_teeth, x - relief(sg))).sum()
    };
    if load_n > 0.0 {
        let mut hi = 1e-6;
        while total(hi) < load_n && hi < 1.0 {
            hi *= 2.0;
        }
        let pairs = &st.pairs[..st.len];
        let sure = known
            .then(|| surely_around(mesh, c_teeth, pairs, &relief, &total, load_n, hi))
            .flatten();
        st.approach_m = bisect_increasing(total, load_n, hi, 200, 1e-14, sure);
    }
    let x = st.approach_m;
    for p in &mut st.pairs[..st.len] {
        p.1 = pair_force(mesh, c_teeth, x - relief(p.0));
    }
    st
}

/// Means over one base pitch of a mesh at a load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshStatics {
    /// Mean of `sum_j F_j |sigma_j - sigma_pitch| p_b` \[N m\]: the friction loss is
    /// `mu (omega_a + omega_b)` times it. 0 without a path of contact (no pitch point).
    pub sliding_moment_n_m: f64,
}

/// [`MeshStatics`] of `mesh` carrying `load_n` \[N\] along its line of action.
pub fn mesh_statics(mesh: &Mesh, gears: &[Gear], load_n: f64) -> MeshStatics {
    let Some(path) = mesh.path else { return MeshStatics { sliding_moment_n_m: 0.0 } };
    let c_teeth = teeth_compliance(mesh, gears);
    let mut sum = 0.0;
    for i in 0..ROLL_POSITIONS {
        let s = (i as f64 + 0.5) / ROLL_POSITIONS as f64;
        let st = roll_state(mesh, c_teeth, load_n, s);
        for &(sigma, f) in st.pairs() {
            sum += f * (sigma - path.pitch_point_pitches).abs() * mesh.base_pitch_m;
        }
    }
    MeshStatics { sliding_moment_n_m: sum / ROLL_POSITIONS as f64 }
}

/// The loaded steady state of the train: torques and loads with the flank friction's loss.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// The motor's steady torque \[N m\]: the load's reflected torque plus every mesh's
    /// friction loss over the motor speed.
    pub motor_torque_n_m: f64,
    /// Each mesh's mean normal load along its line of action \[N\] (0 for a mesh that carries
    /// no part of the load).
    pub mesh_loads_n: Vec<f64>,
    /// Each mesh's friction loss per unit motor speed \[W s/rad = N m\].
    pub friction_loss_n_m: Vec<f64>,
}

/// The operating point of a train whose load `load_torque_n_m` acts on chain `load_chain`,
/// chains turning at `ratios` times the motor speed (`None`: not driven by it).
///
/// A mesh's load is the power through it over its driving gear's base speed: the load's
/// power if the load lies downstream of it, plus the friction losses of the meshes
/// downstream. Those depend on their loads, so the balance is iterated until every loss
/// repeats (to 1e-12; in one pass and a confirming one for a train listed from the motor).
pub fn operating_point(
    load_torque_n_m: f64,
    load_chain: Option<usize>,
    ratios: &[Option<f64>],
    gears: &[Gear],
    meshes: &[Mesh],
) -> OperatingPoint {
    let chains = ratios.len();
    // downstream[c][d]: chain d is reached from chain c through meshes, driving to driven.
    let mut downstream = vec![vec![false; chains]; chains];
    for (c, row) in downstream.iter_mut().enumerate() {
        row[c] = true;
        for _ in 0..chains {
            for m in meshes {
                let (a, b) = (gears[m.driving].chain, gears[m.driven].chain);
                if row[a] {
                    row[b] = true;
                }
            }
        }
    }
    let speed = |g: usize| ratios[gears[g].chain].unwrap_or(0.0);
    let load_power = load_chain.map_or(0.0, |c| load_torque_n_m * ratios[c].unwrap_or(0.0));
    let mut loss = vec![0.0; meshes.len()];
    let mut loads = vec![0.0; meshes.len()];
    // The load each mesh's loss was last computed at: a pass that gives a mesh the same load
    // to the bit (the last mesh's from the first pass on, every mesh's in the closing pass)
    // keeps its loss instead of solving its 512 roll positions again.
    let mut solved_at: Vec<Option<f64>> = vec![None; meshes.len()];
    // Last mesh first, each pass reading the losses as they stand: a train listed from the
    // motor outwards then has every mesh's downstream losses final when its own is solved,
    // and the second pass only confirms. A loss depends on the losses downstream of it alone,
    // so any order reaches the same values, to the bit.
    for _ in 0..8 {
        let before = loss.clone();
        for (mi, m) in meshes.iter().enumerate().rev() {
            let (wa, wb) = (speed(m.driving), speed(m.driven));
            let reach = &downstream[gears[m.driven].chain];
            let mut power = if load_chain.is_some_and(|c| reach[c]) { load_power } else { 0.0 };
            for (k, mk) in meshes.iter().enumerate() {
                if k != mi && reach[gears[mk.driving].chain] {
                    power += loss[k];
                }
            }
            let base_speed = wa * gears[m.driving].base_radius_m;
            loads[mi] = if base_speed > 0.0 { (power / base_speed).max(0.0) } else { 0.0 };
            if solved_at[mi].is_some_and(|l| l.to_bits() == loads[mi].to_bits()) {
                continue;
            }
            solved_at[mi] = Some(loads[mi]);
            loss[mi] = if m.friction > 0.0 && loads[mi] > 0.0 {
                m.friction * (wa + wb) * mesh_statics(m, gears, loads[mi]).sliding_moment_n_m
            } else {
                0.0
            };
        }
        if loss.iter().zip(&before).all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs()) {
            break;
        }
    }
    OperatingPoint {
        motor_torque_n_m: load_power + loss.iter().sum::<f64>(),
        mesh_loads_n: loads,
        friction_loss_n_m: loss,
    }
}

#[cfg(test)]
mod tests {
    use super::super::PathOfContact;
    use super::*;
    use crate::{model::Model, presets};

    /// The rig with ideal gears and its first mesh, for the tests to vary.
    fn ideal_rig_mesh() -> (Model, Mesh) {
        let mut c = presets::rig();
        c.scatter = None;
        let (model, _) = Model::new(&c).unwrap();
        let mesh = model.meshes[0].clone();
        (model, mesh)
    }

    /// The pair force is the root of `y = F c + (F / K)^(1/n)`: checked by putting it back
    /// into the law (to 1e-13 of y), over deflections from 1 nm to 1 mm (contact-dominated to
    /// teeth-dominated) and exponents 1 (two linear springs in series: `F = y / (c + 1/K)`,
    /// closed form) to 2.
    #[test]
    fn the_pair_force_solves_the_series_law() {
        let (model, mut mesh) = ideal_rig_mesh();
        let c_teeth = teeth_compliance(&mesh, &model.gears);
        for n in [1.0, 1.5, 2.0] {
            mesh.exponent = n;
            for e in -9..=-3 {
                for m in [1.0, 3.7] {
                    let y = m * 10f64.powi(e);
                    let f = pair_force(&mesh, c_teeth, y);
                    let back = pair_deflection(&mesh, c_teeth, f);
                    assert!((back / y - 1.0).abs() < 1e-13, "n {n}, y {y}: {f} gives {back}");
                    if n == 1.0 {
                        let want = y / (c_teeth + 1.0 / mesh.hertz_k);
                        assert!((f / want - 1.0).abs() < 1e-14, "{f} vs {want}");
                    }
                }
            }
            assert_eq!(pair_force(&mesh, c_teeth, 0.0), 0.0);
            assert_eq!(pair_force(&mesh, c_teeth, -1e-6), 0.0);
        }
    }

    /// The bisection told where the root surely is gives the plain bisection's approach and
    /// forces to the bit, and is told at nearly every roll position: every mesh of the three
    /// presets, with and without their relief, exponents 1 to 2, teeth from a tenth to ten
    /// times their compliance, loads from 1 N to 30 kN (the rig's meshes carry some 1 kN at
    /// 50 N m).
    #[test]
    fn the_told_bisection_gives_the_plain_ones_bits() {
        let (mut told, mut cases) = (0usize, 0usize);
        for cfg in [presets::paper(), presets::rig(), presets::phm2009()] {
            let (model, _) = Model::new(&cfg).unwrap();
            for mesh0 in &model.meshes {
                let c0 = teeth_compliance(mesh0, &model.gears);
                for (relief, n, c_scale) in
                    [(true, 1.5, 1.0), (false, 1.5, 1.0), (true, 1.0, 0.1), (true, 2.0, 10.0)]
                {
                    let mut mesh = mesh0.clone();
                    mesh.exponent = n;
                    if !relief {
                        mesh.relief = None;
                    }
                    let c_teeth = c0 * c_scale;
                    for load in [1.0, 30.0, 1e3, 3e4] {
                        for i in (0..ROLL_POSITIONS).step_by(7) {
                            let s = (i as f64 + 0.5) / ROLL_POSITIONS as f64;
                            let fast = solve_roll(&mesh, c_teeth, load, s, true);
                            let plain = solve_roll(&mesh, c_teeth, load, s, false);
                            assert_eq!(
                                fast.approach_m.to_bits(),
                                plain.approach_m.to_bits(),
                                "load {load} N, s {s}, n {n}: {fast:?} vs {plain:?}"
                            );
                            assert_eq!(fast, plain);
                            let pairs = &fast.pairs[..fast.len];
                            let relief = |sg: f64| {
                                mesh.relief.map_or(0.0, |r| r.at(sg, mesh.contact_ratio).0)
                            };
                            let total = |x: f64| -> f64 {
                                pairs
                                    .iter()
                                    .map(|&(sg, _)| pair_force(&mesh, c_teeth, x - relief(sg)))
                                    .sum()
                            };
                            let hi = fast.approach_m * 2.0;
                            let sure =
                                surely_around(&mesh, c_teeth, pairs, &relief, &total, load, hi);
                            told += usize::from(sure.is_some());
                            cases += 1;
                        }
                    }
                }
            }
        }
        assert!(told as f64 > 0.95 * cases as f64, "told at {told} of {cases}");
    }

    #[test]
    fn a_single_pair_slides_with_the_closed_form_moment() {
        // Without relief and with a contact ratio below 1 only one pair is ever in the zone
        // when it is in it (s < eps) and carries the whole load W, so over one pitch S = W p_b
        // times the integral of |s - sigma_p| over [0, eps): (sigma_p^2 + (eps - sigma_p)^2) / 2.
        // eps and sigma_p sit on the edges of the roll cells, where the integrand has its jump
        // and its kink, so the midpoint rule is exact and only the bisection's error remains.
        let (model, mut mesh) = ideal_rig_mesh();
        mesh.relief = None;
        let (e, p) = (448.0 / ROLL_POSITIONS as f64, 128.0 / ROLL_POSITIONS as f64);
        mesh.contact_ratio = e;
        let path = PathOfContact { contact_ratio: e, pitch_point_pitches: p, ..mesh.path.unwrap() };
        mesh.path = Some(path);
        let w = 1000.0;
        let got = mesh_statics(&mesh, &model.gears, w).sliding_moment_n_m;
        let want = w * mesh.base_pitch_m * (p * p + (e - p) * (e - p)) / 2.0;
        assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
    }

    #[test]
    fn the_operating_point_adds_the_friction_loss_and_nothing_without_friction() {
        let mut c = presets::rig();
        c.scatter = None;
        c.load.torque_n_m = 50.0;
        let (with, _) = Model::new(&c).unwrap();
        for m in &mut c.meshes {
            m.friction_coefficient = 0.0;
        }
        let (without, _) = Model::new(&c).unwrap();
        let op = |m: &Model| {
            operating_point(50.0, m.load_chain(), &m.chain_speed_ratio, &m.gears, &m.meshes)
        };
        let (a, b) = (op(&with), op(&without));
        let ratio = b.motor_torque_n_m / 50.0;
        assert!(b.friction_loss_n_m.iter().all(|&l| l == 0.0));
        // Lossless: the motor carries the load times the train's speed-up (30/20, twice).
        assert!((ratio - 1.5 * 1.5).abs() < 1e-12, "{ratio}");
        // With mu = 0.05 on both meshes the loss is about 1.3 % of the power (a spur mesh's
        // sliding loss is some 0.5 to 1 % per stage: Niemann and Winter), and mesh 1 carries
        // mesh 2's loss on top of the load.
        let share = (a.motor_torque_n_m - b.motor_torque_n_m) / b.motor_torque_n_m;
        assert!(share > 0.005 && share < 0.03, "{share}");
        assert!(a.mesh_loads_n[0] > b.mesh_loads_n[0]);
        assert_eq!(a.mesh_loads_n[1], b.mesh_loads_n[1]);
    }
}
