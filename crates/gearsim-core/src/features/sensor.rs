//! Sensor realism for machine-learning datasets: band-limited resampling to a data-acquisition
//! rate, additive Gaussian noise at a given SNR from a seeded stream, and a tachometer pulse
//! signal.
//!
//! The resampler is a Kaiser-windowed sinc evaluated at arbitrary output instants from a table
//! of 512 sub-sample phases (linear interpolation between phases), so any ratio works: an exact
//! 100 kHz to 20 kHz decimation as well as the 66.67 kHz of the PHM 2009 gearbox data. Design:
//! pass band flat to [`RESAMPLE_PASSBAND_FRACTION`] of the lower Nyquist frequency, stop band
//! at least [`RESAMPLE_STOPBAND_DB`] down from the lower Nyquist frequency on, so nothing that
//! would alias survives above -80 dB.

use super::FeatureError;
use super::time_domain::time_stats;
use crate::rng::GaussianRng;

/// Attenuation of the anti-alias filter from the lower Nyquist frequency up \[dB\]. 80 dB keeps
/// aliases below a 16-bit acquisition's quantisation floor (~96 dB full scale for a full-scale
/// signal, here relative to the tone) with margin over the 60 dB the features need.
pub const RESAMPLE_STOPBAND_DB: f64 = 80.0;

/// Upper edge of the flat pass band as a fraction of the lower Nyquist frequency. Real
/// acquisition front ends specify 0.8 to 0.9; 0.8 keeps the filter short (~250 taps at 5x
/// decimation).
pub const RESAMPLE_PASSBAND_FRACTION: f64 = 0.8;

/// Sub-sample phases tabulated for the interpolating filter. With linear interpolation between
/// neighbouring phases the tap error is about (pi f_c / P)^2 / 8, below -120 dB here.
const PHASES: usize = 512;

/// Relative distance from a whole number within which a ratio of rates is taken as that number.
/// A solver rate comes from a decimal time step: 1 / 1e-5 s is 99,999.99999999999 Hz in binary,
/// and 100 kHz to 20 kHz then reads 4.9999999999999995 input samples an output. Taken as is,
/// the output instants fall a hair before the input samples (every output then interpolated
/// between the last two tabulated phases, and a tachometer read one sample early once the
/// shortfall outgrows half an ulp); taken as 5, output j moves by j (5 - 4.9999999999999995)
/// samples, 5e-11 of a sample at the end of a 3 s record (at most 1e-12 of the ratio an output).
pub const WHOLE_RATIO_TOLERANCE: f64 = 1e-12;

/// `fs_in_hz / fs_out_hz`, a whole number when within [`WHOLE_RATIO_TOLERANCE`] of one.
fn input_per_output(fs_in_hz: f64, fs_out_hz: f64) -> f64 {
    let ratio = fs_in_hz / fs_out_hz;
    let whole = ratio.round();
    if whole >= 1.0 && (ratio - whole).abs() <= WHOLE_RATIO_TOLERANCE * ratio {
        whole
    } else {
        ratio
    }
}

/// Modified Bessel function of the first kind, order 0, by its power series (converges for all
/// arguments; the Kaiser betas used here are below 10).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let (mut sum, mut term, mut k) = (1.0, 1.0, 1.0);
    loop {
        term *= q / (k * k);
        sum += term;
        if term < 1e-17 * sum {
            return sum;
        }
        k += 1.0;
    }
}

/// Where a [`Resampler`]'s outputs fall, without its filter's table (which takes
/// milliseconds to design): its length and the input samples per output. What a sweep's
/// up-front check of every case needs of the sensor chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResampleGrid {
    /// Input samples per output sample.
    step: f64,
    /// Half the number of taps.
    half: usize,
    /// Kaiser's beta and the cut-off over the input's Nyquist frequency.
    beta: f64,
    cut: f64,
}

