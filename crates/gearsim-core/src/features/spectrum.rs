//! One-sided amplitude spectra (full-length periodogram or Welch average), peak picking with
//! sub-bin interpolation, spectral centroid, band power and amplitude look-up near a frequency.
//!
//! [`SpectrumAnalyzer`] owns the realfft planner, the window and every buffer, so a sweep worker
//! that keeps one analyzer computes spectra without allocating once its buffers have grown to
//! the longest signal. The scaling makes a sine of amplitude A read A at its peak after
//! interpolation, whatever its frequency (see `docs/features.md`, "Spectrum").

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};

use super::FeatureError;

/// The analysis window applied to each spectrum segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WindowKind {
    /// Periodic ("DFT-even") Hann, `w\[n\] = 0.5 - 0.5 cos(2 pi n / L)`: -31 dB first side lobe,
    /// side lobes falling 18 dB/octave, 1.5 bins of noise bandwidth (default).
    #[default]
    Hann,
    /// No window: the finest main lobe, but -13 dB side lobes that mask small neighbours.
    Rectangular,
}

impl WindowKind {
    /// Fills `w` with the window of length `w.len()`.
    pub fn fill(self, w: &mut [f64]) {
        let l = w.len() as f64;
        match self {
            Self::Hann => {
                for (i, v) in w.iter_mut().enumerate() {
                    *v = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / l).cos();
                }
            }
            Self::Rectangular => w.fill(1.0),
        }
    }

    /// Magnitude of the window's spectral kernel at `delta` bins from a tone, relative to its
    /// value at the tone, for long windows (`delta` in \[-1, 1\]).
    fn kernel(self, delta: f64) -> f64 {
        let d = delta.abs();
        let sinc = if d < 1e-12 {
            1.0
        } else {
            (std::f64::consts::PI * d).sin() / (std::f64::consts::PI * d)
        };
        match self {
            // sinc(d) / (1 - d^2); the limit at d = 1 is 1/2.
            Self::Hann => {
                if (1.0 - d).abs() < 1e-9 {
                    0.5
                } else {
                    sinc / (1.0 - d * d)
                }
            }
            Self::Rectangular => sinc,
        }
    }

    /// Offset in bins, in \[0, 0.5\], of a tone from its highest bin towards the higher
    /// neighbour, from `alpha` = neighbour / peak amplitude. Closed forms of the ratio of the
    /// window kernel at `1 - d` and `d`: `(1 + d) / (2 - d)` for Hann (Grandke 1983), `d / (1 - d)`
    /// for the rectangular window.
    fn offset_from_ratio(self, alpha: f64) -> f64 {
        let d = match self {
            Self::Hann => (2.0 * alpha - 1.0) / (alpha + 1.0),
            Self::Rectangular => alpha / (1.0 + alpha),
        };
        // Noise can push the ratio outside the range a single tone produces.
        d.clamp(0.0, 0.5)
    }
}

/// A one-sided amplitude spectrum: bin `k` is at `k * df_hz`, and a sine of amplitude A reads
/// about A at its bin (exactly A after [`interpolate_peak`]).
#[derive(Debug, Clone, Default)]
pub struct Spectrum {
    /// Amplitude per bin \[signal unit\].
    pub amplitude: Vec<f64>,
    /// Bin spacing \[Hz\].
    pub df_hz: f64,
    /// Sample rate of the analysed signal \[Hz\].
    pub sample_rate_hz: f64,
    /// Window used.
    pub window: WindowKind,
    /// Equivalent noise bandwidth of the window \[bins\]: 1.5 for Hann, 1 for rectangular.
    pub enbw_bins: f64,
    /// Number of averaged segments (1 for the full-length periodogram).
    pub segments: usize,
    /// Samples per segment (the FFT length).
    pub segment_len: usize,
}

impl Spectrum {
    /// Frequency of bin `k` \[Hz\].
    pub fn freq(&self, k: usize) -> f64 {
        k as f64 * self.df_hz
    }

