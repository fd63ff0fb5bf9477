//! Gear-aware features: mesh-harmonic and sideband amplitudes read from a signal's spectrum,
//! and the gear condition indicators of the time-synchronous average (TSA).
//!
//! Definitions follow Zakrajsek, Townsend and Decker (NASA TM-105950, 1993), Zakrajsek, Handschuh
//! and Decker (NASA TM-106467, 1994) and Lebold, McClintic, Campbell, Byington and Maynard (2000),
//! the sources MATLAB's `gearConditionMetrics` cites; `docs/features.md` writes each formula out.
//!
//! The TSA resamples the signal at equal increments of the reference gear's simulated angle
//! (the solver's exact shaft angle stands in for a tachometer), so in its spectrum shaft order
//! k sits exactly on bin k and the mesh harmonics of a gear with z teeth on bins h z: the
//! regular, difference and residual signals are made by zeroing bins, with no leakage.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use super::MeshRef;
use super::spectrum::{Spectrum, amplitude_near};
use super::time_domain::{normalized_even_moment, ratio, time_stats};

/// Number of features [`MeshLines::emit`] gives per mesh for `harmonics` harmonics.
pub fn mesh_feature_count(harmonics: u32) -> usize {
    5 * harmonics as usize + 4
}

/// A shaft whose frequency is below this many bins cannot be told apart from the carrier by a
/// Hann main lobe (two bins either side): its sidebands are reported as NaN.
const MIN_SIDEBAND_BINS: f64 = 3.0;

/// The lines of one mesh harmonic: its amplitude and the first-order sidebands about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HarmonicLines {
    /// Amplitude at h GMF \[signal unit\].
    pub amp: f64,
    /// Lower and upper sideband, driving shaft \[signal unit\].
    pub driving: [f64; 2],
    /// Lower and upper sideband, driven shaft \[signal unit\].
    pub driven: [f64; 2],
}

/// The mesh-spectrum features of one signal and mesh ([`mesh_spectrum_features`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshLines {
    /// Harmonics 1..=H.
    pub harmonics: Vec<HarmonicLines>,
    /// Sideband level factors (driving, driven) \[-\].
    pub slf: [f64; 2],
    /// Sideband indices (driving, driven) \[signal unit\].
    pub si: [f64; 2],
}

impl MeshLines {
    /// Emits the features of mesh `mesh` (`<mesh>_h<h>_amp`, `_lsb_driving`, `_usb_driving`,
    /// `_lsb_driven`, `_usb_driven` per harmonic, then `slf_*`, `si_*`) of signal `signal`
    /// into `sink`; `lines = None` emits the names with NaN values.
    pub fn emit(
        lines: Option<&Self>,
        signal: &str,
        mesh: &str,
        harmonics: u32,
        unit: &str,
        sink: &mut dyn super::FeatureSink,
    ) {
        for h in 1..=harmonics {
            let l = lines.and_then(|l| l.harmonics.get(h as usize - 1));
            let v = |f: fn(&HarmonicLines) -> f64| l.map_or(f64::NAN, f);
            sink.put(signal, format_args!("{mesh}_h{h}_amp"), unit, v(|l| l.amp));
            sink.put(signal, format_args!("{mesh}_h{h}_lsb_driving"), unit, v(|l| l.driving[0]));
            sink.put(signal, format_args!("{mesh}_h{h}_usb_driving"), unit, v(|l| l.driving[1]));
            sink.put(signal, format_args!("{mesh}_h{h}_lsb_driven"), unit, v(|l| l.driven[0]));
            sink.put(signal, format_args!("{mesh}_h{h}_usb_driven"), unit, v(|l| l.driven[1]));
        }
        let pair = |f: fn(&Self) -> [f64; 2]| lines.map_or([f64::NAN; 2], f);
        let (slf, si) = (pair(|l| l.slf), pair(|l| l.si));
        sink.put(signal, format_args!("{mesh}_slf_driving"), super::NO_UNIT, slf[0]);
        sink.put(signal, format_args!("{mesh}_slf_driven"), super::NO_UNIT, slf[1]);
        sink.put(signal, format_args!("{mesh}_si_driving"), unit, si[0]);
        sink.put(signal, format_args!("{mesh}_si_driven"), unit, si[1]);
    }
}

