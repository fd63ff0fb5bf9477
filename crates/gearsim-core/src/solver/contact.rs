//! Tooth-pair contact shared by the integrators: which pairs are in the contact zone (the
//! `s_mesh` rule) and their penetration ([`for_each_flank`]), the Hertz / Lankarani-Nikravesh
//! law (eq. 10), the per-pair memory of the approach velocity at contact onset, and the record
//! of a flank in contact ([`ContactState`]) that the sample writer and the energy read.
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
    /// Contact force \[N\], never negative.
    pub force: f64,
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
    /// Penetration \[m\]: positive when the flanks overlap.
    pub delta: f64,
    /// Approach rate `d delta / dt` \[m/s\].
    pub rate: f64,
}

/// Position of mesh `mesh` \[base pitches\] for the driving gear's hub angle `phi_driving_rad`.
#[inline]
pub fn position(model: &Model, mesh: &Mesh, phi_driving_rad: f64) -> f64 {
    model.gears[mesh.driving].base_radius_m * phi_driving_rad / mesh.base_pitch_m
}

/// Calls `f` for both flanks (the coast flank only when the mesh has one) of every pair
/// `m` in `lo..=hi` of mesh `mesh`. `first` gives the first global tooth of the driving and
/// driven gears; `tooth(g, t)` the absolute displacement \[m\] and velocity \[m/s\] of global
/// tooth `t` of gear `g` along the line of action.
#[inline]
pub fn for_each_flank(
    model: &Model,
    mesh: &Mesh,
    (lo, hi): (i64, i64),
    first: (usize, usize),
    tooth: impl Fn(usize, usize) -> (f64, f64),
    mut f: impl FnMut(FlankState),
) {
    let (za, zb) = (model.gears[mesh.driving].teeth(), model.gears[mesh.driven].teeth());
    for m in lo..=hi {
        let a = first.0 + tooth_of(m, za);
        let b = first.1 + tooth_of(m, zb);
        let ((qa, va), (qb, vb)) = (tooth(mesh.driving, a), tooth(mesh.driven, b));
        for (flank, sign, gap) in
            [(Flank::Drive, 1.0, Some(mesh.gap_m)), (Flank::Coast, -1.0, mesh.coast_gap_m)]
        {
            let Some(gap) = gap else { continue };
            let delta = sign * (qa - qb) - gap;
            let rate = sign * (va - vb);
            f(FlankState { m, flank, a, b, sign, delta, rate });
        }
    }
}

/// Range `lo..=hi` of pair numbers in the contact zone at mesh position `s` \[pitches\].
/// The range never holds more than `ceil(contact_ratio)` pairs (at most 3, as validated), so a
/// state that has run away (a huge or non-finite position) cannot overflow the contact lists:
/// a non-finite position gives an empty range and the run's divergence check reports it.
pub fn zone(s: f64, contact_ratio: f64) -> (i64, i64) {
    if !s.is_finite() {
        return (1, 0);
    }
    let hi = s.floor() as i64;
    // m > s - contact_ratio
    let lo = (s - contact_ratio).floor() as i64 + 1;
    (lo.max(hi.saturating_sub(contact_ratio.ceil() as i64 - 1)), hi)
}

/// Tooth index (0-based) of pair `m` on a gear with `z` teeth.
pub fn tooth_of(m: i64, z: usize) -> usize {
    m.rem_euclid(z as i64) as usize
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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

        /// Any position, however wild, gives at most ceil(contact_ratio) pairs.
        #[test]
        fn zone_is_bounded(s in proptest::num::f64::ANY, eps in 1.0f64..2.99) {
            let (lo, hi) = zone(s, eps);
            prop_assert!(hi < lo || hi - lo < eps.ceil() as i64);
        }

        /// Pair numbers map onto each gear's teeth in its direction of rotation.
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
    /// Approach velocity at onset while the flank is in contact.
    v_minus: [Option<f64>; 2],
}

/// Per-mesh memory of which pair flanks are in contact and their approach velocity at onset.
#[derive(Debug, Clone)]
pub struct PairMemory {
    slots: [Slot; 8],
}

impl Default for PairMemory {
    fn default() -> Self {
        Self { slots: [Slot { m: i64::MIN, v_minus: [None; 2] }; 8] }
    }
}

impl PairMemory {
    /// Records the state of pair `m`'s `flank` at a new position and returns the approach
    /// velocity to use in the damping term while it is in contact: the value at onset, never
    /// below the floor.
    pub fn update(
        &mut self,
        m: i64,
        flank: Flank,
        in_contact: bool,
        approach_m_s: f64,
        floor_m_s: f64,
    ) -> f64 {
        let slot = &mut self.slots[m.rem_euclid(8) as usize];
        if slot.m != m {
            *slot = Slot { m, v_minus: [None; 2] };
        }
        let f = flank as usize;
        if !in_contact {
            slot.v_minus[f] = None;
            return floor_m_s;
        }
        *slot.v_minus[f].get_or_insert(approach_m_s.max(floor_m_s))
    }

    /// The approach velocity remembered for a flank in contact, if any.
    pub fn v_minus(&self, m: i64, flank: Flank) -> Option<f64> {
        let slot = &self.slots[m.rem_euclid(8) as usize];
        if slot.m == m { slot.v_minus[flank as usize] } else { None }
    }
}
