//! Tooth-pair contact shared by the integrators: which pairs are in the contact zone (the
//! `s_mesh` rule) and their penetration ([`for_each_flank`], tip relief included), the Hertz /
//! Lankarani-Nikravesh law (eq. 10), the per-pair memory of the approach velocity at contact
//! onset, the hub torques a contact exerts besides the tooth forces ([`hub_torques`]: the
//! relief's reaction on the driving hub and Coulomb flank friction), the mesh damper's
//! coefficient ([`mesh_damper`]), and the record of a flank in contact ([`ContactState`]) that
//! the sample writer and the energy read.
//!
//! Conventions (stated once, tested in `tests/`): every gear's angle and every tooth's
//! displacement `q` are measured along the line of action in that gear's own direction of
//! rotation. On the drive flank the penetration is `q_driving - q_driven - gap`; on the coast
//! flank `q_driven - q_driving - coast_gap`. A positive penetration pushes the two teeth apart:
//! on the drive flank the driving tooth is pushed back and the driven one forward.
//!
//! Pair rule: `s = R_driving phi_driving / base_pitch` counts base pitches travelled by the
//! driving gear; pair `m` (an integer) is in the zone while `0 <= s - m < contact_ratio`, and
//! uses tooth `m mod z` on each gear (teeth numbered from 0 in the direction of rotation, so
//! the paper's tooth 1 is index 0 and is in mesh at t = 0).
//!
//! Tip relief: a pair at roll position `sigma = s - m` is separated by the relief `e(sigma)`
//! ([`crate::model::Relief`]), so `delta = q_a - q_b - gap - e(sigma)`. Because `e` depends
//! on the driving hub's angle, the contact force also acts on that hub: the generalised force
//! `F de/dsigma R_a / p_b` of the potential `V(delta)` (Oh, Grosh and Barber 2005: without
//! it a varying engagement creates or destroys energy). The coast flank shares the drive
//! flank's pair numbering and relief (symmetric teeth).
//!
//! Flank faults ([`crate::model::faults::FlankFault`], docs/model.md "Fault kinds") act in the
//! same place, per pair and roll position: where a tooth has no flank (broken, missing) neither
//! flank of the pair touches (`delta = -inf`); a pit on the drive flank adds its separation
//! (a patch over the whole face) or splits the Hertz law between the face outside the pit and
//! the pit's floor ([`flank_hertz`]).
//!
//! Manufacturing scatter ([`crate::model::scatter::MeshScatter`], docs/model.md
//! "Manufacturing scatter") acts in the same place: each flank's penetration gains the pair's
//! pitch and profile offsets and the gears' eccentricities. The profile offsets depend on the
//! roll position, like the relief (their slope joins the relief's in
//! [`FlankState::separation_slope_m`]); the eccentricities on each hub's own angle, so the
//! contact force also acts on each hub through its lever `F d(offset)/d(phi)`
//! ([`separation_torques`]).

use crate::model::faults::{FlankEffect, Pit};
use crate::model::scatter::EccentricityTurn;
use crate::model::{Mesh, Model};

/// The flank of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flank {
    /// Driving tooth's working flank against the driven tooth.
    Drive,
    /// The back flanks (driven tooth pushing the driving one).
    Coast,
}

/// Most concurrent flank contacts on one mesh: 3 pairs x 2 flanks (contact ratio below 3).
pub const MAX_CONTACTS: usize = 6;

/// A flank in contact at the current state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactState {
    /// Global index of the driving gear's tooth.
    pub a: usize,
    /// Global index of the driven gear's tooth.
    pub b: usize,
    /// +1 drive flank (pushes `a` back, `b` forward), -1 coast.
    pub sign: f64,
    /// Penetration \[m\], > 0.
    pub delta: f64,
    /// Contact force on the teeth \[N\], never negative.
    pub force: f64,
    /// The mesh damper's share along the line of action acting on the hubs \[N\], drive
    /// direction positive (0 without a damper); `sign force + hub_n` is the flank's load on
    /// the gears, never pulling.
    pub hub_n: f64,
    /// Coulomb friction force across the line of action \[N\], on the driven tooth (the
    /// driving one gets its reaction); its sign follows the sliding, reversing at the pitch
    /// point of the flank's own path. 0 without friction.
    pub friction_n: f64,
    /// The pit of the drive flank where the pair stands, if any (its Hertz law,
    /// [`flank_hertz`]).
    pub pit: Option<Pit>,
}

