//! Tooth-resolved indicators of a gear's TSA: its residual signal cut into one segment per
//! tooth, each segment's energy, and how far the worst tooth stands out of the others
//! ([`tooth_stats`]).
//!
//! A global energy (ER, FM0, NA4) mixes one soft tooth with the random pitch and profile errors
//! of all the others; the energy of each tooth's own stretch of the TSA keeps them apart, and the
//! worst tooth's index says where the fault is. The outlier statistics are robust (median and
//! median absolute deviation over the teeth), so the worst tooth does not inflate the spread it
//! is measured against.
//!
//! The index is where the segment energy *rises* most, not where it peaks: a faulty tooth's mesh
//! rings the gears and the housing for many pitches after it, with a beating envelope whose
//! strongest segment can lie a pitch or half a turn late (on the `rig` at 50 N m and more, up
//! to 14 pitches, docs/features.md), while the pitches just before the faulty tooth are the
//! quietest of the turn: the ringing of its previous passage has died out. The response is
//! causal, so the tooth where the log energy steps up from the quiet pitches before it is the
//! one that started it. Sources: the residual is Stewart's (1977) as Zakrajsek et al. (1993)
//! define it; cutting the TSA by tooth is the "individual tooth" view of McFadden (1987), and the
//! robust z-score is Iglewicz and Hoaglin's (1993) modified z-score; locating the onset by the
//! largest step between the means of a window after and a window before is the classical
//! change-point statistic (Basseville and Nikiforov 1993), applied here to log energies.
//! `docs/features.md` has the formulas.

/// Weights of the log energies of a tooth and of the tooth after it in its rise
/// ([`ToothStats::worst_tooth`]). Two teeth, because on the `rig` the housing's response to a
/// gear-1 fault peaks a pitch after the faulty tooth's segment; the tooth's own weight the
/// larger, so that an anomaly confined to one segment is given to that tooth and not to the
/// one before it. Chosen on 480 ideal-gear cases of the `rig` and checked on 384 others
/// (docs/features.md, "Tooth-resolved indicators").
pub const RISE_AFTER_WEIGHTS: [f64; 2] = [0.6, 0.4];

/// Teeth before a tooth whose mean log energy its rise is measured from (fewer on a gear of
/// fewer than 5 teeth, so that the two windows never overlap).
pub const RISE_BEFORE_TEETH: usize = 3;

/// Floor of a segment energy, relative to the median, before its logarithm: a silent segment
/// of a synthetic residual must not give an infinite rise.
const LOG_FLOOR: f64 = 1e-12;

/// Scale of the median absolute deviation that makes it estimate the standard deviation of
/// Gaussian data (`1 / Phi^-1(3/4)`).
pub const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// The tooth-resolved indicators of one gear in one TSA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToothStats {
    /// Largest tooth segment energy over the median segment energy \[-\]: about 1 plus noise for
    /// a uniform gear, large for one tooth unlike the rest.
    pub energy_ratio: f64,
    /// Robust z-score of the worst tooth, `(E_max - median E) / (1.4826 MAD(E))` \[-\].
    pub robust_z: f64,
    /// The tooth where the log segment energy rises most: the argmax over teeth t of
    /// `0.6 ln E_t + 0.4 ln E_(t+1) - mean(ln E_(t-3), ln E_(t-2), ln E_(t-1))`, the teeth
    /// counted round the gear ([`RISE_AFTER_WEIGHTS`], [`RISE_BEFORE_TEETH`]); the lowest such
    /// tooth on a tie. 1-based, as the configuration and the `fault_tooth` label count (tooth 1
    /// is index 0, in mesh at angle 0); NaN when the angle reference does not fix which tooth
    /// is which.
    pub worst_tooth: f64,
}

impl ToothStats {
    /// All NaN: no TSA, or nothing to measure.
    pub const NAN: Self =
        Self { energy_ratio: f64::NAN, robust_z: f64::NAN, worst_tooth: f64::NAN };
}

/// The tooth whose segment holds TSA point `j` of `m`, for a gear of `teeth` teeth whose
/// tooth t starts at angle `2 pi (t + offset) / teeth`: `floor(j teeth / m - offset) mod teeth`.
#[inline]
pub fn tooth_of_point(j: usize, m: usize, teeth: usize, offset: f64) -> usize {
    let pitch = j as f64 * teeth as f64 / m as f64 - offset;
    (pitch.floor() as i64).rem_euclid(teeth as i64) as usize
}