    /// The Nyquist frequency \[Hz\].
    pub fn nyquist_hz(&self) -> f64 {
        0.5 * self.sample_rate_hz
    }

    /// Power (mean square) carried by bin `k` \[unit^2\]: the amplitude scaling undone and the
    /// window's noise bandwidth divided out, so that summing all bins gives the variance of
    /// the (mean-removed) signal.
    pub fn bin_power(&self, k: usize) -> f64 {
        let a = self.amplitude[k];
        let edge = k == 0 || (self.segment_len.is_multiple_of(2) && k == self.segment_len / 2);
        let p = if edge { a * a } else { 0.5 * a * a };
        p / self.enbw_bins
    }
}

/// A spectral peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Interpolated frequency \[Hz\].
    pub freq_hz: f64,
    /// Interpolated amplitude \[signal unit\].
    pub amplitude: f64,
    /// The highest bin of the peak.
    pub bin: usize,
}

/// The largest `n <= max` of the form 2^a 3^b 5^c with c <= 2: FFT lengths where rustfft's
/// radix-2, -3 and -4 butterflies do most of the work. A large prime factor would fall back to
/// Rader or Bluestein, several times slower; many factors of 5 cost about a third more
/// (500,000 = 2^5 5^6 points took 2.6 ms against 1.9 ms for 497,664 = 2^11 3^5). At most 5 %
/// of the samples are dropped, typically under 1 %.
pub fn smooth_len_at_most(max: usize) -> usize {
    if max == 0 {
        return 0;
    }
    let mut best = 1usize;
    let mut p2 = 1usize;
    while p2 <= max {
        let mut p3 = p2;
        while p3 <= max {
            let mut p5 = p3;
            for _ in 0..=2 {
                if p5 > max {
                    break;
                }
                best = best.max(p5);
                p5 *= 5;
            }
            p3 *= 3;
        }
        p2 *= 2;
    }
    best
}

/// Smallest number of samples accepted for a spectrum.
pub const MIN_SPECTRUM_LEN: usize = 16;

/// Computes amplitude spectra, reusing FFT plans and buffers across calls.
pub struct SpectrumAnalyzer {
    planner: RealFftPlanner<f64>,
    plan: Option<Arc<dyn RealToComplex<f64>>>,
    window_kind: WindowKind,
    window: Vec<f64>,
    window_sum: f64,
    window_sum_sq: f64,
    input: Vec<f64>,
    output: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    power: Vec<f64>,
}

impl Default for SpectrumAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for SpectrumAnalyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumAnalyzer").field("fft_len", &self.window.len()).finish()
    }
}

impl SpectrumAnalyzer {
    /// An analyzer with no plan yet.
    pub fn new() -> Self {
        Self {
            planner: RealFftPlanner::new(),
            plan: None,
            window_kind: WindowKind::Hann,
            window: Vec::new(),
            window_sum: 0.0,
            window_sum_sq: 0.0,
            input: Vec::new(),
            output: Vec::new(),
            scratch: Vec::new(),
            power: Vec::new(),
        }
    }

    fn prepare(&mut self, len: usize, window: WindowKind) {
        if self.plan.as_ref().is_none_or(|p| p.len() != len) {
            let plan = self.planner.plan_fft_forward(len);
            self.input.resize(len, 0.0);
            self.output.resize(len / 2 + 1, Complex::default());
            self.scratch.resize(plan.get_scratch_len(), Complex::default());
            self.plan = Some(plan);
            self.window.clear();
        }
        if self.window.len() != len || self.window_kind != window {
            self.window.resize(len, 0.0);
            window.fill(&mut self.window);
            self.window_kind = window;
            self.window_sum = self.window.iter().sum();
            self.window_sum_sq = self.window.iter().map(|w| w * w).sum();
        }
    }