/// The mesh-spectrum features of mesh `mesh` into `out`: for each harmonic h =
/// 1..=`harmonics` the amplitude at h GMF and the lower and upper first-order sidebands about
/// it for the driving shaft and for the driven shaft; then the sideband level factors and the
/// sideband indices of the fundamental.
///
/// GMF = driving teeth x driving shaft frequency. Each amplitude is the strongest component
/// within `tolerance` x its frequency (at least one bin, at most 0.4 of the slower shaft's
/// frequency, so a carrier and its sideband are never confused). `signal_std` is the
/// denominator of the sideband level factor.
pub fn mesh_spectrum_features(
    spec: &Spectrum,
    mesh: &MeshRef,
    harmonics: u32,
    tolerance: f64,
    signal_std: f64,
    out: &mut MeshLines,
) {
    let gmf = f64::from(mesh.driving_teeth) * mesh.driving_shaft_hz;
    let shafts = [mesh.driving_shaft_hz, mesh.driven_shaft_hz];
    out.harmonics.clear();
    if shafts.iter().any(|f| f.is_nan()) {
        let none = HarmonicLines { amp: f64::NAN, driving: [f64::NAN; 2], driven: [f64::NAN; 2] };
        out.harmonics.extend((0..harmonics).map(|_| none));
        out.slf = [f64::NAN; 2];
        out.si = [f64::NAN; 2];
        return;
    }
    let slowest = shafts[0].min(shafts[1]);
    let half_width = |f: f64| (tolerance * f).max(spec.df_hz).min(0.4 * slowest);
    let read = |f: f64| amplitude_near(spec, f, half_width(f));
    for h in 1..=harmonics {
        let fc = f64::from(h) * gmf;
        let sidebands = |fs: f64| {
            if fs >= MIN_SIDEBAND_BINS * spec.df_hz {
                [read(fc - fs), read(fc + fs)]
            } else {
                [f64::NAN; 2]
            }
        };
        out.harmonics.push(HarmonicLines {
            amp: read(fc),
            driving: sidebands(shafts[0]),
            driven: sidebands(shafts[1]),
        });
    }
    // Sideband level factor and sideband index (Lebold et al. 2000): first-order sidebands of
    // the fundamental, summed over the standard deviation, and averaged.
    let first = out.harmonics[0];
    for (k, pair) in [first.driving, first.driven].iter().enumerate() {
        out.slf[k] = ratio(pair[0] + pair[1], signal_std);
        out.si[k] = 0.5 * (pair[0] + pair[1]);
    }
}

/// Where each TSA point falls in the signal: fractional sample indices of equal increments of
/// the reference gear's angle, revolution after revolution.
#[derive(Debug, Clone, Default)]
pub struct AngleGrid {
    /// `revolutions x samples_per_rev` fractional sample positions, revolution-major.
    pub positions: Vec<f64>,
    /// Points per revolution.
    pub samples_per_rev: usize,
    /// Complete revolutions covered.
    pub revolutions: usize,
    /// Length of the angle the grid was built from: signals averaged on it must match.
    pub signal_len: usize,
}

/// The default TSA length: the smallest power of two not below the mean number of signal
/// samples per revolution (so the averaging loses no bandwidth), doubled until orders up to
/// `max_order` are below the Nyquist order. `None` when the angle does not advance.
pub fn auto_samples_per_rev(angle_rad: &[f64], max_order: u32) -> Option<usize> {
    let n = angle_rad.len();
    if n < 2 {
        return None;
    }
    let turns = (angle_rad[n - 1] - angle_rad[0]).abs() / (2.0 * std::f64::consts::PI);
    if !(turns.is_finite() && turns > 0.0) {
        return None;
    }
    let per_rev = ((n - 1) as f64 / turns).ceil();
    if per_rev > (1u64 << 24) as f64 {
        return None;
    }
    let mut m = (per_rev as usize).max(16).next_power_of_two();
    while m / 2 <= max_order as usize + 1 {
        m *= 2;
    }
    Some(m)
}

