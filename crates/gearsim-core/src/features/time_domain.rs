//! Time-domain statistics of one signal: mean, std, RMS, peak, peak-to-peak, crest factor,
//! kurtosis, skewness, shape factor and impulse factor (definitions in `docs/features.md`).
//!
//! One pass over the samples, on `d = x - c` with a shift `c` estimated from a strided
//! subsample: the moments about the mean then follow from those about `c` by the binomial
//! expansion with no catastrophic cancellation, because `c` is within a few standard deviations
//! of the mean. The naive one-pass form (sums of powers of `x` itself) would cancel for signals
//! such as `mesh1_force`, a large mean with a small ripple; two passes would cost twice the
//! memory traffic.

/// Below this ratio of standard deviation to RMS the centred signal is round-off, not signal:
/// skewness and kurtosis are reported as NaN rather than as the moments of rounding error.
/// An f64 sample resolves about 1e-16 of its magnitude, so 1e-10 leaves a wide margin while
/// staying far below any physical ripple.
pub const DEGENERATE_STD_RATIO: f64 = 1e-10;

/// The time-domain statistics of a signal. Moments are population moments (divide by N), as in
/// numpy's defaults; dimensionless ratios of a zero denominator are NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStats {
    /// Arithmetic mean \[signal unit\].
    pub mean: f64,
    /// Population standard deviation, `sqrt(mean((x - mean)^2))` \[signal unit\].
    pub std: f64,
    /// Root mean square `sqrt(mean(x^2))` \[signal unit\].
    pub rms: f64,
    /// Peak `max |x|` \[signal unit\].
    pub peak: f64,
    /// Peak-to-peak `max x - min x` \[signal unit\].
    pub peak_to_peak: f64,
    /// Crest factor `peak / rms` \[-\].
    pub crest_factor: f64,
    /// Kurtosis `m4 / m2^2` (not the excess: a Gaussian reads 3) \[-\].
    pub kurtosis: f64,
    /// Skewness `m3 / m2^1.5` \[-\].
    pub skewness: f64,
    /// Shape factor `rms / mean(|x|)` \[-\].
    pub shape_factor: f64,
    /// Impulse factor `peak / mean(|x|)` \[-\].
    pub impulse_factor: f64,
}

impl TimeStats {
    /// All fields NaN: the statistics of an empty signal.
    pub const NAN: Self = Self {
        mean: f64::NAN,
        std: f64::NAN,
        rms: f64::NAN,
        peak: f64::NAN,
        peak_to_peak: f64::NAN,
        crest_factor: f64::NAN,
        kurtosis: f64::NAN,
        skewness: f64::NAN,
        shape_factor: f64::NAN,
        impulse_factor: f64::NAN,
    };
}

/// Computes [`TimeStats`] of `x` (NaN everywhere for an empty slice).
pub fn time_stats(x: &[f64]) -> TimeStats {
    if x.is_empty() {
        return TimeStats::NAN;
    }
    let mut sums = MomentSums::about_estimated_mean(x);
    sums.add(x);
    sums.finish()
}

/// Lanes of [`MomentSums`]: sample `g` of a signal goes to lane `g % 2`.
const LANES: usize = 2;

/// The running sums of [`time_stats`]' single pass, fed one block of the signal after the
/// other ([`MomentSums::add`]), so that a caller can interleave them with another pass over
/// the same samples while they are in cache. Each sum has two lanes, sample `g` going to lane
/// `g % 2` whatever the blocks, so the result never depends on how the signal was cut.
#[derive(Debug, Clone)]
pub(crate) struct MomentSums {
    shift: f64,
    /// Samples added so far: the parity of the next sample's lane.
    count: usize,
    /// Sums of `d`, `d^2`, `d^3`, `d^4` (`d = x - shift`), `x^2` and `|x|`, per lane.
    sums: [[f64; LANES]; 6],
    lo: [f64; LANES],
    hi: [f64; LANES],
}

impl MomentSums {
    /// Empty sums for the signal `x`, about an estimate of its mean (see the module doc);
    /// `x` is then added, in one or more blocks.
    pub(crate) fn about_estimated_mean(x: &[f64]) -> Self {
        Self {
            shift: shift_estimate(x),
            count: 0,
            sums: [[0.0; LANES]; 6],
            lo: [f64::INFINITY; LANES],
            hi: [f64::NEG_INFINITY; LANES],
        }
    }