    /// Copies the segment of `x` that starts at `start` into the FFT input, windowed, and
    /// returns its mean. The mean is removed after the FFT instead ([`Self::remove_mean`]),
    /// saving a pass over the samples.
    ///
    /// `visit` is handed the samples of `x` from `*visited` to the segment's end, in order, a
    /// block at a time right after the block is windowed; `*visited` advances. A caller's own
    /// pass over the signal ([`Self::amplitude_spectrum_visiting`]) then reads it from cache:
    /// this windowing loop does little work per sample, so it keeps many cache misses in
    /// flight, which a loop with more arithmetic per sample does not.
    fn window_segment(
        &mut self,
        x: &[f64],
        start: usize,
        visited: &mut usize,
        visit: &mut dyn FnMut(&[f64]),
    ) -> f64 {
        // Blocks of 64 KiB per array: signal, window and input block stay in L2 cache.
        const BLOCK: usize = 8192;
        let mut visit_to = |end: usize| {
            if *visited < end {
                visit(&x[*visited..end]);
                *visited = end;
            }
        };
        visit_to(start);
        let n = self.window.len();
        let seg = &x[start..start + n];
        let body = n - n % 4;
        let mut sum = [0.0f64; 4];
        for b0 in (0..body).step_by(BLOCK) {
            let b1 = (b0 + BLOCK).min(body);
            let (ic, sc, wc) = (
                self.input[b0..b1].chunks_exact_mut(4),
                seg[b0..b1].chunks_exact(4),
                self.window[b0..b1].chunks_exact(4),
            );
            for ((i, s), w) in ic.zip(sc).zip(wc) {
                for l in 0..4 {
                    sum[l] += s[l];
                    i[l] = s[l] * w[l];
                }
            }
            visit_to(start + b1);
        }
        let mut total = (sum[0] + sum[1]) + (sum[2] + sum[3]);
        for k in body..n {
            total += seg[k];
            self.input[k] = seg[k] * self.window[k];
        }
        visit_to(start + n);
        total / n as f64
    }

    /// Subtracts the spectrum of `mean` times the window from the FFT output: only bins 0 and
    /// 1 of a periodic Hann window (L/2 and -L/4) and bin 0 of the rectangular one (L) are not
    /// zero, so removing the mean costs two bins rather than a pass over the samples.
    fn remove_mean(&mut self, mean: f64) {
        let l = self.window.len() as f64;
        match self.window_kind {
            WindowKind::Hann => {
                self.output[0].re -= mean * 0.5 * l;
                self.output[1].re += mean * 0.25 * l;
            }
            WindowKind::Rectangular => self.output[0].re -= mean * l,
        }
    }

    /// One-sided amplitude spectrum of `x` sampled at `fs_hz`, written into `out`.
    ///
    /// `segment = None`: one periodogram over the whole signal, cut to the last
    /// [`smooth_len_at_most`]`(x.len())` samples (at most a few per cent are dropped) so the FFT
    /// length never has a large prime factor. `Some(l)`: Welch's method, segments of `l`
    /// samples overlapping by `overlap` (0 to 0.95), their powers averaged. Each segment has its
    /// mean removed (exactly, in the frequency domain), so the DC bin holds only leakage.
    pub fn amplitude_spectrum(
        &mut self,
        x: &[f64],
        fs_hz: f64,
        window: WindowKind,
        segment: Option<usize>,
        overlap: f64,
        out: &mut Spectrum,
    ) -> Result<(), FeatureError> {
        self.amplitude_spectrum_visiting(x, fs_hz, window, segment, overlap, out, &mut |_| {})
    }