/// Cuts `residual` (one revolution of the gear, point j at gear angle `2 pi j / M`) into
/// `teeth` segments, tooth t's from angle `2 pi (t + offset) / teeth` on, and returns the
/// outlier statistics of their energies. `energies` receives each tooth's mean square (tooth 0
/// first) and `sorted` is scratch; both are resized here and reused across calls.
///
/// The energy is the mean of `r^2` over a segment's points, not their sum, as segments of
/// `M / teeth` points differ by one point when `M` is not a multiple of the teeth. `indexed =
/// false` reports the worst tooth as NaN (see [`super::TachoRef::indexed`]). Fewer than 3
/// teeth, fewer than 2 points per tooth, a non-finite residual, or a zero median: all NaN.
pub fn tooth_stats(
    residual: &[f64],
    teeth: u32,
    offset: f64,
    indexed: bool,
    energies: &mut Vec<f64>,
    sorted: &mut Vec<f64>,
) -> ToothStats {
    let (m, z) = (residual.len(), teeth as usize);
    if z < 3 || m < 2 * z || residual.iter().any(|v| !v.is_finite()) {
        return ToothStats::NAN;
    }
    energies.clear();
    energies.resize(z, 0.0);
    sorted.clear();
    sorted.resize(z, 0.0);
    // `sorted` counts points per tooth first, then holds the energies sorted.
    for (j, &r) in residual.iter().enumerate() {
        let t = tooth_of_point(j, m, z, offset);
        energies[t] += r * r;
        sorted[t] += 1.0;
    }
    for (e, &n) in energies.iter_mut().zip(sorted.iter()) {
        *e /= n;
    }
    let e_max = energies.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    sorted.copy_from_slice(energies);
    let median = median_in_place(sorted);
    for v in sorted.iter_mut() {
        *v = (*v - median).abs();
    }
    let mad = median_in_place(sorted);
    if !(median > 0.0) {
        return ToothStats::NAN;
    }
    let spread = MAD_TO_SIGMA * mad;
    // `sorted` is free again: it holds the log energies.
    for (l, &e) in sorted.iter_mut().zip(energies.iter()) {
        *l = e.max(LOG_FLOOR * median).ln();
    }
    let before = RISE_BEFORE_TEETH.min(z - RISE_AFTER_WEIGHTS.len());
    let at = |t: usize, k: isize| sorted[(t as isize + k).rem_euclid(z as isize) as usize];
    let rise = |t: usize| {
        let after: f64 =
            RISE_AFTER_WEIGHTS.iter().enumerate().map(|(k, w)| w * at(t, k as isize)).sum();
        let prior: f64 = (1..=before).map(|k| at(t, -(k as isize))).sum::<f64>() / before as f64;
        after - prior
    };
    let (onset, _) = (0..z)
        .map(|t| (t, rise(t)))
        .fold((0, f64::NEG_INFINITY), |best, (t, r)| if r > best.1 { (t, r) } else { best });
    ToothStats {
        energy_ratio: e_max / median,
        robust_z: if spread > 0.0 { (e_max - median) / spread } else { f64::NAN },
        worst_tooth: if indexed { (onset + 1) as f64 } else { f64::NAN },
    }
}

