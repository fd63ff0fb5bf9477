//! Amplitude and phase demodulation of a mesh harmonic in a TSA (McFadden 1986, 1987): the band
//! of orders around the harmonic, its sidebands included, taken alone as an analytic signal;
//! its modulus is the amplitude modulation, its phase less the carrier's the phase
//! modulation. A cracked or soft tooth meshes late and weakly once per revolution: a local
//! dip of the envelope and a step or spike of the phase at that tooth, which the kurtosis of
//! each and the phase's peak pick up ([`Demodulator::demodulate`]).
//!
//! The band is cut from the TSA's DFT, where shaft order k sits exactly on bin k, so the
//! band-pass filter is exact (bins zeroed, no filter transient). The analytic signal is two
//! real inverse transforms of the band, `x_b` and its Hilbert transform (the band times `-i`):
//! `z = x_b + i H[x_b]`, what `scipy.signal.hilbert` gives for `x_b` (the cross-check test).

use std::f64::consts::TAU;
use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use super::time_domain::normalized_even_moment;

/// The demodulation indicators of one mesh harmonic in one TSA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demodulation {
    /// Kurtosis `m4 / m2^2` of the amplitude envelope `|z|` over the revolution \[-\].
    pub am_kurtosis: f64,
    /// Kurtosis `m4 / m2^2` of the phase modulation \[-\].
    pub pm_kurtosis: f64,
    /// Largest `|phase - mean phase|` over the revolution \[rad\].
    pub pm_peak_rad: f64,
}

impl Demodulation {
    /// All NaN: no TSA, or the band cannot be had.
    pub const NAN: Self =
        Self { am_kurtosis: f64::NAN, pm_kurtosis: f64::NAN, pm_peak_rad: f64::NAN };
}

/// Half-width of the demodulation band \[orders\] of a gear with `teeth` teeth:
/// `floor((teeth - 1) / 2)`, the widest band about one mesh harmonic that shares no order with
/// the band of the next (McFadden takes every sideband up to half-way to the neighbours).
pub fn band_half_width(teeth: u32) -> usize {
    (teeth.saturating_sub(1) / 2) as usize
}

/// Demodulates mesh harmonics of TSAs, reusing FFT plans and buffers.
pub struct Demodulator {
    planner: RealFftPlanner<f64>,
    fwd: Option<Arc<dyn RealToComplex<f64>>>,
    inv: Option<Arc<dyn ComplexToReal<f64>>>,
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    band: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Band-passed TSA `x_b` (the real part of the analytic signal).
    pub real: Vec<f64>,
    /// Its Hilbert transform (the imaginary part).
    pub imag: Vec<f64>,
    /// Amplitude envelope `|z|` of the last demodulation \[signal unit\].
    pub amplitude: Vec<f64>,
    /// Phase modulation of the last demodulation, unwrapped, winding and mean removed \[rad\].
    pub phase: Vec<f64>,
}

impl Default for Demodulator {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Demodulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Demodulator").field("len", &self.real.len()).finish()
    }
}

impl Demodulator {
    /// A demodulator with no plan yet.
    pub fn new() -> Self {
        Self {
            planner: RealFftPlanner::new(),
            fwd: None,
            inv: None,
            input: Vec::new(),
            spectrum: Vec::new(),
            band: Vec::new(),
            scratch: Vec::new(),
            real: Vec::new(),
            imag: Vec::new(),
            amplitude: Vec::new(),
            phase: Vec::new(),
        }
    }

    fn prepare(&mut self, m: usize) {
        if self.inv.as_ref().is_none_or(|p| p.len() != m) {
            let fwd = self.planner.plan_fft_forward(m);
            let inv = self.planner.plan_fft_inverse(m);
            let scratch = fwd.get_scratch_len().max(inv.get_scratch_len());
            self.scratch.resize(scratch, Complex::default());
            self.input.resize(m, 0.0);
            self.spectrum.resize(m / 2 + 1, Complex::default());
            self.band.resize(m / 2 + 1, Complex::default());
            self.fwd = Some(fwd);
            self.inv = Some(inv);
        }
        for v in [&mut self.real, &mut self.imag, &mut self.amplitude, &mut self.phase] {
            v.resize(m, 0.0);
        }
    }