/// Builds the TSA grid of `samples_per_rev` points per revolution from an unwrapped angle
/// sampled with the signal. The grid starts at the first whole turn of the angle (a multiple of
/// 2 pi), so TSA point j always sits at gear angle 2 pi j / M whatever the window start, and
/// spans `revolutions` turns (`None`: every complete turn). A falling angle (reverse rotation)
/// is handled by its mirror. Returns `false`, leaving the grid empty, when the angle is not
/// finite, too few turns are available or the angle does not advance.
pub fn build_angle_grid(
    angle_rad: &[f64],
    samples_per_rev: usize,
    revolutions: Option<usize>,
    grid: &mut AngleGrid,
) -> bool {
    grid.positions.clear();
    grid.samples_per_rev = samples_per_rev;
    grid.revolutions = 0;
    let n = angle_rad.len();
    grid.signal_len = n;
    let all_finite = |a: &[f64]| a.iter().fold(true, |all, v| all & v.is_finite());
    // The samples that size the grid must be finite here; the rest is checked as the grid is
    // built (below).
    if n < 4
        || samples_per_rev < 2
        || !all_finite(&[angle_rad[0], angle_rad[1], angle_rad[n - 2], angle_rad[n - 1]])
    {
        return false;
    }
    let sign = if angle_rad[n - 1] >= angle_rad[0] { 1.0 } else { -1.0 };
    let theta = |i: usize| sign * angle_rad[i];
    let two_pi = 2.0 * std::f64::consts::PI;
    // Catmull-Rom needs samples i-1..=i+2: targets must lie between samples 1 and n-2.
    let start = (theta(1) / two_pi).ceil() * two_pi;
    let available = ((theta(n - 2) - start) / two_pi).floor();
    if !(available >= 1.0) {
        return false;
    }
    let available = available as usize;
    let revs = match revolutions {
        Some(r) if r > available => return false,
        Some(r) => r,
        None => available,
    };
    let total = revs * samples_per_rev;
    grid.positions.reserve(total);
    let step = two_pi / samples_per_rev as f64;
    // The angle is checked to be finite a block ahead of the search, which then reads it
    // from cache: that check streams through memory with many misses in flight, the search
    // (a few dozen instructions per point) with few. A non-finite angle anywhere discards
    // the grid at the end.
    const BLOCK: usize = 4096;
    let (mut checked, mut finite) = (0, true);
    let mut i = 1usize;
    for t in 0..total {
        let target = start + step * t as f64;
        if i + 2 >= checked {
            let end = (checked + BLOCK).min(n);
            finite &= all_finite(&angle_rad[checked..end]);
            checked = end;
        }
        // Advance to the first crossing of the target; also correct for an angle that
        // briefly runs backwards (backlash rattle), where it takes the first crossing.
        while i + 2 < n && theta(i + 1) < target {
            i += 1;
        }
        let (a0, a1) = (theta(i), theta(i + 1));
        let f = if a1 > a0 { ((target - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 0.0 };
        grid.positions.push(i as f64 + f);
    }
    if !(finite && all_finite(&angle_rad[checked..])) {
        grid.positions.clear();
        return false;
    }
    grid.revolutions = revs;
    true
}

/// Scratch of [`tsa_many`]: one revolution of decoded interpolation points.
#[derive(Debug, Clone, Default)]
pub struct TsaScratch {
    start: Vec<usize>,
    weights: Vec<[f64; 4]>,
}

/// Catmull-Rom (Keys a = -1/2) weights of samples i-1..=i+2 for a point at `f` in [0, 1)
/// past sample i. Cubic rather than linear because linear interpolation attenuates a
/// component at f by up to sinc^2(f / fs), 7 % for the third mesh harmonic at a 20 kHz sensor
/// rate, which would bias FM0 and the harmonic amplitudes.
#[inline]
fn catmull_rom_weights(f: f64) -> [f64; 4] {
    let f2 = f * f;
    let f3 = f2 * f;
    [
        0.5 * (-f3 + 2.0 * f2 - f),
        0.5 * (3.0 * f3 - 5.0 * f2 + 2.0),
        0.5 * (-3.0 * f3 + 4.0 * f2 + f),
        0.5 * (f3 - f2),
    ]
}

/// Time-synchronous averages of several signals on one `grid`, into `outs` (one per signal,
/// each resized to `samples_per_rev`). Each revolution's interpolation points are decoded once
/// into `scratch` and applied to every signal, so signals sharing a tacho share that cost.
/// A signal whose length differs from the grid's angle gets NaN.
pub fn tsa_many(xs: &[&[f64]], grid: &AngleGrid, outs: &mut [Vec<f64>], scratch: &mut TsaScratch) {
    let m = grid.samples_per_rev;
    for out in outs.iter_mut() {
        out.clear();
        out.resize(m, if grid.revolutions == 0 { f64::NAN } else { 0.0 });
    }
    if grid.revolutions == 0 {
        return;
    }
    scratch.start.resize(m, 0);
    scratch.weights.resize(m, [0.0; 4]);
    for rev in grid.positions.chunks_exact(m) {
        for ((s, w), &u) in scratch.start.iter_mut().zip(scratch.weights.iter_mut()).zip(rev) {
            let i = u as usize;
            *s = i - 1;
            *w = catmull_rom_weights(u - i as f64);
        }
        for (x, out) in xs.iter().zip(outs.iter_mut()) {
            if x.len() != grid.signal_len {
                continue;
            }
            for ((o, &s), w) in out.iter_mut().zip(&scratch.start).zip(&scratch.weights) {
                // One bounds check for the four neighbours instead of four.
                let p = <&[f64; 4]>::try_from(&x[s..s + 4]).expect("four samples");
                *o += w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3];
            }
        }
    }
    let inv = 1.0 / grid.revolutions as f64;
    for (x, out) in xs.iter().zip(outs.iter_mut()) {
        if x.len() == grid.signal_len {
            out.iter_mut().for_each(|v| *v *= inv);
        } else {
            out.fill(f64::NAN);
        }
    }
}

/// Time-synchronous average of `x` on `grid` into `out` (length `samples_per_rev`).
pub fn tsa_on_grid(x: &[f64], grid: &AngleGrid, out: &mut Vec<f64>) {
    let mut outs = [std::mem::take(out)];
    tsa_many(&[x], grid, &mut outs, &mut TsaScratch::default());
    let [o] = outs;
    *out = o;
}

/// Time-synchronous average of `x` against the unwrapped angle `angle_rad` (same sampling):
/// `samples_per_rev` points per revolution over `revolutions` turns (`None`: all complete
/// turns). Returns the number of revolutions averaged, `None` when the angle gives no complete
/// turn (or fewer than asked). Convenience form that builds its grid; see [`build_angle_grid`].
pub fn tsa(
    x: &[f64],
    angle_rad: &[f64],
    samples_per_rev: usize,
    revolutions: Option<usize>,
    out: &mut Vec<f64>,
) -> Option<usize> {
    let mut grid = AngleGrid::default();
    if x.len() != angle_rad.len()
        || !build_angle_grid(angle_rad, samples_per_rev, revolutions, &mut grid)
    {
        out.clear();
        return None;
    }
    tsa_on_grid(x, &grid, out);
    Some(grid.revolutions)
}

/// Which shaft orders make up the regular meshing signal of a TSA.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct OrderSets {
    /// Teeth of the reference gear: mesh harmonic h sits at order h x teeth.
    pub teeth: u32,
    /// Mesh harmonics H.
    pub harmonics: u32,
    /// Shaft orders 1..=S treated as regular.
    pub shaft_orders: u32,
    /// Sideband orders B either side of each mesh harmonic treated as regular.
    pub sidebands: u32,
    /// Mesh harmonics counted as regular (removed from the difference and residual
    /// signals); `None`: every harmonic the TSA resolves, as in Zakrajsek et al. ("the primary
    /// meshing frequency and harmonics"). FM0 reads only the first [`Self::harmonics`].
    pub regular_harmonics: Option<u32>,
    /// Gear-mesh frequencies of the other stages that are whole orders of this gear, as
    /// those orders: their harmonics and sidebands are regular too. In a box with integer
    /// ratios another stage's mesh survives the TSA as a steady line; left in the difference
    /// signal it would swamp a defect of this gear (a vibration engineer removes every known
    /// mesh line before reading FM4 or ER).
    pub other_mesh_orders: Vec<u32>,
}

