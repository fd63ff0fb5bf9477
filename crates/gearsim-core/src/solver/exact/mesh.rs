//! A mesh's contacts over a (sub-)step: its position and the pairs in its zone (whose teeth it
//! holds, see `teeth`), the force each flank in contact carries over the step (Hertz and
//! Lankarani-Nikravesh through the shared contact law, `solver::contact`, with the dampers taken
//! at the mean of the rates before and after the step's impulse), the hub torques of those
//! contacts (relief reaction, friction, the mesh damper), their impulses on the teeth, the work
//! they do for the ledger, and the runtime warnings the steady state's evaluations raise.

use super::subcycling::Clock;
use super::train::Train;
use crate::error::SimError;
use crate::model::{Mesh, Model, Warning};
use crate::solver::EnergyLedger;
use crate::solver::contact::{
    self, ContactState, FlankState, MAX_CONTACTS, MeshPosition, PairMemory,
};

/// The contact force for one step of impulses at a pair whose approach rate (after the drift,
/// before any kick) is `rate`: Hertz part `fe` plus the Lankarani-Nikravesh damper `cd`, with
/// the damper taken at the mean of the rates before and after the step's impulse
/// (Crank-Nicolson, so a pair resting in contact transmits exactly `fe`), and capped at the
/// dead-beat value `2 mu / dt` (a damper that would reverse the relative velocity within one
/// step cannot be resolved at this dt and would ring at the Nyquist rate). Returns the force,
/// the mean rate over the step and whether the cap applied.
#[inline]
fn impulse_force(fe: f64, cd: f64, rate: f64, inv_mu: f64, dt: f64) -> (f64, f64, bool) {
    let raw = 0.5 * dt * cd * inv_mu;
    let x = raw.min(1.0);
    let after = (rate * (1.0 - x) - dt * inv_mu * fe) / (1.0 + x);
    let force = ((rate - after) / (dt * inv_mu)).max(0.0);
    let after = rate - dt * inv_mu * force;
    (force, 0.5 * (rate + after), raw > 1.0)
}

/// A signed viscous force `c v` with the rate taken at the mean of before and after the
/// step's impulse (Crank-Nicolson): `c v / (1 + c h inv_m / 2)`, and that mean rate.
#[inline]
fn damper_force(c: f64, rate: f64, inv_m: f64, h: f64) -> (f64, f64) {
    let f = c * rate / (1.0 + 0.5 * c * h * inv_m);
    (f, rate - 0.5 * h * inv_m * f)
}

/// The work a contact does over a step besides the tooth impulse, kept for the ledger.
#[derive(Clone, Copy, Default)]
struct ContactWork {
    /// Lankarani-Nikravesh damping force and the mean approach rate over the step.
    damping_n: f64,
    mean_rate_m_s: f64,
}

/// One mesh's contact records and what it keeps between evaluations.
pub(super) struct MeshSys {
    memory: PairMemory,
    /// The pairs whose teeth this mesh holds (see `teeth`): its zone at the latest evaluation.
    held: Option<(i64, i64)>,
    /// Its position at the latest evaluation, which the next one steps its teeth from.
    pos: Option<MeshPosition>,
    frozen: Option<(i64, i64)>,
    contacts: [ContactState; MAX_CONTACTS],
    work: [ContactWork; MAX_CONTACTS],
    n: usize,
    /// Hub torques of this mesh's contacts (relief reaction, friction, damper) \[N m\].
    torque_a: f64,
    torque_b: f64,
    /// Mesh damper force along the line of action and its mean hub rate, for the ledger.
    damper_n: f64,
    damper_rate_m_s: f64,
    /// Friction power \[W\] at the latest evaluation.
    friction_w: f64,
    /// `R_a^2 M^-1_aa + R_b^2 M^-1_bb - 2 R_a R_b M^-1_ab`: relative hub mobility on the line
    /// of action \[1/kg\].
    hub_mobility: f64,
    /// `1 / m_a + 1 / m_b` of the two gears' tooth masses \[1/kg\].
    inv_mu: f64,
    /// Evaluations whose Lankarani-Nikravesh damper was capped, and contacts that began on
    /// entering the zone while a relief is configured.
    capped: u64,
    hard_entries: u64,
}