    /// [`Self::demodulate`] of a TSA given as samples (its DFT taken here).
    pub fn demodulate_tsa(
        &mut self,
        tsa: &[f64],
        carrier: usize,
        half_width: usize,
        excluded: &dyn Fn(usize) -> bool,
    ) -> Demodulation {
        let m = tsa.len();
        if m < 16 || tsa.iter().any(|v| !v.is_finite()) {
            return Demodulation::NAN;
        }
        self.prepare(m);
        self.input.copy_from_slice(tsa);
        let fwd = self.fwd.clone().expect("plan prepared");
        fwd.process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
            .expect("buffer sizes come from the plan");
        let spectrum = std::mem::take(&mut self.spectrum);
        let d = self.demodulate(&spectrum, m, carrier, half_width, excluded);
        self.spectrum = spectrum;
        d
    }

    /// Demodulates shaft order `carrier` of a TSA of `m` points whose unnormalised DFT (bins
    /// 0..=m/2, as realfft gives it) is `spectrum`: the band of orders `carrier +- half_width`,
    /// less the orders `excluded` says are another mesh's lines (never the carrier itself),
    /// taken as an analytic signal. NaN when the band does not fit below the Nyquist order,
    /// the carrier is order 0 or the spectrum is not finite.
    ///
    /// The phase is unwrapped along the revolution, its winding (a whole number of turns, when
    /// sidebands outweigh the carrier) removed as a ramp, and its mean removed.
    pub fn demodulate(
        &mut self,
        spectrum: &[Complex<f64>],
        m: usize,
        carrier: usize,
        half_width: usize,
        excluded: &dyn Fn(usize) -> bool,
    ) -> Demodulation {
        if carrier == 0
            || carrier <= half_width
            || carrier + half_width >= m / 2
            || spectrum.len() != m / 2 + 1
            || spectrum.iter().any(|c| !(c.re.is_finite() && c.im.is_finite()))
        {
            return Demodulation::NAN;
        }
        self.prepare(m);
        let inv = self.inv.clone().expect("plan prepared");
        let (lo, hi) = (carrier - half_width, carrier + half_width);
        let keep = |k: usize| k == carrier || (k >= lo && k <= hi && !excluded(k));
        let scale = 1.0 / m as f64;
        // The band (real part), then the band times -i (its Hilbert transform).
        for (pass, out) in [&mut self.real, &mut self.imag].into_iter().enumerate() {
            for (k, (b, s)) in self.band.iter_mut().zip(spectrum).enumerate() {
                *b = match (keep(k), pass) {
                    (false, _) => Complex::default(),
                    (true, 0) => *s,
                    (true, _) => Complex::new(s.im, -s.re),
                };
            }
            inv.process_with_scratch(&mut self.band, out, &mut self.scratch)
                .expect("buffer sizes come from the plan");
            out.iter_mut().for_each(|v| *v *= scale);
        }
        // Baseband phase: the analytic signal turned back by the carrier, `c j` reduced modulo
        // m first so the angle stays exact over the revolution.
        let mut previous = 0.0;
        let mut unwrapped = 0.0;
        for j in 0..m {
            let (re, im) = (self.real[j], self.imag[j]);
            self.amplitude[j] = re.hypot(im);
            let turn = TAU * ((carrier * j) % m) as f64 / m as f64;
            let (s, c) = turn.sin_cos();
            // z e^{-i turn}
            let psi = (im * c - re * s).atan2(re * c + im * s);
            unwrapped = if j == 0 { psi } else { unwrapped + wrap(psi - previous) };
            previous = psi;
            self.phase[j] = unwrapped;
        }
        let winding = self.phase[m - 1] + wrap(self.phase[0] - previous) - self.phase[0];
        let turns = (winding / TAU).round();
        let mut mean = 0.0;
        for (j, p) in self.phase.iter_mut().enumerate() {
            *p -= turns * TAU * j as f64 / m as f64;
            mean += *p;
        }
        mean /= m as f64;
        self.phase.iter_mut().for_each(|p| *p -= mean);
        let amp_rms = (self.amplitude.iter().map(|a| a * a).sum::<f64>() * scale).sqrt();
        Demodulation {
            am_kurtosis: normalized_even_moment(&self.amplitude, 4, amp_rms),
            // The phase is an angle: its natural scale is a radian.
            pm_kurtosis: normalized_even_moment(&self.phase, 4, 1.0),
            pm_peak_rad: self.phase.iter().fold(0.0, |p, v| p.max(v.abs())),
        }
    }
}