impl OrderSets {
    /// Highest order referred to by FM0 and the sidebands of its harmonics: the TSA must
    /// resolve it.
    pub fn max_order(&self) -> u32 {
        (self.harmonics * self.teeth + self.sidebands).max(self.shaft_orders)
    }

    /// Whether order `k` lies within `sidebands` orders of a regular harmonic of `order`.
    fn regular_harmonic_near(&self, k: usize, order: u32, sidebands: usize) -> bool {
        let o = order as usize;
        if o == 0 {
            return false;
        }
        let h = (k + o / 2) / o;
        let h_max = self.regular_harmonics.map_or(usize::MAX, |h| h as usize);
        h >= 1 && h <= h_max && k.abs_diff(h * o) <= sidebands
    }

    fn mesh_orders(&self) -> impl Iterator<Item = u32> + '_ {
        std::iter::once(self.teeth).chain(self.other_mesh_orders.iter().copied())
    }

    /// Whether order `k` lies within the sidebands of a regular harmonic of a mesh order.
    fn near_mesh(&self, k: usize) -> bool {
        let b = self.sidebands as usize;
        self.mesh_orders().any(|o| self.regular_harmonic_near(k, o, b))
    }

    /// Whether order `k` is a regular harmonic of a mesh order (this gear's or another
    /// stage's).
    fn is_mesh(&self, k: usize) -> bool {
        self.mesh_orders().any(|o| self.regular_harmonic_near(k, o, 0))
    }

    /// Whether order `k` is a regular harmonic of another stage's mesh order: a line that
    /// lies in this gear's demodulation band without being its modulation.
    pub fn is_other_mesh(&self, k: usize) -> bool {
        self.other_mesh_orders.iter().any(|&o| self.regular_harmonic_near(k, o, 0))
    }
}

/// The regular, difference and residual signals of a TSA and the gear condition indicators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionIndicators {
    /// RMS of the TSA \[signal unit\].
    pub tsa_rms: f64,
    /// FM0 = peak-to-peak of the TSA / sum of the mesh-harmonic amplitudes \[-\].
    pub fm0: f64,
    /// FM4 = normalised 4th moment (kurtosis) of the difference signal \[-\].
    pub fm4: f64,
    /// M6A = normalised 6th moment of the difference signal \[-\].
    pub m6a: f64,
    /// M8A = normalised 8th moment of the difference signal \[-\].
    pub m8a: f64,
    /// NA4 = 4th moment of the residual over its squared variance, with the variance of this
    /// record only (a run ensemble of one) \[-\].
    pub na4: f64,
    /// ER = RMS of the difference signal / RMS of the regular signal \[-\].
    pub er: f64,
    /// Variance of the residual signal \[signal unit^2\]: NA4's denominator, what a healthy
    /// history's mean replaces in NA4* ([`super::baseline`]).
    pub residual_var: f64,
    /// Variance of the difference signal \[signal unit^2\]: FM4's denominator, the baseline of
    /// FM4*.
    pub difference_var: f64,
}