    /// [`Self::amplitude_spectrum`], handing every sample of `x` to `visit` once, in order, a
    /// block at a time while the block is in cache from windowing it (nothing on an error):
    /// the caller's statistics of the signal then cost no second read of it from memory.
    pub(crate) fn amplitude_spectrum_visiting(
        &mut self,
        x: &[f64],
        fs_hz: f64,
        window: WindowKind,
        segment: Option<usize>,
        overlap: f64,
        out: &mut Spectrum,
        visit: &mut dyn FnMut(&[f64]),
    ) -> Result<(), FeatureError> {
        let (len, hop, count) = match segment {
            None => (smooth_len_at_most(x.len()), 1, 1),
            Some(l) => {
                let hop = ((l as f64 * (1.0 - overlap)).round() as usize).max(1);
                let count = if x.len() >= l { 1 + (x.len() - l) / hop } else { 0 };
                (l, hop, count)
            }
        };
        if len < MIN_SPECTRUM_LEN || count == 0 {
            return Err(FeatureError::TooShort {
                what: "spectrum".into(),
                len: x.len(),
                min: segment.unwrap_or(MIN_SPECTRUM_LEN).max(MIN_SPECTRUM_LEN),
            });
        }
        self.prepare(len, window);
        let bins = len / 2 + 1;
        // A tone of amplitude A gives |X| = A wsum / 2 at its bin in each one-sided half;
        // doubling restores the negative-frequency half, except at DC and Nyquist.
        let scale = 2.0 / self.window_sum;
        // The full-length periodogram uses the *last* samples: the end of a steady-state window
        // is the furthest from the start-up transient.
        let first = if segment.is_none() { x.len() - len } else { 0 };
        let plan = self.plan.clone().expect("plan prepared");
        out.amplitude.clear();
        let mut visited = 0;
        if count == 1 {
            // One segment: amplitudes straight from the FFT output, no power buffer.
            let mean = self.window_segment(x, first, &mut visited, visit);
            plan.process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch)
                .expect("buffer sizes come from the plan");
            self.remove_mean(mean);
            out.amplitude.extend(self.output.iter().map(|c| c.norm_sqr().sqrt() * scale));
        } else {
            self.power.clear();
            self.power.resize(bins, 0.0);
            for s in 0..count {
                let mean = self.window_segment(x, first + s * hop, &mut visited, visit);
                plan.process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch)
                    .expect("buffer sizes come from the plan");
                self.remove_mean(mean);
                for (p, c) in self.power.iter_mut().zip(&self.output) {
                    *p += c.norm_sqr();
                }
            }
            let inv_count = 1.0 / count as f64;
            out.amplitude.extend(self.power.iter().map(|p| (p * inv_count).sqrt() * scale));
        }
        if visited < x.len() {
            visit(&x[visited..]);
        }
        out.amplitude[0] *= 0.5;
        if len.is_multiple_of(2) {
            out.amplitude[bins - 1] *= 0.5;
        }
        out.df_hz = fs_hz / len as f64;
        out.sample_rate_hz = fs_hz;
        out.window = window;
        out.enbw_bins = len as f64 * self.window_sum_sq / (self.window_sum * self.window_sum);
        out.segments = count;
        out.segment_len = len;
        Ok(())
    }
}

/// Interpolated (frequency \[Hz\], amplitude) of the peak whose highest bin is `k`, from the
/// ratio of the higher neighbour to the peak bin (exact for one tone, for long windows).
pub fn interpolate_peak(spec: &Spectrum, k: usize) -> (f64, f64) {
    let a = &spec.amplitude;
    let ak = a[k];
    if k == 0 || k + 1 >= a.len() || ak <= 0.0 {
        return (spec.freq(k), ak);
    }
    let (neighbour, dir) = if a[k + 1] >= a[k - 1] { (a[k + 1], 1.0) } else { (a[k - 1], -1.0) };
    let d = spec.window.offset_from_ratio(neighbour / ak);
    let amp = ak / spec.window.kernel(d);
    ((k as f64 + dir * d) * spec.df_hz, amp)
}