/// The median of `v` (the mean of the two middle values for an even length), reordering `v`.
fn median_in_place(v: &mut [f64]) -> f64 {
    let n = v.len();
    let (_, &mut upper, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        upper
    } else {
        let lower = v[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower + upper)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::GaussianRng;
    use std::f64::consts::PI;

    fn stats(r: &[f64], teeth: u32, offset: f64, indexed: bool) -> (ToothStats, Vec<f64>) {
        let (mut e, mut s) = (Vec::new(), Vec::new());
        let st = tooth_stats(r, teeth, offset, indexed, &mut e, &mut s);
        (st, e)
    }

    #[test]
    fn features_tooth_segments_follow_the_teeth_and_the_offset() {
        // M = 1024 points, 30 teeth: 34 or 35 points a tooth, every point on exactly one tooth,
        // tooth t starting at the first point at or past angle 2 pi (t + offset) / 30.
        for offset in [0.0, 0.5, -0.25] {
            let mut counts = [0usize; 30];
            for j in 0..1024 {
                let t = tooth_of_point(j, 1024, 30, offset);
                counts[t] += 1;
                let pitch = j as f64 * 30.0 / 1024.0;
                let lo = (t as f64 + offset).rem_euclid(30.0);
                let into = (pitch - lo).rem_euclid(30.0);
                assert!(into < 1.0, "offset {offset}: point {j} at pitch {pitch} on tooth {t}");
            }
            assert!(counts.iter().all(|&c| c == 34 || c == 35), "{counts:?}");
            assert_eq!(counts.iter().sum::<usize>(), 1024);
        }
    }

    #[test]
    fn features_tooth_a_burst_on_one_tooth_gives_its_index_and_the_known_ratio() {
        // A residual of unit-variance white noise with a burst of amplitude 3 (a sine over its
        // whole segment, mean square 4.5) on tooth 17 (index 16) of a 30-tooth gear. Expected:
        // worst tooth 17; its segment energy 1 + 4.5 against a median near 1, so the ratio
        // near 5.5 within the sampling spread of a mean square of 34 points (sd sqrt(2/34)).
        let (m, z) = (1024usize, 30u32);
        let mut g = GaussianRng::new(35);
        let mut r: Vec<f64> = (0..m).map(|_| g.next_gaussian()).collect();
        for (j, v) in r.iter_mut().enumerate() {
            if tooth_of_point(j, m, z as usize, 0.0) == 16 {
                let phase = (j as f64 * z as f64 / m as f64).fract();
                *v += 3.0 * (2.0 * PI * 4.0 * phase).sin();
            }
        }
        let (st, e) = stats(&r, z, 0.0, true);
        assert_eq!(st.worst_tooth, 17.0);
        let mut sorted = e.clone();
        sorted.sort_by(f64::total_cmp);
        let median = 0.5 * (sorted[14] + sorted[15]);
        assert!((median - 1.0).abs() < 3.0 * (2.0f64 / 34.0).sqrt() / 5.0, "median {median}");
        assert!((st.energy_ratio * median - e[16]).abs() < 1e-12);
        assert!((e[16] - 5.5).abs() < 4.0 * (2.0f64 / 34.0).sqrt() * 2.5, "burst {}", e[16]);
        // The modified z-score against the teeth's own spread, recomputed from the energies.
        let mut dev: Vec<f64> = e.iter().map(|v| (v - median).abs()).collect();
        dev.sort_by(f64::total_cmp);
        let mad = 0.5 * (dev[14] + dev[15]);
        assert!((st.robust_z - (e[16] - median) / (MAD_TO_SIGMA * mad)).abs() < 1e-9);
        assert!(st.robust_z > 10.0, "z {}", st.robust_z);
        // Unindexed reference: same statistics, no index.
        let (un, _) = stats(&r, z, 0.0, false);
        assert!(un.worst_tooth.is_nan() && un.robust_z == st.robust_z);
        // A uniform gear (noise only): the worst tooth is no outlier. A mean square of 34
        // Gaussian points is chi^2_34 / 34; the largest of 30 exceeds 2.5 (chi^2_34 > 85) with
        // a probability under 1e-4, which with the MAD of chi^2_34 / 34 (about 0.16) bounds
        // the z-score near 7.
        let noise: Vec<f64> = (0..m).map(|_| g.next_gaussian()).collect();
        let (flat, _) = stats(&noise, z, 0.0, true);
        assert!(flat.robust_z < 7.0 && flat.energy_ratio < 2.5, "{flat:?}");
    }

    #[test]
    fn features_tooth_exact_energies_of_a_deterministic_residual() {
        // Tooth t carries a constant level +-(t + 1) over its segment (offset 0.5 pitch), so its
        // energy is (t + 1)^2 exactly.
        let (m, z) = (700usize, 7u32);
        let r: Vec<f64> = (0..m)
            .map(|j| (tooth_of_point(j, m, z as usize, 0.5) + 1) as f64)
            .map(|a| if a == 3.0 { -a } else { a })
            .collect();
        let (st, e) = stats(&r, z, 0.5, true);
        let expected: Vec<f64> = (1..=7).map(|a: i32| f64::from(a * a)).collect();
        assert_eq!(e, expected);
        // Median 16; |E - 16| = 15, 12, 7, 0, 9, 20, 33, whose median is 12.
        assert_eq!(st.energy_ratio, 49.0 / 16.0);
        assert_eq!(st.robust_z, (49.0 - 16.0) / (MAD_TO_SIGMA * 12.0));
        // The log energies are 2 ln(t + 1): the rise of tooth t is 2 (0.6 ln(t + 1) + 0.4
        // ln(t + 2) - mean of ln over the three teeth before), round the gear. It is largest
        // for tooth 4 (index 3), teeth 1 to 3 before it: 2 (0.6 ln 4 + 0.4 ln 5 - ln 6 / 3) =
        // 1.757.
        let rise = |t: usize| {
            let l = |k: isize| 2.0 * (((t as isize + k).rem_euclid(7) + 1) as f64).ln();
            0.6 * l(0) + 0.4 * l(1) - (l(-1) + l(-2) + l(-3)) / 3.0
        };
        assert!((rise(3) - 1.757).abs() < 1e-3 && (0..7).all(|t| t == 3 || rise(t) < rise(3)));
        assert_eq!(st.worst_tooth, 4.0);
    }

    /// A residual of level `level(t)` on tooth t's segment (offset 0.5), alternating in sign.
    fn levels(m: usize, z: u32, level: impl Fn(usize) -> f64) -> Vec<f64> {
        (0..m)
            .map(|j| {
                let a = level(tooth_of_point(j, m, z as usize, 0.5));
                if j % 2 == 0 { a } else { -a }
            })
            .collect()
    }

    #[test]
    fn features_tooth_the_index_is_where_the_log_energy_steps_up() {
        let (m, z) = (900usize, 30u32);
        // One loud segment (energy a^2 among energies 1): the rise is 0.6 ln a^2 at that tooth,
        // 0.4 ln a^2 at the tooth before, negative for the three after. Wrapping round works
        // alike.
        for first in [16usize, 0, 29] {
            let r = levels(m, z, |t| if t == first { 3.0 } else { 1.0 });
            let (st, e) = stats(&r, z, 0.5, true);
            assert_eq!(e[first], 9.0);
            assert_eq!(st.worst_tooth, (first + 1) as f64, "burst on index {first}");
        }
        // A fault that rings on with a beating envelope (levels from tooth 17 on: 1.5, 1, 0.8,
        // then growing back to 3 fourteen teeth later and fading), after three quiet teeth (0.2)
        // and a ringing tail of the turn before (0.5): the strongest segment is 14 teeth late,
        // the largest step up from the quiet teeth is at tooth 17.
        let envelope = [
            1.5, 1.0, 0.8, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.5, 2.8, 2.9, 3.0, 2.0, 1.2,
            0.9,
        ];
        let ring = |t: usize| match (t + 30 - 16) % 30 {
            k if k < envelope.len() => envelope[k],
            k if k >= 27 => 0.2,
            _ => 0.5,
        };
        let (st, e) = stats(&levels(m, z, ring), z, 0.5, true);
        let strongest = (0..30).max_by(|&a, &b| e[a].total_cmp(&e[b])).unwrap();
        assert_eq!(strongest, (16 + 14) % 30);
        assert_eq!(st.worst_tooth, 17.0);
        // A uniform gear: every rise is 0, and the tie goes to the lowest tooth.
        let (st, _) = stats(&levels(m, z, |_| 1.0), z, 0.0, true);
        assert_eq!(st.worst_tooth, 1.0);
        // A gear of 4 teeth, energies 1, 1, 4, 16: two teeth after and two (not three) before,
        // so the windows never overlap. Tooth 3 rises by 0.6 ln 4 + 0.4 ln 16 = 1.94, tooth 4 by
        // 0.6 ln 16 - ln 4 / 2 = 0.97. Three teeth before would wrap onto the tooth after and
        // name tooth 4 (1.20 against 1.02).
        let (st, _) = stats(&levels(400, 4, |t| [1.0, 1.0, 2.0, 4.0][t]), 4, 0.5, true);
        assert_eq!(st.worst_tooth, 3.0);
    }

    #[test]
    fn features_tooth_degenerate_input_is_nan() {
        let (mut e, mut s) = (Vec::new(), Vec::new());
        for (r, z) in [(vec![0.0; 256], 20), (vec![1.0; 30], 20), (vec![1.0; 256], 2)] {
            let st = tooth_stats(&r, z, 0.0, true, &mut e, &mut s);
            assert!(st.energy_ratio.is_nan() && st.worst_tooth.is_nan(), "{r:?} {z}");
        }
        let mut r = vec![1.0; 256];
        r[7] = f64::NAN;
        assert!(tooth_stats(&r, 20, 0.0, true, &mut e, &mut s).robust_z.is_nan());
        // Equal energies on every tooth: ratio 1, no spread to measure against.
        let st = tooth_stats(&vec![2.0; 200], 20, 0.0, true, &mut e, &mut s);
        assert_eq!(st.energy_ratio, 1.0);
        assert!(st.robust_z.is_nan());
    }
}