impl ConditionIndicators {
    /// All NaN: no TSA was possible.
    pub const NAN: Self = Self {
        tsa_rms: f64::NAN,
        fm0: f64::NAN,
        fm4: f64::NAN,
        m6a: f64::NAN,
        m8a: f64::NAN,
        na4: f64::NAN,
        er: f64::NAN,
        residual_var: f64::NAN,
        difference_var: f64::NAN,
    };
}

/// Splits TSAs into regular, difference and residual signals and computes the condition
/// indicators, reusing FFT plans and buffers.
pub struct OrderAnalyzer {
    planner: RealFftPlanner<f64>,
    fwd: Option<Arc<dyn RealToComplex<f64>>>,
    inv: Option<Arc<dyn ComplexToReal<f64>>>,
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    masked: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Regular meshing signal: shaft orders 1..=S, mesh harmonics and their sidebands.
    pub regular: Vec<f64>,
    /// Difference signal: TSA minus its mean and the regular signal.
    pub difference: Vec<f64>,
    /// Residual signal: TSA minus its mean, shaft orders 1..=S and mesh harmonics.
    pub residual: Vec<f64>,
    /// Amplitudes of mesh harmonics 1..=H in the TSA \[signal unit\].
    pub mesh_amplitudes: Vec<f64>,
}

impl Default for OrderAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for OrderAnalyzer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrderAnalyzer").field("len", &self.input.len()).finish()
    }
}

impl OrderAnalyzer {
    /// An analyzer with no plan yet.
    pub fn new() -> Self {
        Self {
            planner: RealFftPlanner::new(),
            fwd: None,
            inv: None,
            input: Vec::new(),
            spectrum: Vec::new(),
            masked: Vec::new(),
            scratch: Vec::new(),
            regular: Vec::new(),
            difference: Vec::new(),
            residual: Vec::new(),
            mesh_amplitudes: Vec::new(),
        }
    }

    fn prepare(&mut self, m: usize) {
        if self.fwd.as_ref().is_none_or(|p| p.len() != m) {
            let fwd = self.planner.plan_fft_forward(m);
            let inv = self.planner.plan_fft_inverse(m);
            let scratch = fwd.get_scratch_len().max(inv.get_scratch_len());
            self.scratch.resize(scratch, Complex::default());
            self.input.resize(m, 0.0);
            self.spectrum.resize(m / 2 + 1, Complex::default());
            self.masked.resize(m / 2 + 1, Complex::default());
            self.fwd = Some(fwd);
            self.inv = Some(inv);
        }
        for v in [&mut self.regular, &mut self.difference, &mut self.residual] {
            v.resize(m, 0.0);
        }
    }

    /// Inverse FFT of the bins of `self.spectrum` selected by `keep`, into `out`, scaled to
    /// the signal (realfft's inverse is unnormalised).
    fn synthesize(&mut self, keep: impl Fn(usize) -> bool, target: usize) {
        let m = self.input.len();
        for (k, (o, s)) in self.masked.iter_mut().zip(&self.spectrum).enumerate() {
            *o = if keep(k) { *s } else { Complex::default() };
        }
        // The DC and Nyquist bins of a real signal are real; clear rounding residue so the
        // inverse accepts them.
        self.masked[0].im = 0.0;
        let last = self.masked.len() - 1;
        if m.is_multiple_of(2) {
            self.masked[last].im = 0.0;
        }
        let out = match target {
            0 => &mut self.regular,
            _ => &mut self.residual,
        };
        let inv = self.inv.clone().expect("plan prepared");
        inv.process_with_scratch(&mut self.masked, out, &mut self.scratch)
            .expect("buffer sizes come from the plan");
        let scale = 1.0 / m as f64;
        out.iter_mut().for_each(|v| *v *= scale);
    }