    /// Adds the next samples of the signal. Not inlined: the sums then leave the loop through
    /// memory, lane beside lane, and the optimiser packs each sum's two lanes into one SSE2
    /// register. Inlined into `finish`, it paired the lanes of different sums instead (as the
    /// final reductions do), which took half as many samples per cycle.
    #[inline(never)]
    pub(crate) fn add(&mut self, x: &[f64]) {
        let (shift, added) = (self.shift, x.len());
        let Self { sums: [s1, s2, s3, s4, sum_sq, sum_abs], lo, hi, .. } = self;
        let mut lane = |l: usize, v: f64| {
            let d = v - shift;
            let d2 = d * d;
            s1[l] += d;
            s2[l] += d2;
            s3[l] += d2 * d;
            s4[l] += d2 * d2;
            sum_sq[l] += v * v;
            sum_abs[l] += v.abs();
            // Plain comparisons (not f64::min) compile to vector min/max instructions.
            lo[l] = if v < lo[l] { v } else { lo[l] };
            hi[l] = if v > hi[l] { v } else { hi[l] };
        };
        let mut x = x;
        if self.count % LANES == 1
            && let Some((&v, rest)) = x.split_first()
        {
            lane(1, v);
            x = rest;
        }
        let chunks = x.chunks_exact(LANES);
        let tail = chunks.remainder();
        for c in chunks {
            for l in 0..LANES {
                lane(l, c[l]);
            }
        }
        for (l, &v) in tail.iter().enumerate() {
            lane(l, v);
        }
        self.count += added;
    }

    /// The statistics of the samples added (NaN everywhere for none).
    pub(crate) fn finish(&self) -> TimeStats {
        if self.count == 0 {
            return TimeStats::NAN;
        }
        let n = self.count as f64;
        let shift = self.shift;
        let [s1, s2, s3, s4, sum_sq, sum_abs] = self.sums;
        let total = |a: [f64; LANES]| a.iter().sum::<f64>() / n;
        let (r1, r2, r3, r4) = (total(s1), total(s2), total(s3), total(s4));
        if !(r2.is_finite() && r4.is_finite()) {
            // A diverged signal (NaN or infinite samples): nothing here is meaningful.
            return TimeStats::NAN;
        }
        let mean = shift + r1;
        // Central moments from the moments about the shift (binomial expansion).
        let m2 = (r2 - r1 * r1).max(0.0);
        let m3 = r3 - 3.0 * r1 * r2 + 2.0 * r1 * r1 * r1;
        let m4 = r4 - 4.0 * r1 * r3 + 6.0 * r1 * r1 * r2 - 3.0 * r1 * r1 * r1 * r1;
        let rms = total(sum_sq).sqrt();
        let mean_abs = total(sum_abs);
        let min = self.lo.iter().copied().fold(f64::INFINITY, f64::min);
        let max = self.hi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let peak = min.abs().max(max.abs());
        let std = m2.sqrt();
        let degenerate = !(std > DEGENERATE_STD_RATIO * rms);
        let (skewness, kurtosis) =
            if degenerate { (f64::NAN, f64::NAN) } else { (m3 / (m2 * std), m4 / (m2 * m2)) };
        TimeStats {
            mean,
            std,
            rms,
            peak,
            peak_to_peak: max - min,
            crest_factor: ratio(peak, rms),
            kurtosis,
            skewness,
            shape_factor: ratio(rms, mean_abs),
            impulse_factor: ratio(peak, mean_abs),
        }
    }
}

/// A cheap estimate of the mean: the mean of at most ~4096 evenly strided samples. Any value
/// within a few standard deviations of the mean serves as the shift of [`time_stats`].
fn shift_estimate(x: &[f64]) -> f64 {
    let stride = (x.len() / 4096).max(1);
    let (mut sum, mut count) = (0.0, 0usize);
    for v in x.iter().step_by(stride) {
        sum += v;
        count += 1;
    }
    let m = sum / count as f64;
    if m.is_finite() { m } else { 0.0 }
}

/// `a / b`, NaN when `b` is zero (a ratio with no meaning rather than an infinity).
pub(crate) fn ratio(a: f64, b: f64) -> f64 {
    if b == 0.0 { f64::NAN } else { a / b }
}