/// One flank of a pair in the contact zone, touching or not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlankState {
    /// Pair number (see the pair rule above).
    pub m: i64,
    /// Which flank.
    pub flank: Flank,
    /// Global index of the driving gear's tooth.
    pub a: usize,
    /// Global index of the driven gear's tooth.
    pub b: usize,
    /// +1 drive flank, -1 coast.
    pub sign: f64,
    /// Penetration \[m\]: positive when the flanks overlap (tip relief included).
    pub delta: f64,
    /// Approach rate `d delta / dt` \[m/s\].
    pub rate: f64,
    /// The teeth's own approach `sign (v_a - v_b)` \[m/s\]: [`Self::rate`] without the
    /// kinematic approach of the roll-dependent separation (relief, profile deviations) and of
    /// the eccentricities, which a pair rolling into mesh at steady speed has by geometry. What
    /// tells an impact from an engagement ([`ln_coefficient`]).
    pub impact_rate: f64,
    /// Roll position of the pair in its zone, `s - m` \[base pitches\].
    pub sigma: f64,
    /// Slope of the pair's roll-dependent separation there, `de / dsigma` \[m per base
    /// pitch\]: the tip relief's, less that of the profile deviations of the scatter.
    pub separation_slope_m: f64,
    /// `d delta / d phi` of the driving and the driven hub \[m/rad\]: the eccentricities of the
    /// scatter (0 without).
    pub hub_lever_m: [f64; 2],
    /// The pit of the drive flank where the pair stands, if any.
    pub pit: Option<Pit>,
    /// The share of the step's roll `sigma +- w` that lies in the zone \[-\]
    /// ([`MeshPosition::edge_w`]): 1 inside, less at the zone's edges, where the pair's
    /// contact force (and with it its hub torques and friction) is taken at that share.
    /// Always 1 without edge weighting.
    pub share: f64,
}

/// Position of mesh `mesh` \[base pitches\] for the driving gear's hub angle `phi_driving_rad`.
#[inline]
pub fn position(model: &Model, mesh: &Mesh, phi_driving_rad: f64) -> f64 {
    model.gears[mesh.driving].base_radius_m * phi_driving_rad / mesh.base_pitch_m
}

/// Where a mesh stands: its position `s` \[base pitches\], its rate `ds/dt` \[pitches/s\],
/// and the pairs to visit.
#[derive(Debug, Clone, Copy)]
pub struct MeshPosition {
    /// Mesh position \[base pitches\].
    pub s: f64,
    /// Its rate \[base pitches / s\].
    pub s_rate: f64,
    /// Pairs `lo..=hi` to visit: those in the contact zone (or the frozen pairs), and with
    /// edge weighting those within [`Self::edge_w`] of it.
    pub zone: (i64, i64),
    /// The teeth (0-based on the driving and the driven gear) of pair `lo`.
    pub lo_teeth: (usize, usize),
    /// Angle \[rad\] and speed \[rad/s\] of the driving and the driven hub: where the
    /// eccentricities of the scatter stand.
    pub hubs: [(f64, f64); 2],
    /// Half the roll \[base pitches\] of the step whose kicks carry this evaluation's forces,
    /// `0.5 h |ds/dt|`, when the zone's edges are weighted (see [`Self::following`]); 0 off.
    pub edge_w: f64,
    /// Where the scatter's eccentricities stand at `hubs`, rotated on from the previous
    /// position ([`Self::following`] on a mesh with scatter). `None` on a mesh without
    /// scatter, and on a position built by hand: a mesh with scatter then reads them from
    /// exact sines at `hubs`.
    pub eccentricity: Option<EccentricityTurn>,
}

impl MeshPosition {
    /// The position of mesh `mesh` whose driving and driven hubs stand at `hub_a`, `hub_b`
    /// (angle, speed), visiting the pairs `frozen` when given, else those in the zone.
    #[inline]
    pub fn new(
        model: &Model,
        mesh: &Mesh,
        hub_a: (f64, f64),
        hub_b: (f64, f64),
        frozen: Option<(i64, i64)>,
    ) -> Self {
        Self::following(model, mesh, hub_a, hub_b, frozen, None, None)
    }