    /// Computes the regular, difference and residual signals of `tsa` and its indicators.
    /// Orders at or above the Nyquist order (M / 2) cannot be represented: then every
    /// indicator is NaN, as it would be meaningless.
    pub fn analyze(&mut self, tsa: &[f64], sets: &OrderSets) -> ConditionIndicators {
        let m = tsa.len();
        if m < 16 || tsa.iter().any(|v| !v.is_finite()) || sets.max_order() as usize + 1 >= m / 2 {
            return ConditionIndicators::NAN;
        }
        self.prepare(m);
        self.input.copy_from_slice(tsa);
        let fwd = self.fwd.clone().expect("plan prepared");
        fwd.process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
            .expect("buffer sizes come from the plan");
        let z = sets.teeth as usize;
        let s_max = sets.shaft_orders as usize;
        self.mesh_amplitudes.clear();
        for h in 1..=sets.harmonics as usize {
            self.mesh_amplitudes.push(2.0 * self.spectrum[h * z].norm() / m as f64);
        }
        let is_shaft = |k: usize| (1..=s_max).contains(&k);
        // Regular: shaft orders, mesh harmonics and their sidebands (DC excluded).
        self.synthesize(|k| k > 0 && (is_shaft(k) || sets.near_mesh(k)), 0);
        // Residual: remove DC, shaft orders and mesh harmonics (sidebands stay).
        self.synthesize(|k| k == 0 || is_shaft(k) || sets.is_mesh(k), 1);
        let mean = self.spectrum[0].re / m as f64;
        for i in 0..m {
            self.residual[i] = tsa[i] - self.residual[i];
            self.difference[i] = tsa[i] - mean - self.regular[i];
        }
        let stats = time_stats(tsa);
        let scale = stats.std;
        let amp_sum: f64 = self.mesh_amplitudes.iter().sum();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        ConditionIndicators {
            tsa_rms: stats.rms,
            fm0: ratio(stats.peak_to_peak, amp_sum),
            fm4: normalized_even_moment(&self.difference, 4, scale),
            m6a: normalized_even_moment(&self.difference, 6, scale),
            m8a: normalized_even_moment(&self.difference, 8, scale),
            na4: normalized_even_moment(&self.residual, 4, scale),
            er: ratio(rms(&self.difference), rms(&self.regular)),
            residual_var: variance(&self.residual),
            difference_var: variance(&self.difference),
        }
    }

    /// The unnormalised DFT (bins 0..=M/2) of the TSA last analysed.
    pub fn spectrum(&self) -> &[Complex<f64>] {
        &self.spectrum
    }
}