/// The position, rate and zone of `mesh` (the frozen pairs when given) at the train's present
/// hub angles, its teeth stepped from `previous`, the zone's edges weighted for kicks over a
/// step of `edge_step_s` when given (see [`MeshPosition::following`]).
pub(super) fn position(
    model: &Model,
    mesh: &Mesh,
    train: &Train,
    frozen: Option<(i64, i64)>,
    previous: Option<&MeshPosition>,
    edge_step_s: Option<f64>,
) -> MeshPosition {
    let (a, b) = (train.hub(mesh.driving), train.hub(mesh.driven));
    MeshPosition::following(model, mesh, a, b, frozen, previous, edge_step_s)
}

impl MeshSys {
    /// A mesh with no contact yet, whose hubs have the relative `hub_mobility` on the line of
    /// action \[1/kg\] and whose teeth the reduced mass `1 / inv_mu`; `frozen`: the pairs it
    /// always visits (`sim.freeze_pairs`).
    pub fn new(hub_mobility: f64, inv_mu: f64, frozen: Option<(i64, i64)>) -> Self {
        Self {
            memory: PairMemory::default(),
            held: None,
            pos: None,
            frozen,
            contacts: [ContactState::default(); MAX_CONTACTS],
            work: [ContactWork::default(); MAX_CONTACTS],
            n: 0,
            torque_a: 0.0,
            torque_b: 0.0,
            damper_n: 0.0,
            damper_rate_m_s: 0.0,
            friction_w: 0.0,
            hub_mobility,
            inv_mu,
            capped: 0,
            hard_entries: 0,
        }
    }

    /// The flanks in contact at the latest evaluation.
    #[inline]
    pub fn contacts(&self) -> &[ContactState] {
        &self.contacts[..self.n]
    }

    /// The torques of the latest evaluation's contacts on the driving and the driven hub
    /// \[N m\].
    #[inline]
    pub fn hub_torques(&self) -> (f64, f64) {
        (self.torque_a, self.torque_b)
    }

    /// Holds the teeth of the pairs in its zone `lo..=hi` (their states are read and
    /// kicked at every sub-step) and releases those of the pairs that left it.
    fn hold_zone(&mut self, model: &Model, mesh: &Mesh, train: &mut Train, zone: (i64, i64)) {
        let old = self.held;
        if old == Some(zone) {
            return;
        }
        let (za, zb) = (model.gears[mesh.driving].teeth(), model.gears[mesh.driven].teeth());
        let first = (train.gears[mesh.driving].first_tooth, train.gears[mesh.driven].first_tooth);
        let teeth =
            |m: i64| (first.0 + contact::tooth_of(m, za), first.1 + contact::tooth_of(m, zb));
        let inside = |m: i64, z: Option<(i64, i64)>| z.is_some_and(|(lo, hi)| lo <= m && m <= hi);
        // Hold the new pairs before releasing the old, so a tooth in both is never lazy.
        for m in zone.0..=zone.1 {
            if !inside(m, old) {
                let (a, b) = teeth(m);
                train.own.hold(a);
                train.own.hold(b);
            }
        }
        if let Some((lo, hi)) = old {
            for m in lo..=hi {
                if !inside(m, Some(zone)) {
                    let (a, b) = teeth(m);
                    train.own.release(a);
                    train.own.release(b);
                }
            }
        }
        self.held = Some(zone);
    }