/// `a` wrapped into (-pi, pi].
#[inline]
fn wrap(a: f64) -> f64 {
    let w = a - TAU * (a / TAU).round();
    if w <= -std::f64::consts::PI { w + TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn theta(j: usize, m: usize) -> f64 {
        TAU * j as f64 / m as f64
    }

    fn none(_: usize) -> bool {
        false
    }

    /// Kurtosis `m4 / m2^2` of a function sampled at the TSA points, computed directly.
    fn kurtosis_of(f: impl Fn(f64) -> f64, m: usize) -> f64 {
        let v: Vec<f64> = (0..m).map(|j| f(theta(j, m))).collect();
        let mean = v.iter().sum::<f64>() / m as f64;
        let m2 = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m as f64;
        let m4 = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / m as f64;
        m4 / (m2 * m2)
    }

    #[test]
    fn features_demod_pure_am_and_pm_give_their_modulations_back() {
        // 30 teeth, M = 1024. AM: (1 + 0.3 cos th) cos(30 th): the envelope is exactly
        // 1 + 0.3 cos th, whose kurtosis is that of a cosine, 3/2; no phase modulation.
        let (m, z) = (1024, 30);
        let mut d = Demodulator::new();
        let am: Vec<f64> = (0..m)
            .map(|j| (1.0 + 0.3 * theta(j, m).cos()) * (z as f64 * theta(j, m) + 0.4).cos())
            .collect();
        let r = d.demodulate_tsa(&am, z, band_half_width(z as u32), &none);
        for j in 0..m {
            assert!((d.amplitude[j] - (1.0 + 0.3 * theta(j, m).cos())).abs() < 1e-12);
        }
        assert!((r.am_kurtosis - 1.5).abs() < 1e-9, "{r:?}");
        assert!(r.pm_peak_rad < 1e-12 && r.pm_kurtosis.is_nan(), "{r:?}");
        // PM: cos(30 th + 0.8 sin th): Jacobi-Anger puts sidebands at 30 +- n with J_n(0.8),
        // J_15(0.8) < 1e-18, so the 14-order band holds the whole signal: the phase is
        // 0.8 sin th (peak 0.8, kurtosis 3/2), the envelope flat (AM kurtosis undefined).
        let beta = 0.8;
        let pm: Vec<f64> =
            (0..m).map(|j| (z as f64 * theta(j, m) + beta * theta(j, m).sin()).cos()).collect();
        let r = d.demodulate_tsa(&pm, z, band_half_width(z as u32), &none);
        for j in 0..m {
            assert!((d.phase[j] - beta * theta(j, m).sin()).abs() < 1e-9, "point {j}");
        }
        assert!((r.pm_peak_rad - beta).abs() < 1e-6 && (r.pm_kurtosis - 1.5).abs() < 1e-6);
        assert!(r.am_kurtosis.is_nan() || (d.amplitude.iter().all(|a| (a - 1.0).abs() < 1e-9)));
    }

    #[test]
    fn features_demod_one_late_tooth_is_a_phase_spike_with_its_kurtosis() {
        // A tooth that meshes late: a phase lag of 0.3 rad at th0, gaussian of width 0.4 rad
        // (1.3 tooth pitches: what a band of +-9 orders resolves), on the second mesh harmonic
        // of a 20-tooth gear, plus a strong line of another mesh at order 47 inside the band,
        // which the exclusion must remove. Expected: the phase modulation is the imposed lag
        // less its mean, up to the band's truncation: the spectrum of e^{i g} at 9 orders from
        // the carrier is about 2e-3 of the lag (its gaussian terms exp(-(9 w)^2 / 2) and, for
        // g^2 / 2, exp(-(9 w)^2 / 4) lag / 2).
        let (m, z, h) = (2048, 20usize, 2usize);
        let (th0, w, lag) = (2.0, 0.4, 0.3);
        let g = |th: f64| {
            let d = (th - th0 + PI).rem_euclid(TAU) - PI;
            -lag * (-(d / w).powi(2) / 2.0).exp()
        };
        let x: Vec<f64> = (0..m)
            .map(|j| {
                let th = theta(j, m);
                (h as f64 * z as f64 * th + g(th)).sin() + 0.7 * (47.0 * th).cos()
            })
            .collect();
        let mut d = Demodulator::new();
        let excluded = |k: usize| k == 47;
        let r = d.demodulate_tsa(&x, h * z, band_half_width(z as u32), &excluded);
        let mean = (0..m).map(|j| g(theta(j, m))).sum::<f64>() / m as f64;
        let worst =
            (0..m).map(|j| (d.phase[j] - (g(theta(j, m)) - mean)).abs()).fold(0.0, f64::max);
        assert!(worst < 0.02 * lag, "worst phase error {worst}");
        let expected_k = kurtosis_of(g, m);
        eprintln!("late tooth: {r:?}, imposed phase kurtosis {expected_k:.2}, error {worst:.4}");
        assert!((r.pm_kurtosis / expected_k - 1.0).abs() < 0.05, "{r:?}");
        assert!((r.pm_peak_rad - (lag + mean)).abs() < 0.02 * lag);
        // Left in, the other mesh's line beats with the carrier: the envelope swings by 0.7
        // and the phase modulation is no longer the tooth's.
        let r_in = d.demodulate_tsa(&x, h * z, band_half_width(z as u32), &none);
        assert!(r_in.pm_peak_rad > 0.6, "{r_in:?}");
    }

    #[test]
    fn features_demod_winding_phase_and_bad_bands() {
        // Sidebands stronger than the carrier: the envelope circles the origin and the phase
        // winds a whole turn per revolution; the winding is a ramp, removed.
        let (m, z) = (512, 20);
        let x: Vec<f64> =
            (0..m).map(|j| 0.2 * (20.0 * theta(j, m)).cos() + (21.0 * theta(j, m)).cos()).collect();
        let mut d = Demodulator::new();
        let r = d.demodulate_tsa(&x, z, band_half_width(z as u32), &none);
        // Phase of 0.2 + e^{i th}, less the ramp th: the phase of 1 + 0.2 e^{-i th} (peak
        // asin(0.2) between the points), odd about th = 0, so of mean 0.
        for j in 0..m {
            let th = theta(j, m);
            let expected = (-0.2 * th.sin()).atan2(1.0 + 0.2 * th.cos());
            assert!((d.phase[j] - expected).abs() < 1e-12, "point {j}");
        }
        let peak = (0..m).map(|j| d.phase[j].abs()).fold(0.0, f64::max);
        assert!(r.pm_peak_rad == peak && (peak - 0.2f64.asin()).abs() < 1e-5, "{r:?}");
        // The band must fit under the Nyquist order and above order 0.
        assert_eq!(d.demodulate_tsa(&x, 250, 9, &none).pm_peak_rad.to_bits(), f64::NAN.to_bits());
        assert!(d.demodulate_tsa(&x, 5, 9, &none).am_kurtosis.is_nan());
        assert!(d.demodulate_tsa(&x[..8], 2, 1, &none).pm_kurtosis.is_nan());
        assert!((wrap(3.5 * PI) - (-0.5 * PI)).abs() < 1e-12 && wrap(PI) == PI && wrap(-PI) == PI);
    }
}