impl ResampleGrid {
    /// The grid of the filter for `fs_in_hz` to `fs_out_hz` (both finite and positive).
    pub fn new(fs_in_hz: f64, fs_out_hz: f64) -> Result<Self, FeatureError> {
        for (field, v) in [("sample_rate_hz", fs_in_hz), ("resample_hz", fs_out_hz)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(FeatureError::range(field, v, "a finite rate > 0 Hz"));
            }
        }
        let nyq = 0.5 * fs_in_hz.min(fs_out_hz);
        let transition_hz = (1.0 - RESAMPLE_PASSBAND_FRACTION) * nyq;
        let cutoff_hz = nyq - 0.5 * transition_hz;
        // Kaiser's design formulas (Oppenheim and Schafer, eq. 7.62-7.63).
        let a = RESAMPLE_STOPBAND_DB;
        let beta = 0.1102 * (a - 8.7);
        let dw = 2.0 * std::f64::consts::PI * transition_hz / fs_in_hz;
        let taps = ((a - 7.95) / (2.285 * dw)).ceil() as usize + 1;
        Ok(Self {
            step: input_per_output(fs_in_hz, fs_out_hz),
            half: taps.div_ceil(2).max(2),
            beta,
            cut: 2.0 * cutoff_hz / fs_in_hz,
        })
    }

    /// Input samples per output sample (a whole number when the rates' ratio is one to
    /// within [`WHOLE_RATIO_TOLERANCE`]).
    pub fn step(&self) -> f64 {
        self.step
    }

    /// Number of filter taps.
    pub fn taps(&self) -> usize {
        2 * self.half
    }

    /// Number of output samples for `n_in` input samples. Only outputs whose whole filter
    /// support lies inside the input are produced (no zero padding and so no edge transient):
    /// half the filter length is lost at each end.
    pub fn output_len(&self, n_in: usize) -> usize {
        if n_in < 2 * self.half + 1 {
            return 0;
        }
        ((n_in - 1 - 2 * self.half) as f64 / self.step).floor() as usize + 1
    }

    /// Position of output sample `j` in input samples (fractional index); its time is this over
    /// the input rate. Used to sample the tachometer angle at the output instants.
    pub fn position(&self, j: usize) -> f64 {
        self.half as f64 + j as f64 * self.step
    }
}

/// A band-limiting resampler from one sample rate to another, built once per rate pair.
#[derive(Debug, Clone)]
pub struct Resampler {
    fs_in: f64,
    fs_out: f64,
    grid: ResampleGrid,
    /// `PHASES + 1` rows of `2 half` taps; row p is the filter at sub-sample offset p / PHASES.
    table: Vec<f64>,
}

impl Resampler {
    /// Designs the filter for `fs_in_hz` to `fs_out_hz` (both finite and positive).
    pub fn new(fs_in_hz: f64, fs_out_hz: f64) -> Result<Self, FeatureError> {
        let grid = ResampleGrid::new(fs_in_hz, fs_out_hz)?;
        let (half, beta, cut) = (grid.half, grid.beta, grid.cut);
        let width = 2 * half;
        let i0_beta = bessel_i0(beta);
        let mut table = vec![0.0; (PHASES + 1) * width];
        for p in 0..=PHASES {
            let frac = p as f64 / PHASES as f64;
            let row = &mut table[p * width..(p + 1) * width];
            for (m, h) in row.iter_mut().enumerate() {
                let u = frac + (half as f64 - 1.0) - m as f64;
                let t = u / half as f64;
                let w = if t.abs() < 1.0 {
                    bessel_i0(beta * (1.0 - t * t).sqrt()) / i0_beta
                } else {
                    0.0
                };
                let x = std::f64::consts::PI * cut * u;
                let sinc = if x.abs() < 1e-12 { 1.0 } else { x.sin() / x };
                *h = cut * sinc * w;
            }
            // Unit gain at DC in every phase, so a constant stays exactly constant.
            let sum: f64 = row.iter().sum();
            row.iter_mut().for_each(|h| *h /= sum);
        }
        Ok(Self { fs_in: fs_in_hz, fs_out: fs_out_hz, grid, table })
    }

    /// Input rate \[Hz\].
    pub fn fs_in(&self) -> f64 {
        self.fs_in
    }

    /// Output rate \[Hz\].
    pub fn fs_out(&self) -> f64 {
        self.fs_out
    }

    /// Input samples per output sample ([`ResampleGrid::step`]).
    pub fn step(&self) -> f64 {
        self.grid.step
    }

    /// Number of filter taps.
    pub fn taps(&self) -> usize {
        self.grid.taps()
    }