/// The `count` largest local maxima of `spec`, largest first, no two closer than
/// `min_separation_hz` (and never closer than 3 bins, so one tone's main lobe and its
/// first side lobe cannot count as two peaks). Bins 0 and 1 are skipped: after mean removal they
/// hold only the leakage of the DC level.
///
/// Greedy: the largest maximum is taken, maxima nearer than the separation are dropped, and so
/// on, the rule of `scipy.signal.find_peaks(distance=...)`. `candidates` is scratch.
pub fn find_peaks(
    spec: &Spectrum,
    count: usize,
    min_separation_hz: f64,
    candidates: &mut Vec<usize>,
    out: &mut Vec<Peak>,
) {
    out.clear();
    candidates.clear();
    let a = &spec.amplitude;
    if a.len() < 4 {
        return;
    }
    let sep_bins = (min_separation_hz / spec.df_hz).max(3.0);
    let count = count.min(64);
    // Highest first, ties by bin, so the order is total and the result deterministic.
    let order = |x: &usize, y: &usize| a[*y].total_cmp(&a[*x]).then(x.cmp(y));
    // The greedy pass only ever looks at the highest candidates: a pool of them is enough
    // unless separation rejects too many of it (then the pool widens, below).
    let pool = (8 * count).max(32);
    // The pool in one pass over the bins: local maxima that beat the pool's worst so far
    // are kept, and the buffer is cut back to the best `pool` whenever it doubles. After the
    // first cuts almost no bin beats that threshold, so the test is predictable, unlike the
    // local-maximum test alone (a coin toss in noise).
    let mut worst: Option<usize> = None;
    let mut cut = false;
    for k in 2..a.len() - 1 {
        // `!(a < b)` lets NaN and ties through to the exact test.
        let beats = worst.is_none_or(|w| !(a[k] < a[w]) && order(&k, &w).is_lt());
        if beats && a[k] > a[k - 1] && a[k] >= a[k + 1] {
            candidates.push(k);
            if candidates.len() == 2 * pool {
                candidates.select_nth_unstable_by(pool - 1, order);
                candidates.truncate(pool);
                worst = Some(candidates[pool - 1]);
                cut = true;
            }
        }
    }
    // Every local maximum is in the buffer unless it was ever cut back.
    let all = !cut && candidates.len() <= pool;
    if !all && candidates.len() > pool {
        candidates.select_nth_unstable_by(pool - 1, order);
        candidates.truncate(pool);
    }
    candidates.sort_unstable_by(order);
    if greedy(spec, candidates, count, sep_bins, out) || all {
        return;
    }
    // Separation rejected too many of the pool: all local maxima, and a wider pool.
    // Branch-free collection: every bin is written, the length advances only at a local
    // maximum (in noise that test is a coin toss, which a branch would mispredict).
    candidates.clear();
    candidates.resize(a.len(), 0);
    let mut found = 0;
    for (k, w) in a.windows(3).enumerate().skip(1) {
        candidates[found] = k + 1;
        found += usize::from((w[1] > w[0]) & (w[1] >= w[2]));
    }
    candidates.truncate(found);
    let mut pool = 4 * pool;
    loop {
        let all = pool >= candidates.len();
        let top = if all {
            &mut candidates[..]
        } else {
            candidates.select_nth_unstable_by(pool - 1, order);
            &mut candidates[..pool]
        };
        top.sort_unstable_by(order);
        if greedy(spec, top, count, sep_bins, out) || all {
            return;
        }
        pool *= 4;
    }
}

/// The greedy pass of [`find_peaks`] over candidates sorted highest first: takes each that
/// is at least `sep_bins` from those taken, until `count`. `true` when it found `count`.
fn greedy(
    spec: &Spectrum,
    sorted: &[usize],
    count: usize,
    sep_bins: f64,
    out: &mut Vec<Peak>,
) -> bool {
    out.clear();
    for &k in sorted {
        if out.len() == count {
            break;
        }
        if out.iter().any(|p| (k as f64 - p.bin as f64).abs() < sep_bins) {
            continue;
        }
        let (freq_hz, amplitude) = interpolate_peak(spec, k);
        out.push(Peak { freq_hz, amplitude, bin: k });
    }
    out.len() == count
}