/// Normalised even moment `N^(k/2 - 1) sum(d^k) / (sum(d^2))^(k/2)` of the centred `x`, that is
/// `m_k / m2^(k/2)`: 3 (k = 4), 15 (k = 6), 105 (k = 8) for Gaussian data. This is the form of
/// FM4, M6A, M8A and NA4. NaN when the centred signal is round-off (see
/// [`DEGENERATE_STD_RATIO`], relative to `scale`, the RMS of the signal it was derived from).
pub fn normalized_even_moment(x: &[f64], k: u32, scale: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let (mut s2, mut sk) = (0.0, 0.0);
    for &v in x {
        let d = v - mean;
        let d2 = d * d;
        s2 += d2;
        sk += d2.powi(k as i32 / 2);
    }
    let m2 = s2 / n;
    if !(m2.sqrt() > DEGENERATE_STD_RATIO * scale) {
        return f64::NAN;
    }
    (sk / n) / m2.powi(k as i32 / 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::GaussianRng;

    #[test]
    fn features_time_gaussian_noise_kurtosis_and_skewness_within_sampling_bounds() {
        // Test 2 of issue 3. For N iid normal samples the standard errors are
        // sqrt(24/N) for kurtosis and sqrt(6/N) for skewness; allow 3 of them.
        let n = 1_000_000;
        let mut g = GaussianRng::new(0x5EED);
        let x: Vec<f64> = (0..n).map(|_| 1.5 * g.next_gaussian() + 0.25).collect();
        let s = time_stats(&x);
        let kurt_bound = 3.0 * (24.0 / n as f64).sqrt();
        let skew_bound = 3.0 * (6.0 / n as f64).sqrt();
        eprintln!(
            "gaussian N={n}: kurtosis {:.5} (3 +/- {kurt_bound:.5}), skewness {:.5} (0 +/- {skew_bound:.5})",
            s.kurtosis, s.skewness
        );
        assert!((s.kurtosis - 3.0).abs() < kurt_bound, "kurtosis {}", s.kurtosis);
        assert!(s.skewness.abs() < skew_bound, "skewness {}", s.skewness);
        // Mean and std against their own standard errors (sigma/sqrt(N), sigma/sqrt(2N)).
        assert!((s.mean - 0.25).abs() < 3.0 * 1.5 / (n as f64).sqrt());
        assert!((s.std - 1.5).abs() < 3.0 * 1.5 / (2.0 * n as f64).sqrt());
        // Shape factor of a centred Gaussian is sqrt(pi/2); here the offset changes it, so check
        // only the identity rms^2 = mean^2 + std^2.
        assert!((s.rms * s.rms - (s.mean * s.mean + s.std * s.std)).abs() < 1e-9);
    }

    #[test]
    fn features_time_impulse_train_matches_closed_form() {
        // Test 3 of issue 3: x = A every P-th sample, else 0. With p = 1/P:
        // rms = A sqrt(p), crest = 1/sqrt(p), kurtosis = (1 - 3p + 3p^2) / (p (1 - p)),
        // skewness = (1 - 2p) / sqrt(p (1 - p)), shape = 1/sqrt(p), impulse = 1/p.
        for &(period, amp) in &[(10usize, 2.0f64), (37, -0.5), (250, 7.0)] {
            let n = period * 4000;
            let x: Vec<f64> = (0..n).map(|i| if i % period == 0 { amp } else { 0.0 }).collect();
            let s = time_stats(&x);
            let p = 1.0 / period as f64;
            let sign = amp.signum();
            let want_kurt = (1.0 - 3.0 * p + 3.0 * p * p) / (p * (1.0 - p));
            let want_skew = sign * (1.0 - 2.0 * p) / (p * (1.0 - p)).sqrt();
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            eprintln!(
                "impulse train P={period}: crest {:.6} (closed form {:.6}), kurtosis {:.6} ({:.6})",
                s.crest_factor,
                p.sqrt().recip(),
                s.kurtosis,
                want_kurt
            );
            assert!(rel(s.crest_factor, 1.0 / p.sqrt()) < 1e-12);
            assert!(rel(s.kurtosis, want_kurt) < 1e-9);
            assert!(rel(s.skewness, want_skew) < 1e-9);
            assert!(rel(s.rms, amp.abs() * p.sqrt()) < 1e-12);
            assert!(rel(s.shape_factor, 1.0 / p.sqrt()) < 1e-12);
            assert!(rel(s.impulse_factor, 1.0 / p) < 1e-12);
            assert!(rel(s.peak_to_peak, amp.abs()) < 1e-15);
        }
    }

    #[test]
    fn features_time_sine_closed_form_and_degenerate_signals() {
        // A sine sampled P = 2000 times per period over whole periods: rms A/sqrt2, crest sqrt2,
        // kurtosis 1.5 exactly; mean |x| is the sampled (2A/P) cot(pi/P), not quite 2A/pi.
        let (n, p) = (100_000, 2000.0);
        let x: Vec<f64> =
            (0..n).map(|i| 3.0 * (2.0 * std::f64::consts::PI * i as f64 / p).sin()).collect();
        let s = time_stats(&x);
        assert!((s.rms - 3.0 / 2f64.sqrt()).abs() < 1e-12);
        assert!((s.kurtosis - 1.5).abs() < 1e-12);
        assert!((s.crest_factor - 2f64.sqrt()).abs() < 1e-12);
        let mean_abs = 3.0 * 2.0 / p / (std::f64::consts::PI / p).tan();
        assert!((s.shape_factor - 3.0 / 2f64.sqrt() / mean_abs).abs() < 1e-11);
        // The same sine on a large offset (a force with a small ripple): the shifted one-pass
        // moments lose nothing to the offset.
        let big: Vec<f64> = x.iter().map(|v| v + 1e6).collect();
        let b = time_stats(&big);
        assert!((b.kurtosis - 1.5).abs() < 1e-9 && b.skewness.abs() < 1e-9, "{b:?}");
        assert!((b.std - 3.0 / 2f64.sqrt()).abs() < 1e-9);
        // A constant: moments undefined, not round-off.
        let c = vec![1234.5; 1000];
        let s = time_stats(&c);
        assert_eq!(s.std, 0.0);
        assert!(s.kurtosis.is_nan() && s.skewness.is_nan());
        assert_eq!(s.crest_factor, 1.0);
        assert!(time_stats(&[]).rms.is_nan());
    }
}