/// Population variance of `x` about its mean.
fn variance(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::GaussianRng;
    use std::f64::consts::PI;

    /// An angle with a 2 % once-per-rev speed ripple, so samples per revolution are not whole
    /// and vary: the TSA must follow the angle, not the clock.
    fn ripple_angle(n: usize, fs: f64, f_rot: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                2.0 * PI * f_rot * t + 0.02 * (2.0 * PI * 0.7 * t).sin() + 0.3
            })
            .collect()
    }

    fn pattern(theta: f64) -> f64 {
        // A few shaft orders plus a smooth bump once per revolution.
        let bump = (-((theta.rem_euclid(2.0 * PI) - 2.0) / 0.05).powi(2)).exp();
        0.8 * (3.0 * theta + 0.2).sin() + 0.3 * (17.0 * theta).cos() + 0.5 * bump
    }

    #[test]
    fn features_gear_tsa_recovers_pattern_and_noise_falls_as_inverse_sqrt_revolutions() {
        // Test 4 of issue 3.
        let fs = 20_000.0;
        let f_rot = 25.0;
        let sigma = 0.5;
        let n = (fs * 260.0 / f_rot) as usize; // 260 revolutions
        let angle = ripple_angle(n, fs, f_rot);
        let mut g = GaussianRng::new(4);
        let x: Vec<f64> = angle.iter().map(|&a| pattern(a) + sigma * g.next_gaussian()).collect();
        let m = 1024;
        let mut out = Vec::new();
        let mut errs = Vec::new();
        for &revs in &[4usize, 16, 64, 256] {
            let used = tsa(&x, &angle, m, Some(revs), &mut out).unwrap();
            assert_eq!(used, revs);
            let err = (0..m)
                .map(|j| (out[j] - pattern(2.0 * PI * j as f64 / m as f64)).powi(2))
                .sum::<f64>()
                / m as f64;
            let rms = err.sqrt();
            // Interpolating white noise with Catmull-Rom weights scales its variance by
            // sum(w^2) in [0.64, 1] depending on the sub-sample offset: so the residual must
            // lie in [0.8, 1] sigma / sqrt(R), up to the sampling spread of an RMS of M points.
            let norm = rms * (revs as f64).sqrt() / sigma;
            eprintln!(
                "TSA over {revs:>3} revolutions: residual noise RMS {rms:.5} = {norm:.3} sigma/sqrt(R)"
            );
            assert!((0.75..1.05).contains(&norm), "R = {revs}: {norm}");
            errs.push(rms);
        }
        // Slope of log(residual) against log(R): -1/2.
        let slope = (errs[3] / errs[0]).ln() / (256f64 / 4.0).ln();
        eprintln!("TSA residual slope d ln(rms) / d ln(R) = {slope:.3}");
        assert!((slope + 0.5).abs() < 0.03, "slope {slope}");
        // Without noise the pattern comes back to interpolation accuracy.
        let clean: Vec<f64> = angle.iter().map(|&a| pattern(a)).collect();
        tsa(&clean, &angle, m, None, &mut out).unwrap();
        let worst = (0..m)
            .map(|j| (out[j] - pattern(2.0 * PI * j as f64 / m as f64)).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "clean TSA error {worst}");
    }

    #[test]
    fn features_gear_grid_points_sit_at_the_first_crossing_of_their_angle() {
        // An angle that rattles (runs backwards for a few samples now and then) and is
        // sampled both coarser and finer than the grid, rising and falling: every grid point
        // must sit at the first crossing of its target at or after the previous point's
        // sample, linearly interpolated, as the search is specified.
        let fs = 20_000.0;
        let mut angle = ripple_angle(30_000, fs, 25.0);
        for (k, a) in angle.iter_mut().enumerate() {
            *a += 1.2e-2 * (k as f64 * 0.7).sin();
        }
        assert!(angle.windows(2).any(|w| w[1] < w[0]), "the angle runs backwards somewhere");
        for sign in [1.0, -1.0] {
            let signed: Vec<f64> = angle.iter().map(|a| sign * a).collect();
            for m in [256usize, 800, 1024, 4096] {
                let mut grid = AngleGrid::default();
                assert!(build_angle_grid(&signed, m, None, &mut grid));
                let theta = |i: usize| angle[i];
                let n = angle.len();
                let two_pi = 2.0 * PI;
                let start = (theta(1) / two_pi).ceil() * two_pi;
                let mut i = 1;
                for (t, &u) in grid.positions.iter().enumerate() {
                    let target = start + two_pi / m as f64 * t as f64;
                    while i + 2 < n && theta(i + 1) < target {
                        i += 1;
                    }
                    let f = ((target - theta(i)) / (theta(i + 1) - theta(i))).clamp(0.0, 1.0);
                    let f = if theta(i + 1) > theta(i) { f } else { 0.0 };
                    assert_eq!(u, i as f64 + f, "sign {sign}, M {m}, point {t}");
                }
                // Every whole turn between samples 1 and n - 2.
                let turns = ((theta(n - 2) - start) / two_pi).floor() as usize;
                assert_eq!((grid.revolutions, grid.positions.len()), (turns, turns * m));
            }
        }
    }

    #[test]
    fn features_gear_non_finite_angle_anywhere_gives_no_grid() {
        // The finiteness check runs a block ahead of the grid search: a NaN or infinity in
        // any block, the last included, must still leave no grid.
        let angle = ripple_angle(50_000, 20_000.0, 25.0);
        let mut grid = AngleGrid::default();
        assert!(build_angle_grid(&angle, 1024, None, &mut grid));
        let full = grid.positions.clone();
        for (at, bad) in [
            (2, f64::NAN),
            (20_000, f64::INFINITY),
            (49_998, f64::NAN),
            (49_999, f64::NEG_INFINITY),
        ] {
            let mut a = angle.clone();
            a[at] = bad;
            assert!(!build_angle_grid(&a, 1024, None, &mut grid), "sample {at}");
            assert!(grid.positions.is_empty() && grid.revolutions == 0);
        }
        assert!(build_angle_grid(&angle, 1024, None, &mut grid));
        assert_eq!(grid.positions, full);
    }

    /// A gear signal in the TSA domain: mesh harmonics of a 30-tooth gear with a slight
    /// once-per-rev modulation, optional tooth impulse, plus noise.
    fn gear_tsa(m: usize, impulse: f64, noise: f64, seed: u64) -> Vec<f64> {
        let z = 30.0;
        let mut g = GaussianRng::new(seed);
        (0..m)
            .map(|j| {
                let th = 2.0 * PI * j as f64 / m as f64;
                let mesh = 1.0 * (z * th).sin()
                    + 0.4 * (2.0 * z * th + 0.5).sin()
                    + 0.15 * (3.0 * z * th).cos();
                let modulation = 1.0 + 0.05 * th.cos();
                // One tooth's impact: a decaying ring at 4.5 x GMF over about one tooth pitch.
                let d = (th - 2.0).rem_euclid(2.0 * PI);
                let ring = (-d / 0.03).exp() * (4.5 * z * d).sin();
                modulation * mesh + impulse * ring + noise * g.next_gaussian()
            })
            .collect()
    }

    /// A 30-tooth gear, 3 mesh harmonics (all regular), shaft orders 1-2, first sidebands.
    fn thirty_teeth_sets() -> OrderSets {
        OrderSets {
            teeth: 30,
            harmonics: 3,
            shaft_orders: 2,
            sidebands: 1,
            regular_harmonics: Some(3),
            ..Default::default()
        }
    }

    #[test]
    fn features_gear_fm4_near_three_then_rises_with_tooth_impulse() {
        // Test 5 of issue 3. M = 4096 points: FM4 of Gaussian noise is 3 with a standard error
        // of sqrt(24 / M) = 0.077; allow 4 of them.
        let m = 4096;
        let sets = thirty_teeth_sets();
        let mut an = OrderAnalyzer::new();
        let healthy = an.analyze(&gear_tsa(m, 0.0, 0.01, 1), &sets);
        // The mesh amplitudes are read exactly from the order spectrum.
        assert!(
            (an.mesh_amplitudes[0] - 1.0).abs() < 0.01
                && (an.mesh_amplitudes[1] - 0.4).abs() < 0.01
        );
        let small = an.analyze(&gear_tsa(m, 0.8, 0.01, 1), &sets);
        let large = an.analyze(&gear_tsa(m, 4.0, 0.01, 1), &sets);
        eprintln!("healthy:        {healthy:?}");
        eprintln!("impulse 0.8 x:  {small:?}");
        eprintln!("impulse 4 x:    {large:?}");
        assert!((healthy.fm4 - 3.0).abs() < 4.0 * (24.0 / m as f64).sqrt(), "fm4 {}", healthy.fm4);
        // Healthy: the difference signal is the noise; M6A and M8A near their Gaussian 15, 105
        // (their sampling spread is wide: higher moments converge slowly).
        assert!((healthy.m6a / 15.0 - 1.0).abs() < 0.25 && (healthy.m8a / 105.0 - 1.0).abs() < 0.6);
        // Documented directions (docs/features.md): a localised tooth impulse raises FM4, M6A,
        // M8A, NA4 and ER at once, even when small against the mesh ...
        assert!(small.fm4 > 10.0, "fm4 with impulse {}", small.fm4);
        assert!(small.er > 2.0 * healthy.er);
        assert!(small.na4 > healthy.na4 && small.m6a > healthy.m6a && small.m8a > healthy.m8a);
        // ... while FM0, the coarse indicator, barely moves until the impulse dominates the
        // peak-to-peak value.
        assert!((small.fm0 / healthy.fm0 - 1.0).abs() < 0.05);
        assert!(large.fm0 > 1.3 * healthy.fm0, "fm0 {} vs {}", large.fm0, healthy.fm0);
    }

    #[test]
    fn features_gear_noise_free_difference_signal_is_ill_conditioned() {
        // docs/features.md: with no noise and only regular content, the difference signal is
        // round-off and its moments are reported as NaN instead of as noise statistics.
        let m = 4096;
        let sets = thirty_teeth_sets();
        let clean: Vec<f64> =
            (0..m).map(|j| (30.0 * 2.0 * PI * j as f64 / m as f64).sin() + 2.0).collect();
        let ind = OrderAnalyzer::new().analyze(&clean, &sets);
        assert!(ind.fm4.is_nan() && ind.m6a.is_nan() && ind.na4.is_nan());
        assert!(ind.er < 1e-10);
        assert!((ind.fm0 - 2.0).abs() < 1e-9); // p2p 2 over amplitude 1
    }

    #[test]
    fn features_gear_mesh_sidebands_read_from_spectrum() {
        use crate::features::spectrum::{SpectrumAnalyzer, WindowKind};
        let fs = 50_000.0;
        let n = 250_000;
        let (f1, f2) = (24.7, 24.7 * 30.0 / 47.0);
        let gmf = 30.0 * f1;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                let w = 2.0 * PI * t;
                2.0 * (w * gmf).sin()
                    + 0.3 * (w * (gmf - f1)).sin()
                    + 0.2 * (w * (gmf + f1)).sin()
                    + 0.1 * (w * (gmf + f2)).sin()
                    + 0.7 * (w * 2.0 * gmf).sin()
            })
            .collect();
        let mut an = SpectrumAnalyzer::new();
        let mut spec = Spectrum::default();
        an.amplitude_spectrum(&x, fs, WindowKind::Hann, None, 0.5, &mut spec).unwrap();
        let mesh = MeshRef {
            name: "mesh1".into(),
            driving_teeth: 30,
            driven_teeth: 47,
            driving_shaft_hz: f1,
            driven_shaft_hz: f2,
            driving_gear: "gear1".into(),
            driven_gear: "gear2".into(),
        };
        let mut out = MeshLines::default();
        let std = time_stats(&x).std;
        mesh_spectrum_features(&spec, &mesh, 3, 0.005, std, &mut out);
        assert_eq!(out.harmonics.len(), 3);
        let close = |a: f64, b: f64| (a - b).abs() < 0.005 * b.max(0.01) + 1e-3;
        let h1 = out.harmonics[0];
        assert!(
            close(h1.amp, 2.0)
                && close(h1.driving[0], 0.3)
                && close(h1.driving[1], 0.2)
                && close(h1.driven[1], 0.1),
            "{out:?}"
        );
        assert!(close(out.harmonics[1].amp, 0.7));
        assert!((out.slf[0] - 0.5 / std).abs() < 0.01 * 0.5 / std);
        assert!((out.si[0] - 0.25).abs() < 0.003);
    }
}