    /// Number of output samples for `n_in` input samples ([`ResampleGrid::output_len`]).
    pub fn output_len(&self, n_in: usize) -> usize {
        self.grid.output_len(n_in)
    }

    /// Position of output sample `j` in input samples ([`ResampleGrid::position`]).
    pub fn position(&self, j: usize) -> f64 {
        self.grid.position(j)
    }

    /// Resamples `x` into `out` (cleared first).
    pub fn process(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let n_out = self.output_len(x.len());
        out.reserve(n_out);
        if self.grid.step.fract() == 0.0 {
            // A whole number of input samples per output (100 kHz to 20 kHz): every output
            // lands on phase 0 (its position is a whole number, as the general path below
            // finds it), one stride after the one before. Four outputs' dot products run side
            // by side, each summed in `dot1`'s order (the same bits), so that their chains of
            // additions overlap instead of waiting one for another.
            let (stride, width) = (self.grid.step as usize, self.taps());
            let r0 = &self.table[..width];
            let window = |j: usize| &x[j * stride + 1..j * stride + 1 + width];
            let mut j = 0;
            while j + 4 <= n_out {
                out.extend(dot1x4([window(j), window(j + 1), window(j + 2), window(j + 3)], r0));
                j += 4;
            }
            out.extend((j..n_out).map(|j| dot1(window(j), r0)));
        } else {
            self.process_at_phases(x, n_out, out);
        }
    }

    /// [`Self::process`]'s `n_out` outputs at any ratio: each output's filter interpolated
    /// between its two neighbouring tabulated phases.
    fn process_at_phases(&self, x: &[f64], n_out: usize, out: &mut Vec<f64>) {
        let width = self.taps();
        for j in 0..n_out {
            let u0 = self.position(j);
            let i0 = u0.floor() as usize;
            let pf = (u0 - i0 as f64) * PHASES as f64;
            let p = (pf as usize).min(PHASES - 1);
            let b = pf - p as f64;
            let r0 = &self.table[p * width..(p + 1) * width];
            let r1 = &self.table[(p + 1) * width..(p + 2) * width];
            let xs = &x[i0 + 1 - self.grid.half..i0 + 1 + self.grid.half];
            // An output on a tabulated phase needs one dot product, not two.
            if b == 0.0 {
                out.push(dot1(xs, r0));
            } else {
                let (d0, d1) = dot2(xs, r0, r1);
                out.push(d0 + b * (d1 - d0));
            }
        }
    }
}

/// `x . a` with four independent accumulators (vectorisable).
fn dot1(x: &[f64], a: &[f64]) -> f64 {
    let mut sa = [0.0f64; 4];
    let xc = x.chunks_exact(4);
    let ac = a.chunks_exact(4);
    let (xt, at) = (xc.remainder(), ac.remainder());
    for (xv, av) in xc.zip(ac) {
        for l in 0..4 {
            sa[l] += xv[l] * av[l];
        }
    }
    let mut t = (sa[0] + sa[1]) + (sa[2] + sa[3]);
    for (xv, av) in xt.iter().zip(at) {
        t += xv * av;
    }
    t
}

/// [`dot1`] of four windows `x` with one filter `a`, each summed in `dot1`'s order.
fn dot1x4(x: [&[f64]; 4], a: &[f64]) -> [f64; 4] {
    let [x0, x1, x2, x3] = x;
    let mut s = [[0.0f64; 4]; 4];
    fn chunks(v: &[f64]) -> std::slice::ChunksExact<'_, f64> {
        v.chunks_exact(4)
    }
    let lanes = chunks(a).zip(chunks(x0)).zip(chunks(x1)).zip(chunks(x2)).zip(chunks(x3));
    for ((((av, v0), v1), v2), v3) in lanes {
        // Output by output, lanes innermost: each output's four lanes are a vector.
        for (sk, vk) in s.iter_mut().zip([v0, v1, v2, v3]) {
            for l in 0..4 {
                sk[l] += vk[l] * av[l];
            }
        }
    }
    let mut t = s.map(|sk| (sk[0] + sk[1]) + (sk[2] + sk[3]));
    let tail = a.len() / 4 * 4;
    for (i, av) in a.iter().enumerate().skip(tail) {
        for (tk, xk) in t.iter_mut().zip(x) {
            *tk += xk[i] * av;
        }
    }
    t
}