    /// [`Self::new`], with the teeth of the zone's first pair stepped from `previous`, this
    /// mesh's position at an earlier evaluation, when the zone moved by at most a pair: no
    /// 64-bit division of [`tooth_of`] (tens of cycles each) in every evaluation; and its
    /// eccentricities rotated on from there
    /// ([`crate::model::scatter::MeshScatter::turn`]).
    ///
    /// Edge weighting, `edge_step_s` = the step `h` \[s\] whose kicks carry the force evaluated
    /// here (ignored with `frozen` pairs, which never enter nor leave). The contact law is
    /// switched on and off by the zone's edges: a pair whose teeth already overlap when it
    /// reaches `sigma = 0` (pitch errors larger than the tip relief left there), or still
    /// overlap at `sigma = contact_ratio`, jumps between no force and a finite one. Applied as
    /// a kick over a whole step, such a jump lands at the first step boundary past the edge,
    /// up to a step late: an O(h) error in the timing of an O(1) force, which recurs at every
    /// such pair with the step grid's beat against the mesh and spreads as broadband noise
    /// over the spectrum. Weighted, the pair's force acts over the share of the step's roll
    /// `sigma +- w` (`w = 0.5 h |ds/dt|`) that lies in the zone ([`FlankState::share`]): the
    /// step's impulse is then the true one to O(h^2), as if the edge were located inside the
    /// step; the same mean over the step's roll that places friction's reversal at the pitch
    /// point ([`friction_force`]). The pairs within `w` outside the zone are visited for this
    /// (and their teeth held). `w` is bounded so that no more than 3 pairs are visited (the
    /// contact lists' size) and the two edges never share a step.
    #[inline]
    pub fn following(
        model: &Model,
        mesh: &Mesh,
        hub_a: (f64, f64),
        hub_b: (f64, f64),
        frozen: Option<(i64, i64)>,
        previous: Option<&MeshPosition>,
        edge_step_s: Option<f64>,
    ) -> Self {
        let s = position(model, mesh, hub_a.0);
        let s_rate = model.gears[mesh.driving].base_radius_m * hub_a.1 / mesh.base_pitch_m;
        let cr = mesh.contact_ratio;
        // `f64::min` returns the bound for a non-finite rate.
        let edge_w = match (frozen, edge_step_s) {
            (None, Some(h)) => (0.5 * h * s_rate.abs()).min(0.5 * (3.0 - cr).min(cr)),
            _ => 0.0,
        };
        let zone = match frozen {
            Some(z) => z,
            // -w <= s - m < cr + w, at most ceil(cr + 2 w) <= 3 pairs.
            None if edge_w > 0.0 => zone(s + edge_w, cr + 2.0 * edge_w),
            None => zone(s, cr),
        };
        let teeth = (model.gears[mesh.driving].teeth(), model.gears[mesh.driven].teeth());
        let lo_teeth = pair_teeth(zone.0, teeth, previous.map(|p| (p.zone.0, p.lo_teeth)));
        let eccentricity = mesh
            .scatter
            .as_ref()
            .map(|sc| sc.turn([hub_a.0, hub_b.0], previous.and_then(|p| p.eccentricity.as_ref())));
        Self { s, s_rate, zone, lo_teeth, hubs: [hub_a, hub_b], edge_w, eccentricity }
    }
}

/// Calls `f` for both flanks (the coast flank only when the mesh has one) of every pair of
/// mesh `mesh` in `pos.zone`. `first` gives the first global tooth of the driving and driven
/// gears; `tooth(g, t)` the absolute displacement \[m\] and velocity \[m/s\] of global tooth
/// `t` of gear `g` along the line of action.
#[inline]
pub fn for_each_flank(
    model: &Model,
    mesh: &Mesh,
    pos: MeshPosition,
    first: (usize, usize),
    tooth: impl Fn(usize, usize) -> (f64, f64),
    mut f: impl FnMut(FlankState),
) {
    let (za, zb) = (model.gears[mesh.driving].teeth(), model.gears[mesh.driven].teeth());
    let (lo, hi) = pos.zone;
    // The eccentricities move every pair of the mesh alike: once per evaluation.
    let ecc = mesh.scatter.as_ref().map(|sc| match &pos.eccentricity {
        Some(turn) => sc.eccentricity_of(turn),
        None => sc.eccentricity_at([pos.hubs[0].0, pos.hubs[1].0]),
    });
    let (cr, w) = (mesh.contact_ratio, pos.edge_w);
    let (mut ta, mut tb) = pos.lo_teeth;
    for m in lo..=hi {
        let (a, b) = (first.0 + ta, first.1 + tb);
        ta = if ta + 1 == za { 0 } else { ta + 1 };
        tb = if tb + 1 == zb { 0 } else { tb + 1 };
        let sigma = pos.s - m as f64;
        // With edge weighting (see `MeshPosition::following`), the share of the step's roll in
        // the zone, and the roll position the flank geometry is taken at: a pair within w
        // outside the zone stands for its force just inside it over the part of the step that
        // lies there, so its relief, profile and faults are those of the edge (clamped, not
        // extrapolated: the nearest point of the zone is closer to where that force acts than
        // the relief continued past the tip, whose slope would push the estimate the wrong
        // way, and the profile deviations, like a fault, do not exist off the flank).
        let (share, sigma_g) = if w == 0.0 {
            (1.0, sigma)
        } else if sigma < w {
            (((sigma + w) / (2.0 * w)).min(1.0), sigma.max(0.0))
        } else if sigma > cr - w {
            // The last roll position in the zone `[0, cr)`.
            let last = f64::from_bits(cr.to_bits() - 1);
            (((cr + w - sigma) / (2.0 * w)).min(1.0), sigma.min(last))
        } else {
            (1.0, sigma)
        };
        if !(share > 0.0) {
            continue;
        }
        let ((qa, va), (qb, vb)) = (tooth(mesh.driving, a), tooth(mesh.driven, b));
        let (relief, relief_slope_m) = mesh.relief.map_or((0.0, 0.0), |r| r.at(sigma_g, cr));
        let (mut absent, mut separation, mut pit) = (false, 0.0, None);
        for ff in &mesh.faults {
            let t = if ff.driving { a - first.0 } else { b - first.1 };
            if t == ff.tooth && sigma_g >= ff.sigma_lo && sigma_g < ff.sigma_hi {
                match ff.effect {
                    FlankEffect::NoContact => absent = true,
                    FlankEffect::Patch { separation_m, pit: p } => {
                        separation += separation_m;
                        pit = p.or(pit);
                    }
                }
            }
        }
        let offsets = match (&mesh.scatter, &ecc) {
            (Some(sc), Some(e)) => Some(sc.pair(e, a - first.0, b - first.1, sigma_g)),
            _ => None,
        };
        for (flank, sign, gap) in
            [(Flank::Drive, 1.0, Some(mesh.gap_m)), (Flank::Coast, -1.0, mesh.coast_gap_m)]
        {
            let Some(gap) = gap else { continue };
            let drive = flank == Flank::Drive;
            let mut delta = sign * (qa - qb) - gap - relief;
            let (mut separation_slope_m, mut hub_lever_m) = (relief_slope_m, [0.0; 2]);
            if let Some(o) = offsets.map(|o| o[flank as usize]) {
                delta += o.offset_m;
                separation_slope_m -= o.slope_m;
                hub_lever_m = o.lever_m;
            }
            if absent {
                delta = f64::NEG_INFINITY;
            } else if drive && separation != 0.0 {
                delta -= separation;
            }
            let impact_rate = sign * (va - vb);
            let mut rate = impact_rate - separation_slope_m * pos.s_rate;
            if offsets.is_some() {
                rate += hub_lever_m[0] * pos.hubs[0].1 + hub_lever_m[1] * pos.hubs[1].1;
            }
            let pit = if drive { pit } else { None };
            f(FlankState {
                m,
                flank,
                a,
                b,
                sign,
                delta,
                rate,
                impact_rate,
                sigma,
                separation_slope_m,
                hub_lever_m,
                pit,
                share,
            });
        }
    }
}