    /// Positions changed: finds this mesh's (mesh `mi` of `model`) pairs in contact at the
    /// train's present state, the force each carries over the sub-step of `clock` and the
    /// torques on the hubs; raises `stiffest` to its stiffest contact's `k_c / mu` \[1/s^2\].
    /// A penetration of half a base pitch is a divergence.
    pub fn evaluate(
        &mut self,
        model: &Model,
        mi: usize,
        train: &mut Train,
        clock: &Clock,
        stiffest_out: &mut f64,
    ) -> Result<(), SimError> {
        let mesh = &model.meshes[mi];
        // The zone's edges are weighted over the step's roll only on a relieved mesh: there a
        // pair that switches in or out under load is an accident of the deviations (the
        // relief is meant to unload the edges), and its O(h) switching time is what the
        // step's error is made of. On a mesh without relief every pair switches under load
        // by construction: that is the paper's model and its switching artefact (docs/model.md,
        // "Power balance"), left as it is, bit for bit.
        let edge_step = mesh.relief.map(|_| clock.h);
        let pos = position(model, mesh, train, self.frozen, self.pos.as_ref(), edge_step);
        self.pos = Some(pos);
        self.hold_zone(model, mesh, train, pos.zone);
        let train = &*train;
        let inv_mu = self.inv_mu;
        let first = (train.gears[mesh.driving].first_tooth, train.gears[mesh.driven].first_tooth);
        let h = clock.h;
        let mut flanks: [Option<FlankState>; MAX_CONTACTS] = [None; MAX_CONTACTS];
        let mut pair_k = [0.0f64; MAX_CONTACTS];
        let (mut n, mut stiffest, mut bad) = (0, *stiffest_out, None);
        let (mut capped, mut hard) = (0u64, 0u64);
        // The records are written in place (copying them out and back cost a few percent of a
        // step) while the teeth are read from the train.
        let (memory, contacts, work) = (&mut self.memory, &mut self.contacts, &mut self.work);
        contact::for_each_flank(
            model,
            mesh,
            pos,
            first,
            // Inlined as the free function of the fields it replaced was (an outlined closure
            // made each flank's two tooth reads a call).
            #[inline(always)]
            |g, t| train.tooth_abs(g, t),
            |fl| {
                let onset = memory.update(fl.m, fl.flank, fl.delta > 0.0, fl.rate, fl.impact_rate);
                // A pair is seen once evaluated in the zone proper: one visited just before it
                // that touches there already begins its contact on entry (a hard engagement),
                // one that does not still counts as entering at its first evaluation inside.
                if (fl.flank == contact::Flank::Coast || mesh.coast_gap_m.is_none())
                    && (fl.sigma >= 0.0 || pos.edge_w == 0.0)
                {
                    memory.seen(fl.m);
                }
                let Some(onset) = onset.filter(|_| bad.is_none()) else { return };
                // Half a base pitch deep, the teeth would have passed through each other.
                if !(fl.delta < 0.5 * mesh.base_pitch_m) {
                    bad = Some(fl);
                    return;
                }
                if onset.fresh && onset.on_entry && mesh.relief.is_some() {
                    hard += 1;
                }
                let fe = contact::flank_hertz(mesh, fl.delta, fl.pit);
                let cd = contact::ln_coefficient(mesh, fe, onset);
                let kc = contact::contact_stiffness(mesh, fl.delta, fl.pit, fe);
                // The sub-step is sized on the full stiffness (at an edge the pair has it
                // a step later anyway).
                stiffest = stiffest.max(kc * inv_mu);
                let mut k = contact::pair_stiffness_of_compliances(
                    train.compliance[fl.a],
                    train.compliance[fl.b],
                    kc,
                );
                // At the zone's edges the law acts over its share of the step, and the pair
                // takes that share of the mesh damper (1 elsewhere, where the products are
                // skipped so that no bit moves).
                let (fe, cd) = if fl.share < 1.0 {
                    k *= fl.share;
                    (fl.share * fe, fl.share * cd)
                } else {
                    (fe, cd)
                };
                pair_k[n] = k;
                let (force, mean_rate, cap) = impulse_force(fe, cd, fl.rate, inv_mu, h);
                capped += u64::from(cap);
                contacts[n] = ContactState {
                    a: fl.a,
                    b: fl.b,
                    sign: fl.sign,
                    delta: fl.delta,
                    force,
                    hub_n: 0.0,
                    friction_n: 0.0,
                    pit: fl.pit,
                };
                work[n] = ContactWork { damping_n: force - fe, mean_rate_m_s: mean_rate };
                flanks[n] = Some(fl);
                n += 1;
            },
        );
        if let Some(fl) = bad {
            return Err(clock.diverged(
                format!("mesh{} pair {} ({:?} flank)", mi + 1, fl.m, fl.flank),
                format!(
                    "penetration {:.3e} m exceeds half the base pitch ({:.3e} m)",
                    fl.delta,
                    0.5 * mesh.base_pitch_m
                ),
            ));
        }
        // A too-fast tooth in contact sizes the sub-step as a stiff contact does (once per
        // evaluation, outside the flank loop: models without one pay a single branch).
        if let Some(w2) = &train.ringing {
            for ct in &self.contacts[..n] {
                stiffest = stiffest.max(w2[ct.a]).max(w2[ct.b]);
            }
        }
        let steady = clock.time_s() >= model.config.sim.steady_start_s;
        let omega_a = train.hub(mesh.driving).1;
        let omega_b = train.hub(mesh.driven).1;
        // The mesh damper on the hubs' relative speed along the line of action, shared among
        // the pairs by stiffness, never pulling a flank apart.
        let k_mesh: f64 = pair_k[..n].iter().sum();
        let c = contact::mesh_damper(mesh, k_mesh);
        let (ra, rb) = (train.gears[mesh.driving].r, train.gears[mesh.driven].r);
        let v_rel = ra * omega_a - rb * omega_b;
        let (damper, damper_rate) = if c > 0.0 && k_mesh > 0.0 {
            damper_force(c, v_rel, self.hub_mobility, h)
        } else {
            (0.0, v_rel)
        };
        // The kicks spread this evaluation's force over the step: so is friction's reversal.
        let roll_half_width = 0.5 * h * pos.s_rate.abs();
        let (mut ta, mut tb, mut damper_sum, mut friction_w) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let ct = &mut self.contacts[i];
            let share = if k_mesh > 0.0 { damper * pair_k[i] / k_mesh } else { 0.0 };
            // The flank's total load along its normal may not go below zero.
            let d = contact::damper_share(ct.sign, ct.force, share);
            ct.hub_n = d;
            damper_sum += d;
            let fl = flanks[i].as_ref().expect("a flank per contact");
            ct.friction_n =
                contact::friction_force(mesh, fl, ct.force + ct.sign * d, omega_a, roll_half_width);
            let (a, b) = contact::hub_torques(model, mesh, fl, ct.force, ct.friction_n);
            // What is not the separation's (conservative) reaction is friction.
            let (sa, sb) = contact::separation_torques(model, mesh, fl, ct.force);
            friction_w -= (a - sa) * omega_a + (b - sb) * omega_b;
            ta += a - ra * d;
            tb += b + rb * d;
        }
        self.n = n;
        self.torque_a = ta;
        self.torque_b = tb;
        self.damper_n = damper_sum;
        self.damper_rate_m_s = damper_rate;
        self.friction_w = friction_w;
        // Runtime warnings speak of the steady state, not of the start-up transient.
        if steady {
            self.capped += capped;
            self.hard_entries += hard;
        }
        *stiffest_out = stiffest;
        Ok(())
    }

    /// Half a step `h` \[s\] of the latest evaluation's impulses on the teeth in contact, at
    /// sub-cycling `level`.
    #[inline]
    pub fn half_kick(&self, mesh: &Mesh, train: &mut Train, h: f64, level: usize) {
        for c in &self.contacts[..self.n] {
            let j = c.sign * c.force * h;
            train.tooth_impulse(mesh.driving, c.a, -j, level);
            train.tooth_impulse(mesh.driven, c.b, j, level);
        }
    }

    /// Books the dissipative work of half a step `h` \[s\] of its contacts into `totals`:
    /// the Lankarani-Nikravesh damping, the mesh damper, friction.
    pub fn book_work(&self, h: f64, totals: &mut EnergyLedger) {
        totals.contact_j +=
            h * self.work[..self.n].iter().map(|w| w.damping_n * w.mean_rate_m_s).sum::<f64>();
        totals.mesh_j += h * self.damper_n * self.damper_rate_m_s;
        totals.friction_j += h * self.friction_w;
    }

    /// The runtime warnings of mesh `mi` of `model` (its steady state's capped dampers and
    /// hard engagements, at the time step `dt` \[s\]) into `out`.
    pub fn warnings(&self, model: &Model, mi: usize, dt: f64, out: &mut Vec<Warning>) {
        if self.capped > 0 {
            out.push(Warning {
                code: "damper-capped",
                field: format!("meshes.{mi}.restitution"),
                message: format!(
                    "the Lankarani-Nikravesh damper of mesh {} was capped at the dead-beat value 2 mu / dt in {} contact evaluations of the steady state: at dt = {} s the law's damping (restitution, approach_velocity_floor_m_s) is stronger than the step can resolve, so the step, not the law, sets it there; reduce sim.dt_s, or set meshes.{mi}.impact_threshold_m_s and a mesh_damping_ratio for sustained contact",
                    mi + 1,
                    self.capped,
                    dt
                ),
            });
        }
        if self.hard_entries > 0 {
            // With scatter, the teeth's deviations and the dynamic load they raise take
            // their share of the relief: say so, the remedy is the same.
            let scatter = if model.meshes[mi].scatter.is_some() {
                " (with manufacturing scatter, the pitch and profile deviations of the entering pair and the dynamic load they raise count against the relief too)"
            } else {
                ""
            };
            out.push(Warning {
                code: "hard-engagement",
                field: format!("meshes.{mi}.tip_relief.amount_m"),
                message: format!(
                    "{} tooth pairs of mesh {} entered the contact zone already overlapping in the steady state: the tip relief is smaller than the loaded deflection{scatter}, so those pairs switch in under load; raise tip_relief.amount_m or lower the load",
                    self.hard_entries,
                    mi + 1
                ),
            });
        }
    }
}