/// `(x . a, x . b)` with four independent accumulators each (vectorisable).
fn dot2(x: &[f64], a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut sa = [0.0f64; 4];
    let mut sb = [0.0f64; 4];
    let xc = x.chunks_exact(4);
    let ac = a.chunks_exact(4);
    let bc = b.chunks_exact(4);
    let (xt, at, bt) = (xc.remainder(), ac.remainder(), bc.remainder());
    for ((xv, av), bv) in xc.zip(ac).zip(bc) {
        for l in 0..4 {
            sa[l] += xv[l] * av[l];
            sb[l] += xv[l] * bv[l];
        }
    }
    let (mut ta, mut tb) = ((sa[0] + sa[1]) + (sa[2] + sa[3]), (sb[0] + sb[1]) + (sb[2] + sb[3]));
    for ((xv, av), bv) in xt.iter().zip(at).zip(bt) {
        ta += xv * av;
        tb += xv * bv;
    }
    (ta, tb)
}

/// Resamples `x` from `fs_in_hz` to `fs_out_hz` (convenience: designs a filter each call; keep
/// a [`Resampler`] to reuse it).
pub fn resample(x: &[f64], fs_in_hz: f64, fs_out_hz: f64) -> Result<Vec<f64>, FeatureError> {
    let r = Resampler::new(fs_in_hz, fs_out_hz)?;
    let mut out = Vec::new();
    r.process(x, &mut out);
    Ok(out)
}

/// Linear interpolation of `x` at fractional sample positions (clamped to the ends), into
/// `out`. Used for the tachometer angle, which is smooth at the simulation rate.
pub fn interpolate_linear(x: &[f64], positions: impl Iterator<Item = f64>, out: &mut Vec<f64>) {
    out.clear();
    if x.is_empty() {
        return;
    }
    let last = x.len() - 1;
    out.extend(positions.map(|u| {
        let u = u.clamp(0.0, last as f64);
        // `u` is not negative, so truncation is its floor (and no call to libm's `floor`).
        let i = (u as usize).min(last.saturating_sub(1));
        let f = u - i as f64;
        if i == last { x[last] } else { x[i] + f * (x[i + 1] - x[i]) }
    }));
}

/// Adds white Gaussian noise to `x` at `snr_db`, the ratio of the signal's *variance* to the
/// noise variance: the mean is a sensor offset, not signal power (otherwise the large mean of
/// a torque or force would drown its ripple). The stream is seeded by `seed` (use
/// [`crate::rng::stream_seed`] of the case seed and signal name). Returns the noise standard
/// deviation; a constant signal gets none.
pub fn add_noise(x: &mut [f64], snr_db: f64, seed: u64) -> f64 {
    let sigma = time_stats(x).std * 10f64.powf(-snr_db / 20.0);
    add_white_noise(x, sigma, seed)
}

/// Adds white Gaussian noise of standard deviation `sigma` (none when `sigma` is not a finite
/// positive number) from the stream seeded by `seed`; returns the `sigma` used (0 for none).
pub fn add_white_noise(x: &mut [f64], sigma: f64, seed: u64) -> f64 {
    if !(sigma.is_finite() && sigma > 0.0) {
        return 0.0;
    }
    let mut g = GaussianRng::new(seed);
    for v in x.iter_mut() {
        *v += sigma * g.next_gaussian();
    }
    sigma
}

/// A tachometer pulse signal from an unwrapped shaft angle: 1 during the first half of each of
/// the `pulses_per_rev` angular periods per revolution, 0 during the second (a 50 % duty
/// square wave, as an optical or magnetic pick-up squared by its conditioner gives). The
/// rising edges sit at angles `2 pi k / pulses_per_rev`.
pub fn tacho_pulses(angle_rad: &[f64], pulses_per_rev: u32, out: &mut Vec<f64>) {
    out.clear();
    let per_rad = f64::from(pulses_per_rev) / (2.0 * std::f64::consts::PI);
    out.extend(angle_rad.iter().map(|&a| {
        let phase = (a * per_rad).rem_euclid(1.0);
        if phase < 0.5 { 1.0 } else { 0.0 }
    }));
}