/// The hub torques \[N m\] (driving, driven; each in its gear's direction of rotation) of the
/// flank's separation depending on the hub angles, for teeth carrying `contact_n` \[N\]: the
/// generalised forces `-F d delta / d phi` of the contact potential. On the driving hub the
/// roll-dependent separation's `F de/dsigma R_a / p_b` (relief and profile), on each hub its
/// eccentricity's `-F d(offset)/d(phi)`, the change of its lever arm.
#[inline]
pub fn separation_torques(
    model: &Model,
    mesh: &Mesh,
    fl: &FlankState,
    contact_n: f64,
) -> (f64, f64) {
    let r_a = model.gears[mesh.driving].base_radius_m;
    let t_a = contact_n * fl.separation_slope_m * r_a / mesh.base_pitch_m;
    if fl.hub_lever_m == [0.0; 2] {
        return (t_a, 0.0);
    }
    (t_a - contact_n * fl.hub_lever_m[0], -contact_n * fl.hub_lever_m[1])
}

/// Hub torques \[N m\] (driving, driven; each in its gear's direction of rotation) of a flank
/// in contact whose teeth carry `contact_n` \[N\]: those of the separation
/// ([`separation_torques`]), and the friction force `friction_n` ([`friction_force`]) at lever
/// arms `rho_a`, `rho_b` from the base tangent points, taken where the flank stands on its own
/// path of contact ([`path_roll`]).
#[inline]
pub fn hub_torques(
    model: &Model,
    mesh: &Mesh,
    fl: &FlankState,
    contact_n: f64,
    friction_n: f64,
) -> (f64, f64) {
    let (mut t_a, mut t_b) = separation_torques(model, mesh, fl, contact_n);
    if let Some(p) = mesh.path.filter(|_| mesh.friction > 0.0) {
        let rho_a = p.start_m + path_roll(mesh, fl) * mesh.base_pitch_m;
        let rho_b = p.tangents_m - rho_a;
        t_a -= friction_n * rho_a;
        t_b += friction_n * rho_b;
    }
    (t_a, t_b)
}

/// Where a flank's contact point stands on its own path of contact \[base pitches from the
/// driving gear's end\]: the roll position on the drive flank; on the coast flank its mirror
/// `contact_ratio - sigma`. The coast flank's path is the drive path reflected through the
/// line of centres, run the other way (the driven gear drives it, so its contact begins at the
/// driving gear's tip), so a coast pair that has rolled `sigma` into its zone stands where a
/// drive pair stands at `contact_ratio - sigma`, at the same distances from the base tangent
/// points. With it the coast flank's friction has the drive flank's form: the same lever arms,
/// reversal at the pitch point, and a loss `mu F |v_slide|`.
#[inline]
pub fn path_roll(mesh: &Mesh, fl: &FlankState) -> f64 {
    match fl.flank {
        Flank::Drive => fl.sigma,
        Flank::Coast => mesh.contact_ratio - fl.sigma,
    }
}

