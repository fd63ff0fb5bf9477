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
//! The index is where the anomaly *begins*, not where its energy peaks: a faulty tooth's mesh
//! rings the gears and the housing for a few pitches after it (on the `rig` at 50 N m the
//! largest segment is 1 to 4 pitches late, docs/features.md), and the response is causal, so
//! the first tooth of the run of strong segments that ends at the strongest is the one that
//! started it. Sources: the residual is Stewart's (1977) as Zakrajsek et al. (1993)
//! define it; cutting the TSA by tooth is the "individual tooth" view of McFadden (1987), and the
//! robust z-score is Iglewicz and Hoaglin's (1993) modified z-score. `docs/features.md` has the
//! formulas.

/// The modified z-score above which a tooth's segment is an outlier: Iglewicz and Hoaglin's
/// (1993) recommended cut.
pub const OUTLIER_Z: f64 = 3.5;

/// Weak segments a run of strong ones may hold and still be one run: a lightly damped train
/// (modal damping 1 to 5 %) rings on after a faulty tooth with a beating envelope, whose dips
/// last up to two pitches on the `rig` (docs/features.md).
pub const RUN_GAP_TEETH: usize = 2;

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
    /// The tooth where the worst run of segments begins: going back from the strongest
    /// segment, the earliest tooth whose energy is strong, `E >= max(sqrt(median E x E_max),
    /// median E + 3.5 x 1.4826 MAD)` (half-way between the median and the maximum on a log
    /// scale, and an outlier by the modified z-score), before more than [`RUN_GAP_TEETH`]
    /// weak segments in a row. 1-based, as the
    /// configuration and the `fault_tooth` label count (tooth 1 is index 0, in mesh at angle
    /// 0); NaN when the angle reference does not fix which tooth is which.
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
    let (worst, e_max) = energies
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |best, (t, e)| if e > best.1 { (t, e) } else { best });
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
    let threshold = (median * e_max).sqrt().max(median + OUTLIER_Z * spread);
    let (mut onset, mut at, mut weak) = (worst, worst, 0);
    for _ in 1..z {
        at = (at + z - 1) % z;
        if energies[at] >= threshold {
            onset = at;
            weak = 0;
        } else {
            weak += 1;
            if weak > RUN_GAP_TEETH {
                break;
            }
        }
    }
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
        // The strongest is tooth 7 (49); tooth 6 (36) is above sqrt(16 x 49) = 28 but no
        // outlier (16 + 3.5 x 1.4826 x 12 = 78.3), nor is any other: the run is tooth 7 alone.
        assert_eq!(st.worst_tooth, 7.0);
        // Spread the others out so that 36 stands out: levels 1, 1, 1, 1, 1, 6, 7 give
        // energies 1 x 5, 36, 49; median 1, MAD 0, threshold sqrt(49) = 7: the run is 6-7.
        let r: Vec<f64> = (0..m)
            .map(|j| match tooth_of_point(j, m, z as usize, 0.5) {
                5 => 6.0,
                6 => 7.0,
                _ => 1.0,
            })
            .collect();
        assert_eq!(stats(&r, z, 0.5, true).0.worst_tooth, 6.0);
    }

    #[test]
    fn features_tooth_the_index_is_where_a_ringing_run_begins() {
        // Tooth 17 (index 16) starts a response that rings on: levels 2, 3, 3, 1.5 over teeth
        // 17 to 20, every other tooth 0.1. The strongest segment is tooth 18's (energy 9, the
        // first of the two maxima), the threshold sqrt(0.01 x 9) = 0.3 (the MAD is 0): the run
        // above it that ends at tooth 18 starts at tooth 17. Wrapping past tooth 30 works
        // alike. Then a run broken by a beat: levels 2, 0.2, 0.2, 3 from tooth 17 on, two weak
        // segments inside, is still one run from tooth 17; three weak ones end it.
        let (m, z) = (900usize, 30u32);
        let levels = |first: usize| {
            move |t: usize| match (t + z as usize - first) % z as usize {
                0 => 2.0,
                1 | 2 => 3.0,
                3 => 1.5,
                _ => 0.1,
            }
        };
        for first in [16usize, 28] {
            let level = levels(first);
            let r: Vec<f64> = (0..m)
                .map(|j| {
                    let t = tooth_of_point(j, m, z as usize, 0.5);
                    if j % 2 == 0 { level(t) } else { -level(t) }
                })
                .collect();
            let (st, e) = stats(&r, z, 0.5, true);
            assert_eq!(e[(first + 1) % 30], 9.0);
            assert_eq!(st.worst_tooth, (first + 1) as f64, "run from index {first}");
            assert_eq!(st.energy_ratio, 9.0 / 0.01f64.max(e[(first + 10) % 30]));
        }
        let beat = |gap: usize| {
            let r: Vec<f64> = (0..m)
                .map(|j| {
                    let t = tooth_of_point(j, m, z as usize, 0.5);
                    let level = match t.wrapping_sub(16) {
                        0 => 2.0,
                        k if k <= gap => 0.2,
                        k if k == gap + 1 => 3.0,
                        _ => 0.1,
                    };
                    if j % 2 == 0 { level } else { -level }
                })
                .collect();
            stats(&r, z, 0.5, true).0.worst_tooth
        };
        assert_eq!(beat(2), 17.0);
        assert_eq!(beat(3), 21.0);
        // A run that covers every tooth (a uniform level) ends nowhere: the walk stops after
        // one turn, at the tooth after the strongest.
        let flat: Vec<f64> = (0..m).map(|j| if j % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let (st, _) = stats(&flat, z, 0.0, true);
        assert_eq!(st.worst_tooth, 2.0);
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