/// The unwrapped shaft angle \[rad\] at every sample of a tachometer pulse signal, as a
/// vibration analyst reconstructs it: rising edges found at the half-level crossing
/// (interpolated between samples), edge k at angle `2 pi k / pulses_per_rev`, the angle linear
/// in time between edges (constant speed over each pulse period) and extrapolated with the
/// nearest period's speed before the first and after the last edge. `false` (and `out`
/// cleared) when fewer than two rising edges are found.
pub fn angle_from_pulses(pulses: &[f64], pulses_per_rev: u32, out: &mut Vec<f64>) -> bool {
    out.clear();
    let (lo, hi) =
        pulses.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    if !(hi > lo) {
        return false;
    }
    let th = 0.5 * (lo + hi);
    let edges: Vec<f64> = pulses
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] < th && w[1] >= th)
        .map(|(i, w)| i as f64 + (th - w[0]) / (w[1] - w[0]))
        .collect();
    if edges.len() < 2 {
        return false;
    }
    let step = std::f64::consts::TAU / f64::from(pulses_per_rev);
    let mut k = 0;
    out.extend((0..pulses.len()).map(|i| {
        let t = i as f64;
        while k + 2 < edges.len() && t >= edges[k + 1] {
            k += 1;
        }
        let (t0, t1) = (edges[k], edges[k + 1]);
        step * (k as f64 + (t - t0) / (t1 - t0))
    }));
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A shaft with a once-per-rev speed ripple: the angle rebuilt from 1 and from 30 pulses
    /// per revolution against the true angle. With N pulses the speed is piecewise constant
    /// over 1/N of a revolution, so the error falls with N; the edges themselves are exact to
    /// the half-sample of the square wave.
    #[test]
    fn tacho_angle_follows_the_shaft() {
        let fs = 100_000.0;
        let f_shaft = 24.5;
        let n = 200_000;
        let angle: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                2.0 * PI * f_shaft * t + 0.002 * (2.0 * PI * f_shaft * t).sin()
            })
            .collect();
        let mut errs = Vec::new();
        for ppr in [1u32, 30] {
            let mut pulses = Vec::new();
            tacho_pulses(&angle, ppr, &mut pulses);
            let mut rebuilt = Vec::new();
            assert!(angle_from_pulses(&pulses, ppr, &mut rebuilt));
            // The rebuilt angle counts from the first rising edge: compare increments.
            let (a0, r0) = (angle[n / 4], rebuilt[n / 4]);
            let err = (n / 4..3 * n / 4)
                .map(|i| ((angle[i] - a0) - (rebuilt[i] - r0)).abs())
                .fold(0.0, f64::max);
            errs.push(err);
        }
        // One sample of timing is 2 pi 24.5 / 1e5 = 1.5e-3 rad; the ripple is 2e-3 rad.
        assert!(errs[0] < 5e-3, "{errs:?}");
        assert!(errs[1] < 2e-3 && errs[1] < errs[0], "{errs:?}");
        let mut out = vec![1.0];
        assert!(!angle_from_pulses(&[0.0; 100], 1, &mut out) && out.is_empty());
    }

    /// Amplitude of the component at exactly `f` by least squares on sin and cos.
    fn amplitude_at(x: &[f64], fs: f64, f: f64) -> f64 {
        let (mut ss, mut cc, mut sc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, &v) in x.iter().enumerate() {
            let (s, c) = (2.0 * PI * f * i as f64 / fs).sin_cos();
            ss += s * s;
            cc += c * c;
            sc += s * c;
            xs += v * s;
            xc += v * c;
        }
        let det = ss * cc - sc * sc;
        let a = (xs * cc - xc * sc) / det;
        let b = (xc * ss - xs * sc) / det;
        a.hypot(b)
    }

    #[test]
    fn a_whole_stride_gives_the_bits_of_the_tabulated_phases() {
        // 5x (the DAQ's 100 kHz to 20 kHz, 252 taps), 4x and 3x; lengths that leave outputs
        // after the last group of four, and filters whose length is not a multiple of four.
        for (fs_in, fs_out) in [(100_000.0, 20_000.0), (100_000.0, 25_000.0), (30_000.0, 10_000.0)]
        {
            let r = Resampler::new(fs_in, fs_out).unwrap();
            assert_eq!(r.step().fract(), 0.0);
            for n in [r.taps() + 1, r.taps() + 7, 10_007] {
                let x: Vec<f64> =
                    (0..n).map(|i| (i as f64 * 0.37).sin() + 1e-3 * i as f64).collect();
                let (mut fast, mut each) = (Vec::new(), Vec::new());
                r.process(&x, &mut fast);
                r.process_at_phases(&x, r.output_len(n), &mut each);
                assert_eq!(fast.len(), r.output_len(n));
                let bits = |v: &[f64]| v.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&each), "{fs_in} -> {fs_out} Hz, {n} samples");
            }
        }
    }

    #[test]
    fn features_sensor_resampling_passband_and_alias_rejection() {
        // Test 7 of issue 3: below the new Nyquist (inside the documented pass band, 0.8 of it)
        // a tone keeps its amplitude within 0.5 %; above it, it is at least 60 dB down.
        let fs = 100_000.0;
        let n = 200_000;
        for &fs_out in &[20_000.0, 66_666.67, 200_000.0 / 3.0] {
            let r = Resampler::new(fs, fs_out).unwrap();
            let nyq = 0.5 * fs_out;
            let mut out = Vec::new();
            let mut worst_pass = 0.0f64;
            for &frac in &[0.05, 0.3, 0.6, 0.79] {
                let f = frac * nyq;
                let x: Vec<f64> =
                    (0..n).map(|i| (2.0 * PI * f * i as f64 / fs + 0.4).sin()).collect();
                r.process(&x, &mut out);
                let a = amplitude_at(&out, fs_out, f);
                worst_pass = worst_pass.max((a - 1.0).abs());
                assert!((a - 1.0).abs() < 0.005, "fs_out {fs_out}: tone {f} Hz reads {a}");
            }
            let mut worst_stop = f64::NEG_INFINITY;
            for &frac in &[1.0001, 1.05, 1.3, 1.9] {
                let f = frac * nyq;
                if f >= 0.5 * fs {
                    continue;
                }
                let x: Vec<f64> = (0..n).map(|i| (2.0 * PI * f * i as f64 / fs).sin()).collect();
                r.process(&x, &mut out);
                // The tone folds to |f - fs_out| (all tested tones are below 2 nyq).
                let alias = (f - fs_out).abs();
                let db = 20.0 * amplitude_at(&out, fs_out, alias).log10();
                worst_stop = worst_stop.max(db);
                assert!(db < -60.0, "fs_out {fs_out}: tone {f} Hz aliases at {db:.1} dB");
            }
            eprintln!(
                "resample 100 kHz -> {fs_out} Hz ({} taps): pass-band error {:.4} %, worst alias {worst_stop:.1} dB",
                r.taps(),
                worst_pass * 100.0
            );
        }
    }

    #[test]
    fn features_sensor_noise_hits_requested_snr_and_is_reproducible() {
        let n = 400_000;
        let clean: Vec<f64> = (0..n).map(|i| 5.0 + (i as f64 * 0.01).sin()).collect();
        let mut a = clean.clone();
        let sigma = add_noise(&mut a, 20.0, 99);
        let mut b = clean.clone();
        add_noise(&mut b, 20.0, 99);
        assert_eq!(a, b);
        let noise: Vec<f64> = a.iter().zip(&clean).map(|(x, c)| x - c).collect();
        let s = time_stats(&noise);
        let want = time_stats(&clean).std * 0.1;
        assert!((sigma / want - 1.0).abs() < 1e-12);
        // std of the realised noise against its standard error sigma / sqrt(2 N).
        assert!((s.std - want).abs() < 4.0 * want / (2.0 * n as f64).sqrt());
    }

    #[test]
    fn features_sensor_tacho_pulses_count_revolutions() {
        let n = 10_000;
        let angle: Vec<f64> = (0..n).map(|i| 2.0 * PI * 7.3 * i as f64 / n as f64).collect();
        let mut out = Vec::new();
        tacho_pulses(&angle, 4, &mut out);
        let rising = out.windows(2).filter(|w| w[0] == 0.0 && w[1] == 1.0).count();
        // 7.3 revolutions x 4 pulses: 29 edges after the first (which starts high at angle 0).
        assert_eq!(rising, 29);
    }
}