/// The Coulomb friction force \[N\] of a flank whose normal load is `normal_n`: `mu F`,
/// signed by the direction of sliding, which reverses at the pitch point (of the flank's own
/// path: [`path_roll`]); 0 without a path of contact. `omega_a` is the driving hub's speed
/// (its sign fixes the direction of sliding).
///
/// `roll_half_width_pitches` > 0 gives the force's mean over the roll interval
/// `sigma +- roll_half_width_pitches` instead of its value at `sigma`: the sign becomes
/// `clamp((sigma - sigma_pitch) / half_width, -1, 1)`. An integrator that applies a force
/// evaluated at one instant as an impulse over a step passes the half-width the pair rolls in
/// that step; then the reversal acts at its true time inside the step (to O(h^2) in the
/// impulse, as if located), not at the step whose sample first sees the new sign, whose
/// timing error would recur at every reversal with the step grid's beat against the mesh and
/// fill the transmission error with broadband noise. The mean of a sign over an interval
/// about `sigma` keeps the sign of `sigma - sigma_pitch`, so friction still only dissipates.
#[inline]
pub fn friction_force(
    mesh: &Mesh,
    fl: &FlankState,
    normal_n: f64,
    omega_a: f64,
    roll_half_width_pitches: f64,
) -> f64 {
    match mesh.path {
        Some(p) if mesh.friction > 0.0 => {
            let from_pitch = path_roll(mesh, fl) - p.pitch_point_pitches;
            let side = if roll_half_width_pitches > 0.0 {
                (from_pitch / roll_half_width_pitches).clamp(-1.0, 1.0)
            } else {
                from_pitch.signum()
            };
            mesh.friction * normal_n * side * omega_a.signum()
        }
        _ => 0.0,
    }
}

/// The mesh damper's share `share` \[N\] of a flank carrying `force` on side `sign`, clipped
/// so that the flank's total load `sign force + share` never pulls.
#[inline]
pub fn damper_share(sign: f64, force: f64, share: f64) -> f64 {
    if sign * (sign * force + share) < 0.0 { -sign * force } else { share }
}

/// A mesh's normal load along the line of action \[N\], drive flank positive: its contact
/// forces plus the mesh damper's shares (the `mesh<i>_force` signal, the bearings' load).
#[inline]
pub fn normal_load(contacts: &[ContactState]) -> f64 {
    contacts.iter().map(|c| c.sign * c.force + c.hub_n).sum()
}

/// Linearised stiffness of a pair in contact \[N/m\]: the two teeth's bending springs in
/// series with the contact's linearised stiffness `kc_n_m` ([`contact_stiffness`]).
#[inline]
pub fn pair_stiffness(k_a: f64, k_b: f64, kc_n_m: f64) -> f64 {
    pair_stiffness_of_compliances(1.0 / k_a, 1.0 / k_b, kc_n_m)
}

/// [`pair_stiffness`] from the teeth's compliances `1 / k` \[m/N\], derived once per tooth.
#[inline]
pub fn pair_stiffness_of_compliances(compliance_a: f64, compliance_b: f64, kc_n_m: f64) -> f64 {
    1.0 / (compliance_a + compliance_b + 1.0 / kc_n_m)
}

/// Linearised contact stiffness `dF/ddelta` \[N/m\] of a flank at penetration `delta` whose
/// Hertz force is `hertz_n`: `n K delta^(n-1) = n F / delta`, and with a pit the sum of the
/// face's and the pit floor's parts.
#[inline]
pub fn contact_stiffness(mesh: &Mesh, delta: f64, pit: Option<Pit>, hertz_n: f64) -> f64 {
    match pit {
        None => mesh.exponent * hertz_n / delta,
        Some(p) => {
            let floor = delta - p.depth_m;
            let part = |d: f64| if d > 0.0 { mesh.exponent * hertz(mesh, d) / d } else { 0.0 };
            (1.0 - p.width_ratio) * part(delta) + p.width_ratio * part(floor)
        }
    }
}

/// The mesh damper's coefficient \[N s/m\] when the pairs in contact have stiffness
/// `k_mesh_n_m` in all: `2 zeta sqrt(k_mesh m_e)`; 0 without a damper.
#[inline]
pub fn mesh_damper(mesh: &Mesh, k_mesh_n_m: f64) -> f64 {
    mesh.damping.map_or(0.0, |d| 2.0 * d.ratio * (k_mesh_n_m * d.equivalent_mass_kg).sqrt())
}