/// Spectral centroid `sum(f_k a_k) / sum(a_k)` over bins 1.. (DC excluded) \[Hz\]; NaN for a
/// spectrum of zeros.
pub fn spectral_centroid(spec: &Spectrum) -> f64 {
    let (mut num, mut den, mut k) = (0.0, 0.0, 1.0);
    for &a in spec.amplitude.iter().skip(1) {
        num += k * a;
        den += a;
        k += 1.0;
    }
    if den > 0.0 { num / den * spec.df_hz } else { f64::NAN }
}

/// Power (mean square) of the signal between `lo_hz` (inclusive) and `hi_hz` (exclusive)
/// \[unit^2\], the band cut at the Nyquist frequency; NaN when the band lies wholly above it.
pub fn band_power(spec: &Spectrum, lo_hz: f64, hi_hz: f64) -> f64 {
    if lo_hz >= spec.nyquist_hz() || spec.amplitude.is_empty() {
        return f64::NAN;
    }
    let k0 = (lo_hz / spec.df_hz).ceil().max(0.0) as usize;
    let mut sum = 0.0;
    let mut k = k0;
    while k < spec.amplitude.len() && spec.freq(k) < hi_hz {
        sum += spec.bin_power(k);
        k += 1;
    }
    sum
}

/// Amplitude of the strongest component within `half_width_hz` of `f_hz`: the interpolated
/// amplitude when the highest bin there is a local maximum, else that bin's value (a component
/// the window does not resolve reads as the level of the spectrum there). NaN when `f_hz` is
/// not below the Nyquist frequency.
pub fn amplitude_near(spec: &Spectrum, f_hz: f64, half_width_hz: f64) -> f64 {
    let a = &spec.amplitude;
    if !(f_hz > 0.0 && f_hz < spec.nyquist_hz()) || a.len() < 3 {
        return f64::NAN;
    }
    let lo = (((f_hz - half_width_hz) / spec.df_hz).floor().max(1.0)) as usize;
    let hi = (((f_hz + half_width_hz) / spec.df_hz).ceil() as usize).min(a.len() - 2);
    let mut best = lo.min(hi);
    for k in lo..=hi {
        if a[k] > a[best] {
            best = k;
        }
    }
    if a[best] > a[best - 1] && a[best] >= a[best + 1] {
        interpolate_peak(spec, best).1
    } else {
        a[best]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::GaussianRng;
    use std::f64::consts::PI;

    fn tones(n: usize, fs: f64, parts: &[(f64, f64, f64)]) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                parts.iter().map(|&(a, f, ph)| a * (2.0 * PI * f * t + ph).sin()).sum()
            })
            .collect()
    }

    #[test]
    fn features_spectrum_off_bin_sine_amplitude_and_frequency() {
        // Test 1 of issue 3: amplitude within 0.5 %, frequency within 0.05 bin, for offsets
        // across a bin, both windows, full-length and Welch.
        let fs = 100_000.0;
        // 2^15 3: a valid FFT length, so the whole signal is analysed and the offsets below
        // are offsets from the analysis bins.
        let n = 98_304;
        let mut an = SpectrumAnalyzer::new();
        let mut spec = Spectrum::default();
        let mut cand = Vec::new();
        let mut peaks = Vec::new();
        let (mut worst_amp, mut worst_bin) = (0.0f64, 0.0f64);
        for window in [WindowKind::Hann, WindowKind::Rectangular] {
            for segment in [None, Some(8192)] {
                for &offset in &[0.0, 0.13, 0.25, 0.37, 0.5, 0.71, 0.93] {
                    let df = match segment {
                        None => fs / n as f64,
                        Some(l) => fs / l as f64,
                    };
                    let f = (1234.0 + offset) * df;
                    let amp = 2.5;
                    let x = tones(n, fs, &[(amp, f, 0.3)]);
                    an.amplitude_spectrum(&x, fs, window, segment, 0.5, &mut spec).unwrap();
                    find_peaks(&spec, 1, 0.0, &mut cand, &mut peaks);
                    let p = peaks[0];
                    let amp_err = (p.amplitude - amp).abs() / amp;
                    let bin_err = (p.freq_hz - f).abs() / spec.df_hz;
                    worst_amp = worst_amp.max(amp_err);
                    worst_bin = worst_bin.max(bin_err);
                    assert!(
                        amp_err < 0.005,
                        "{window:?} {segment:?} offset {offset}: amp {}",
                        p.amplitude
                    );
                    assert!(
                        bin_err < 0.05,
                        "{window:?} {segment:?} offset {offset}: f {}",
                        p.freq_hz
                    );
                }
            }
        }
        eprintln!(
            "off-bin sine: worst amplitude error {:.4} %, worst frequency error {:.5} bin",
            worst_amp * 100.0,
            worst_bin
        );
    }

    #[test]
    fn features_spectrum_two_close_sines_resolved_at_documented_separation() {
        // docs/features.md: with Hann, two equal tones 4 bins apart come out as two peaks with
        // frequency within 0.1 bin and amplitude within 2 %; 8 bins apart, within 0.05 bin and
        // 0.5 %. Checked over a grid of offsets and relative phases.
        let fs = 50_000.0;
        let n = 49_152; // 2^14 3, a valid FFT length: offsets are exact
        let df = fs / n as f64;
        let mut an = SpectrumAnalyzer::new();
        let mut spec = Spectrum::default();
        let mut cand = Vec::new();
        let mut peaks = Vec::new();
        for &(sep, f_tol, a_tol) in &[(4.0, 0.1, 0.02), (8.0, 0.05, 0.005)] {
            let (mut worst_f, mut worst_a) = (0.0f64, 0.0f64);
            for &offset in &[0.0, 0.25, 0.5, 0.75] {
                for &phase in &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
                    let f1 = (2000.0 + offset) * df;
                    let f2 = f1 + sep * df;
                    let x = tones(n, fs, &[(1.0, f1, 0.0), (1.0, f2, phase)]);
                    an.amplitude_spectrum(&x, fs, WindowKind::Hann, None, 0.5, &mut spec).unwrap();
                    find_peaks(&spec, 2, 0.0, &mut cand, &mut peaks);
                    assert_eq!(peaks.len(), 2);
                    let mut got = [peaks[0], peaks[1]];
                    got.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
                    for (p, f) in got.iter().zip([f1, f2]) {
                        worst_f = worst_f.max((p.freq_hz - f).abs() / df);
                        worst_a = worst_a.max((p.amplitude - 1.0).abs());
                    }
                }
            }
            eprintln!(
                "two tones {sep} bins apart: worst frequency error {worst_f:.4} bin, worst amplitude error {:.3} %",
                worst_a * 100.0
            );
            assert!(worst_f < f_tol, "sep {sep}: freq err {worst_f}");
            assert!(worst_a < a_tol, "sep {sep}: amp err {worst_a}");
        }
    }

    #[test]
    fn features_spectrum_band_power_parseval_and_centroid() {
        // White noise of variance s^2: the bands partition the variance.
        let fs = 10_000.0;
        let n = 200_000;
        let mut g = GaussianRng::new(11);
        let x: Vec<f64> = (0..n).map(|_| 2.0 * g.next_gaussian()).collect();
        let mut an = SpectrumAnalyzer::new();
        let mut spec = Spectrum::default();
        an.amplitude_spectrum(&x, fs, WindowKind::Hann, Some(4096), 0.5, &mut spec).unwrap();
        let total = band_power(&spec, 0.0, fs);
        let var = crate::features::time_domain::time_stats(&x).std.powi(2);
        // Welch with ~97 segments: the estimate of the total is within a few per cent.
        assert!((total / var - 1.0).abs() < 0.03, "total {total} var {var}");
        let lo = band_power(&spec, 0.0, 2500.0);
        let hi = band_power(&spec, 2500.0, 1e9);
        assert!(((lo + hi) / total - 1.0).abs() < 1e-12);
        assert!((lo / hi - 1.0).abs() < 0.05);
        assert!(band_power(&spec, 6000.0, 7000.0).is_nan());
        // White noise: centroid at a quarter of the sample rate.
        assert!((spectral_centroid(&spec) / (fs / 4.0) - 1.0).abs() < 0.01);
        // A sine carries A^2/2 in a band around it.
        let s = tones(n, fs, &[(3.0, 1234.56, 0.0)]);
        an.amplitude_spectrum(&s, fs, WindowKind::Hann, None, 0.5, &mut spec).unwrap();
        assert!((band_power(&spec, 1200.0, 1300.0) / 4.5 - 1.0).abs() < 1e-3);
        assert!((amplitude_near(&spec, 1234.0, 2.0) / 3.0 - 1.0).abs() < 0.005);
    }

    #[test]
    fn features_spectrum_find_peaks_pool_matches_sorting_every_maximum() {
        // The one-pass pool of find_peaks must pick what sorting every local maximum picks:
        // on a rising spectrum (the pool is cut back again and again), with ties (quantised
        // amplitudes: order by bin), and when the separation rejects most of the pool (the
        // widening path).
        let mut g = GaussianRng::new(3);
        let (mut cand, mut peaks) = (Vec::new(), Vec::new());
        for &(n, sep_hz, count, rising, step) in &[
            (5000usize, 0.0, 5usize, 0.0, 0.0),
            (5000, 0.0, 5, 1e-3, 0.0),
            (5000, 200.0, 20, 1e-3, 0.0),
            (20_000, 1000.0, 64, 0.0, 0.25),
            (20_000, 3.0, 64, 1e-4, 0.5),
            (300, 0.0, 64, 0.0, 0.0),
        ] {
            let amplitude: Vec<f64> = (0..n)
                .map(|k| {
                    let v = g.next_gaussian().abs() + rising * k as f64;
                    if step > 0.0 { (v / step).round() * step } else { v }
                })
                .collect();
            let spec = Spectrum {
                amplitude,
                df_hz: 1.0,
                sample_rate_hz: 2.0 * (n - 1) as f64,
                window: WindowKind::Hann,
                enbw_bins: 1.5,
                segments: 1,
                segment_len: 2 * (n - 1),
            };
            find_peaks(&spec, count, sep_hz, &mut cand, &mut peaks);
            let a = &spec.amplitude;
            let mut all: Vec<usize> =
                (2..n - 1).filter(|&k| a[k] > a[k - 1] && a[k] >= a[k + 1]).collect();
            all.sort_by(|x, y| a[*y].total_cmp(&a[*x]).then(x.cmp(y)));
            let sep_bins = sep_hz.max(3.0);
            let mut want: Vec<usize> = Vec::new();
            for k in all {
                if want.len() < count
                    && want.iter().all(|&b| (k as f64 - b as f64).abs() >= sep_bins)
                {
                    want.push(k);
                }
            }
            let got: Vec<usize> = peaks.iter().map(|p| p.bin).collect();
            assert_eq!(got, want, "n {n} sep {sep_hz} count {count}");
        }
    }

    #[test]
    fn features_spectrum_smooth_lengths() {
        assert_eq!(smooth_len_at_most(500_000), 497_664);
        assert_eq!(smooth_len_at_most(1021), 972); // 1000 = 2^3 5^3 has three fives
        assert_eq!(smooth_len_at_most(100_003), 98_415); // 3^9 5
        assert_eq!(smooth_len_at_most(1), 1);
        for n in [1001usize, 999, 123_457, 400_001] {
            let m = smooth_len_at_most(n);
            assert!(m <= n && m as f64 >= 0.95 * n as f64, "{n} -> {m}");
        }
    }
}