/// The Lankarani-Nikravesh damping coefficient \[N s/m\] of a flank whose Hertz force is
/// `hertz_n`, given the approach speed remembered from its onset: `chi F / v_minus`, or 0 for
/// a contact that began too gently to be an impact: with an `impact_threshold_m_s`, the
/// teeth's own approach at onset ([`FlankState::impact_rate`]) must reach it. The kinematic
/// approach through a tip relief is left out of that test: at a mesh frequency of 2 kHz a
/// 100 um relief per pitch alone approaches at 0.2 m/s, so every normal engagement would
/// count as an impact and be damped as one.
#[inline]
pub fn ln_coefficient(mesh: &Mesh, hertz_n: f64, onset: Onset) -> f64 {
    match mesh.impact_threshold_m_s {
        Some(th) if onset.impact_m_s < th => 0.0,
        _ => hertz_n * mesh.ln_factor / onset.approach_m_s.max(mesh.approach_velocity_floor_m_s),
    }
}

/// What [`PairMemory`] remembers of a contact's onset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Onset {
    /// Approach speed at onset \[m/s\].
    pub approach_m_s: f64,
    /// The teeth's own approach speed at onset ([`FlankState::impact_rate`]) \[m/s\].
    pub impact_m_s: f64,
    /// Whether the pair was in contact at its very first evaluation in the zone (it entered
    /// already loaded: a hard engagement).
    pub on_entry: bool,
    /// Whether this evaluation is the contact's first.
    pub fresh: bool,
}

/// Range `lo..=hi` of pair numbers in the contact zone at mesh position `s` \[pitches\].
/// The range never holds more than `ceil(contact_ratio)` pairs (at most 3, as validated), so a
/// state that has run away (a huge or non-finite position) cannot overflow the contact lists:
/// a non-finite position gives an empty range and the run's divergence check reports it.
pub fn zone(s: f64, contact_ratio: f64) -> (i64, i64) {
    if !s.is_finite() {
        return (1, 0);
    }
    let hi = floor_i64(s);
    // m > s - contact_ratio
    let lo = floor_i64(s - contact_ratio) + 1;
    let most_pairs = -floor_i64(-contact_ratio); // ceil(contact_ratio)
    (lo.max(hi.saturating_sub(most_pairs - 1)), hi)
}

/// `x.floor() as i64`, to the bit, without a call: x86_64's baseline has no rounding
/// instruction, so `f64::floor` is a library call, three per mesh and evaluation here.
/// Truncation (saturating, as `as` is) is the floor of a number at or above zero and of an
/// integer; a negative number with a fraction is one more than its floor.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t.saturating_sub(1) } else { t }
}

/// Tooth index (0-based) of pair `m` on a gear with `z` teeth.
pub fn tooth_of(m: i64, z: usize) -> usize {
    m.rem_euclid(z as i64) as usize
}

/// The teeth of pair `m` on gears of `teeth` = (driving, driven) teeth: [`tooth_of`] each,
/// or stepped from `previous`, the teeth of pair `previous.0`, when that is at most one pair
/// away (a zone moves by a pair at a time).
#[inline]
pub fn pair_teeth(
    m: i64,
    teeth: (usize, usize),
    previous: Option<(i64, (usize, usize))>,
) -> (usize, usize) {
    let step = |t: usize, z: usize, by: i64| match by {
        0 => t,
        1 if t + 1 == z => 0,
        1 => t + 1,
        _ if t == 0 => z - 1,
        _ => t - 1,
    };
    match previous.map(|(p, pt)| (m.wrapping_sub(p), pt)) {
        Some((by @ -1..=1, (ta, tb))) => (step(ta, teeth.0, by), step(tb, teeth.1, by)),
        _ => (tooth_of(m, teeth.0), tooth_of(m, teeth.1)),
    }
}

/// Hertz part `K delta^n` for `delta > 0`, else 0.
#[inline]
pub fn hertz(mesh: &Mesh, delta: f64) -> f64 {
    if delta <= 0.0 {
        0.0
    } else if mesh.exponent == 1.5 {
        mesh.hertz_k * delta * delta.sqrt()
    } else {
        mesh.hertz_k * delta.powf(mesh.exponent)
    }
}

/// Contact potential `K delta^(n+1) / (n+1)` \[J\].
pub fn potential(mesh: &Mesh, delta: f64) -> f64 {
    if delta <= 0.0 {
        0.0
    } else {
        mesh.hertz_k * delta.powf(mesh.exponent + 1.0) / (mesh.exponent + 1.0)
    }
}

/// The Hertz force of a flank \[N\]: [`hertz`], or with a pit over a share w of the face,
/// `(1 - w) K delta^n + w K (delta - d)^n` (the face outside the pit touches at the
/// penetration, the pit's floor `d` deeper): the contact stiffness lost over the pit's width
/// (Chaari, Baccar, Abbes and Haddar 2008) while the pit is deeper than the penetration.
#[inline]
pub fn flank_hertz(mesh: &Mesh, delta: f64, pit: Option<Pit>) -> f64 {
    match pit {
        None => hertz(mesh, delta),
        Some(p) => {
            (1.0 - p.width_ratio) * hertz(mesh, delta)
                + p.width_ratio * hertz(mesh, delta - p.depth_m)
        }
    }
}

/// The contact potential of a flank \[J\], the integral of [`flank_hertz`].
pub fn flank_potential(mesh: &Mesh, delta: f64, pit: Option<Pit>) -> f64 {
    match pit {
        None => potential(mesh, delta),
        Some(p) => {
            (1.0 - p.width_ratio) * potential(mesh, delta)
                + p.width_ratio * potential(mesh, delta - p.depth_m)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The friction a kick applies for a step whose roll spans `sigma +- w` is the mean of the
    /// plain Coulomb law over that roll (midpoint quadrature of it, an independent answer),
    /// and it never pushes the way of sliding.
    #[test]
    fn the_kicks_friction_is_the_coulomb_laws_mean_over_the_steps_roll() {
        let (model, _) = crate::validate(&crate::presets::rig()).unwrap();
        let mesh = &model.meshes[0];
        let pitch = mesh.path.expect("the rig has a path of contact").pitch_point_pitches;
        let flank = |sigma: f64| FlankState {
            m: 0,
            flank: Flank::Drive,
            a: 0,
            b: 0,
            sign: 1.0,
            delta: 1e-6,
            rate: 0.0,
            impact_rate: 0.0,
            sigma,
            separation_slope_m: 0.0,
            hub_lever_m: [0.0; 2],
            pit: None,
            share: 1.0,
        };
        let (normal_n, n) = (1000.0, 200_000);
        for omega_a in [300.0, -300.0] {
            for w in [1e-3, 0.02] {
                for offset in [-1.5, -0.7, -0.2, 0.0, 0.3, 0.95, 2.0] {
                    let sigma = pitch + offset * w;
                    let smeared = friction_force(mesh, &flank(sigma), normal_n, omega_a, w);
                    let mean = (0..n)
                        .map(|i| {
                            let s = sigma - w + 2.0 * w * (i as f64 + 0.5) / n as f64;
                            friction_force(mesh, &flank(s), normal_n, omega_a, 0.0)
                        })
                        .sum::<f64>()
                        / n as f64;
                    let scale = mesh.friction * normal_n;
                    assert!((smeared - mean).abs() < 1e-4 * scale, "{offset}: {smeared} vs {mean}");
                    let plain = friction_force(mesh, &flank(sigma), normal_n, omega_a, 0.0);
                    assert!(smeared * plain >= 0.0, "{offset}: {smeared} vs {plain}");
                }
            }
        }
    }

    /// With edge weighting the flanks visited are those whose step roll `sigma +- w` reaches
    /// into the zone, each at the share of that roll inside it (an independent answer: the
    /// intervals' overlap); without, the zone's pairs at share 1.
    #[test]
    fn edge_weighting_visits_the_pairs_whose_step_reaches_the_zone_at_their_share() {
        let (model, _) = crate::validate(&crate::presets::rig()).unwrap();
        let mesh = &model.meshes[0];
        let (cr, r_a) = (mesh.contact_ratio, model.gears[mesh.driving].base_radius_m);
        let (h, s_rate) = (10e-6, 700.0);
        let w = 0.5 * h * s_rate;
        let omega = s_rate * mesh.base_pitch_m / r_a;
        for s in [40.0, 40.0 - 0.3 * w, 40.0 + 0.7 * w, 40.0 + cr - 0.5 * w, 40.0 + cr + 0.2 * w] {
            let phi = s * mesh.base_pitch_m / r_a;
            for step in [Some(h), None] {
                let pos = MeshPosition::following(
                    &model,
                    mesh,
                    (phi, omega),
                    (0.0, 0.0),
                    None,
                    None,
                    step,
                );
                let mut seen = Vec::new();
                for_each_flank(
                    &model,
                    mesh,
                    pos,
                    (0, 0),
                    |_, _| (0.0, 0.0),
                    |fl| {
                        if fl.flank == Flank::Drive {
                            seen.push((fl.m, fl.share));
                        }
                    },
                );
                let s = pos.s;
                let expected: Vec<(i64, f64)> = (35..45)
                    .filter_map(|m| {
                        let sigma = s - m as f64;
                        let share = match step {
                            Some(_) => ((sigma + w).min(cr) - (sigma - w).max(0.0)) / (2.0 * w),
                            None => f64::from(u8::from((0.0..cr).contains(&sigma))),
                        };
                        (share > 0.0).then_some((m, share.min(1.0)))
                    })
                    .collect();
                assert_eq!(seen.len(), expected.len(), "s {s}: {seen:?} vs {expected:?}");
                for ((m, share), (em, es)) in seen.iter().zip(&expected) {
                    assert_eq!(m, em, "s {s}");
                    assert!((share - es).abs() < 1e-9, "s {s} m {m}: {share} vs {es}");
                }
            }
        }
    }

    proptest! {
        /// The zone holds exactly the pairs with `0 <= s - m < contact_ratio`.
        #[test]
        fn zone_is_the_pairs_in_the_contact_zone(s in -1e6f64..1e6, eps in 1.0f64..2.99) {
            let (lo, hi) = zone(s, eps);
            for m in lo - 2..=hi + 2 {
                let inside = (0.0..eps).contains(&(s - m as f64));
                prop_assert_eq!(inside, (lo..=hi).contains(&m), "m {} s {} eps {}", m, s, eps);
            }
            prop_assert!(hi - lo < eps.ceil() as i64);
        }

        /// `floor_i64` is `floor` then `as i64` for every double: non-finite, huge, tiny,
        /// negative zero, integers and halves.
        #[test]
        fn floor_i64_is_the_floor(x in proptest::num::f64::ANY, k in -(1i64 << 54)..(1i64 << 54)) {
            for v in [x, k as f64, k as f64 + 0.5, k as f64 - 0.5, x * 1e-300, -0.0] {
                prop_assert_eq!(floor_i64(v), v.floor() as i64, "{}", v);
            }
        }

        /// Any position, however wild, gives at most ceil(contact_ratio) pairs.
        #[test]
        fn zone_is_bounded(s in proptest::num::f64::ANY, eps in 1.0f64..2.99) {
            let (lo, hi) = zone(s, eps);
            prop_assert!(hi < lo || hi - lo < eps.ceil() as i64);
        }

        /// Pair numbers map onto each gear's teeth in its direction of rotation.
        #[test]
        fn stepped_pair_teeth_are_the_pair_numbers_modulo_the_teeth(
            m0 in -1_000_000i64..1_000_000,
            moves in proptest::collection::vec(-3i64..=3, 1..200),
            za in 1usize..200,
            zb in 1usize..200,
        ) {
            let mut prev = (m0, pair_teeth(m0, (za, zb), None));
            for by in moves {
                let m = prev.0 + by;
                let teeth = pair_teeth(m, (za, zb), Some(prev));
                prop_assert_eq!(teeth, (tooth_of(m, za), tooth_of(m, zb)));
                prev = (m, teeth);
            }
        }

        #[test]
        fn tooth_of_is_the_pair_number_modulo_the_teeth(m in any::<i64>(), z in 1usize..10_000) {
            let t = tooth_of(m, z);
            prop_assert!(t < z);
            prop_assert_eq!(tooth_of(m.wrapping_add(z as i64), z), t);
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    m: i64,
    /// Onset of each flank while it is in contact.
    onset: [Option<Onset>; 2],
    /// Whether this pair has been evaluated since it entered the zone.
    seen: bool,
}

/// Per-mesh memory of which pair flanks are in contact and how each contact began.
#[derive(Debug, Clone)]
pub struct PairMemory {
    slots: [Slot; 8],
}

impl Default for PairMemory {
    fn default() -> Self {
        Self { slots: [Slot { m: i64::MIN, onset: [None; 2], seen: false }; 8] }
    }
}

impl PairMemory {
    /// Records the state of pair `m`'s `flank` at a new position and, while it is in contact,
    /// returns its onset: the approach speed when it began, and whether it was already
    /// touching at the pair's first evaluation in the zone (call [`Self::seen`] after each
    /// evaluation of the pair).
    pub fn update(
        &mut self,
        m: i64,
        flank: Flank,
        in_contact: bool,
        approach_m_s: f64,
        impact_m_s: f64,
    ) -> Option<Onset> {
        let slot = &mut self.slots[m.rem_euclid(8) as usize];
        if slot.m != m {
            *slot = Slot { m, onset: [None; 2], seen: false };
        }
        let f = flank as usize;
        if !in_contact {
            slot.onset[f] = None;
            return None;
        }
        match slot.onset[f] {
            Some(o) => Some(o),
            None => {
                let o = Onset { approach_m_s, impact_m_s, on_entry: !slot.seen, fresh: false };
                slot.onset[f] = Some(o);
                Some(Onset { fresh: true, ..o })
            }
        }
    }

    /// Marks pair `m` as evaluated (call after its flanks have been updated).
    pub fn seen(&mut self, m: i64) {
        let slot = &mut self.slots[m.rem_euclid(8) as usize];
        if slot.m == m {
            slot.seen = true;
        }
    }

    /// The onset remembered for a flank in contact, if any.
    pub fn onset(&self, m: i64, flank: Flank) -> Option<Onset> {
        let slot = &self.slots[m.rem_euclid(8) as usize];
        if slot.m == m { slot.onset[flank as usize] } else { None }
    }
}
