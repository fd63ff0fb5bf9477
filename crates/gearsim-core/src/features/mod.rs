//! Diagnostic features of simulated signals (issue 3): pure functions on sample slices, no I/O.
//!
//! In order of use:
//! 1. [`FeatureSettings`]: the typed, validated configuration (window, K peaks, bands, TSA,
//!    steady-state window). Sampling rate, noise and ADC belong to the sensor chain that
//!    records the signals first ([`crate::acquisition`]).
//! 2. [`CaseSignals`]: one case's recorded signals ([`SignalRef`]), meshes ([`MeshRef`]) and
//!    tachometer angles ([`TachoRef`]), all borrowed.
//! 3. [`FeatureExtractor`]: owns the FFT planners and every scratch buffer; a sweep worker keeps
//!    one per thread and calls [`FeatureExtractor::extract`] (or the allocation-free
//!    [`FeatureExtractor::extract_values`]) per case. [`extract`] is the one-shot form.
//! 4. [`FeatureExtractor::feature_names`]: the flat, ordered `(name, unit)` list, which depends
//!    only on the settings, the case's signal names and its meshes, never on the data: a
//!    feature that cannot be computed for a case is NaN, so Parquet columns line up.
//!
//! Building blocks, usable alone: [`time_domain::time_stats`],
//! [`spectrum::SpectrumAnalyzer::amplitude_spectrum`], [`spectrum::find_peaks`],
//! [`gear::tsa`], [`gear::OrderAnalyzer::analyze`], [`sensor::resample`],
//! [`sensor::add_noise`], [`sensor::tacho_pulses`].
//!
//! Per signal, in this order (`docs/features.md` has every formula and reference):
//! time domain (10), spectrum (2K peaks, centroid, bands), for each mesh 5H + 4 mesh values,
//! then 10 TSA condition indicators, then for each gear of the meshes its tooth-resolved
//! indicators (3, [`tooth`]) and the demodulation of each of its meshes (3 each, [`demod`]).
//! Names are `<signal>__<feature>`. [`baseline`] normalises a case's features by a unit's
//! healthy history once that history is known.

pub mod baseline;
pub mod demod;
pub mod gear;
pub mod sensor;
pub mod settings;
pub mod spectrum;
pub mod synthetic;
pub mod time_domain;
pub mod tooth;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use demod::{Demodulation, Demodulator};
pub use gear::{AngleGrid, ConditionIndicators, MeshLines, OrderAnalyzer, OrderSets, tsa};
pub use sensor::{ResampleGrid, Resampler, add_noise, angle_from_pulses, resample, tacho_pulses};
pub use settings::{Band, DEFAULT_SIGNALS, FeatureSettings, TsaReference};
pub use spectrum::{Peak, Spectrum, SpectrumAnalyzer, WindowKind, find_peaks};
use time_domain::MomentSums;
pub use time_domain::{TimeStats, time_stats};
pub use tooth::{ToothStats, tooth_stats};

/// Why features could not be computed. Settings errors name the field (dotted path inside the
/// feature settings), the value and the allowed range.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FeatureError {
    /// The settings text did not parse, or had an unknown key or a wrong type.
    #[error("invalid feature settings: {0}")]
    Parse(String),
    /// A value outside its allowed range.
    #[error("`{field}` = {value}: {allowed}")]
    OutOfRange {
        /// Dotted path of the field (`bands.1.hi_hz`, `meshes.0.driving_teeth`).
        field: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// Signals of one case that are not sampled alike.
    #[error(
        "`{name}` has {len} samples but `{reference}` has {expected}: all signals and tachos of a case share one sampling"
    )]
    LengthMismatch {
        /// The offending signal or tacho.
        name: String,
        /// Its length.
        len: usize,
        /// The reference signal.
        reference: String,
        /// The reference length.
        expected: usize,
    },
    /// A signal the post-processing reads is not in the simulation's record (it recorded
    /// only what other settings read, see `case::Keep`).
    #[error(
        "signal `{name}` was not recorded by the simulation: it kept only the signals of other post-processing settings"
    )]
    NotRecorded {
        /// The signal.
        name: String,
    },
    /// Too few samples for the analysis.
    #[error("{what}: {len} samples, need at least {min}")]
    TooShort {
        /// What was being computed (`spectrum`, `signal gear1_alpha after skip_s/duration_s`).
        what: String,
        /// Samples available.
        len: usize,
        /// Samples needed.
        min: usize,
    },
}

impl FeatureError {
    /// Shorthand for [`FeatureError::OutOfRange`].
    pub fn range(
        field: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        Self::OutOfRange { field: field.into(), value: value.to_string(), allowed: allowed.into() }
    }
}

/// One named signal of a case, borrowed from the solver's buffers.
#[derive(Debug, Clone, Copy)]
pub struct SignalRef<'a> {
    /// Signal name (`gear1_alpha`).
    pub name: &'a str,
    /// Unit (`rad/s^2`).
    pub unit: &'a str,
    /// Samples at the case's sample rate (the steady-state window).
    pub samples: &'a [f64],
}

/// A gear mesh of the case, for the mesh-aware features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshRef {
    /// Mesh name used in feature names (`mesh1`).
    pub name: String,
    /// Teeth of the driving gear.
    pub driving_teeth: u32,
    /// Teeth of the driven gear.
    pub driven_teeth: u32,
    /// Mean rotation frequency of the driving gear \[Hz\]; GMF = driving_teeth x this.
    pub driving_shaft_hz: f64,
    /// Mean rotation frequency of the driven gear \[Hz\].
    pub driven_shaft_hz: f64,
    /// Name of the driving gear (`gear1`): the gear-wise features of its TSA are named after
    /// it and read the tacho of that name.
    pub driving_gear: String,
    /// Name of the driven gear (`gear2`).
    pub driven_gear: String,
}

/// The unwrapped angle of a gear, used as the tachometer of the TSA.
#[derive(Debug, Clone, Copy)]
pub struct TachoRef<'a> {
    /// Gear name (`gear1`). Signals named `<name>_...` use this tacho; others use the first.
    pub name: &'a str,
    /// Unwrapped angle \[rad\], sampled like the signals.
    pub angle_rad: &'a [f64],
    /// Teeth of this gear: its mesh harmonics sit at shaft orders h x teeth in its TSA.
    pub teeth: u32,
    /// Whether angle 0 is the gear's own zero, where its tooth 1 (index 0) enters mesh: true
    /// for a gear's own encoder, once-per-rev tachometer or hub angle, and for an angle taken
    /// through a whole speed ratio from one of those. False for an angle whose zero is only
    /// known up to a whole pulse of another shaft's tachometer (a fractional ratio, or more
    /// than one pulse per revolution): its TSA is right but does not say which tooth is
    /// which, so the worst-tooth index is NaN.
    pub indexed: bool,
}

/// Everything the features need from one case.
#[derive(Debug, Clone, Copy)]
pub struct CaseSignals<'a> {
    /// Sample rate of every signal \[Hz\].
    pub sample_rate_hz: f64,
    /// The case's signals, in the solver's order.
    pub signals: &'a [SignalRef<'a>],
    /// The case's meshes.
    pub meshes: &'a [MeshRef],
    /// Tachometer angles; empty: the TSA indicators are NaN.
    pub tachos: &'a [TachoRef<'a>],
}

/// One named feature value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    /// `<signal>__<feature>`.
    pub name: String,
    /// Unit (`-` for dimensionless).
    pub unit: String,
    /// Value; NaN when undefined for this case.
    pub value: f64,
}

/// Receives a case's features one at a time, in output order: the single walk
/// ([`FeatureExtractor::emit`]) that gives both the names and the values, so they cannot
/// disagree. A feature's name is `<signal>__<feature>`; `feature` is formatted only by sinks
/// that want names.
pub trait FeatureSink {
    /// One feature of `signal`.
    fn put(&mut self, signal: &str, feature: std::fmt::Arguments<'_>, unit: &str, value: f64);
}

/// Collects `(name, unit)` pairs.
struct NameSink(Vec<(String, String)>);

impl FeatureSink for NameSink {
    fn put(&mut self, signal: &str, feature: std::fmt::Arguments<'_>, unit: &str, _: f64) {
        self.0.push((format!("{signal}__{feature}"), unit.to_string()));
    }
}

/// Collects values only.
struct ValueSink<'a>(&'a mut Vec<f64>);

impl FeatureSink for ValueSink<'_> {
    fn put(&mut self, _: &str, _: std::fmt::Arguments<'_>, _: &str, value: f64) {
        self.0.push(value);
    }
}

/// The unit of a feature: the signal's, its square, dimensionless, or revolutions.
#[derive(Clone, Copy)]
enum UnitOf {
    Signal,
    Squared,
    None,
    Rev,
}

/// A feature of a computed record: name, unit, value.
type Field<R, U> = (&'static str, U, fn(&R) -> f64);

/// Time-domain features, in order.
const TIME_FEATURES: [Field<TimeStats, UnitOf>; 10] = [
    ("mean", UnitOf::Signal, |t| t.mean),
    ("std", UnitOf::Signal, |t| t.std),
    ("rms", UnitOf::Signal, |t| t.rms),
    ("peak", UnitOf::Signal, |t| t.peak),
    ("peak_to_peak", UnitOf::Signal, |t| t.peak_to_peak),
    ("crest_factor", UnitOf::None, |t| t.crest_factor),
    ("kurtosis", UnitOf::None, |t| t.kurtosis),
    ("skewness", UnitOf::None, |t| t.skewness),
    ("shape_factor", UnitOf::None, |t| t.shape_factor),
    ("impulse_factor", UnitOf::None, |t| t.impulse_factor),
];

/// The TSA of one signal: the revolutions averaged and its condition indicators.
#[derive(Debug, Clone, Copy)]
struct TsaResult {
    revolutions: f64,
    ci: ConditionIndicators,
}

impl TsaResult {
    const NAN: Self = Self { revolutions: f64::NAN, ci: ConditionIndicators::NAN };
}

/// The one feature that counts something about the computation rather than measuring the
/// signal: the revolutions a TSA averaged (it leaks the speed and the run length).
const TSA_REVOLUTIONS: &str = "tsa_revolutions";

/// Whether `feature` (a column name's part after `<signal>__`) is bookkeeping of the feature
/// computation, not a measurement: a dataset keeps such columns apart from the features, and
/// no baseline normalises them.
pub fn is_bookkeeping(feature: &str) -> bool {
    feature == TSA_REVOLUTIONS
}

/// Condition-indicator features, in order. The two variances are what a healthy history
/// normalises NA4 and FM4 by ([`baseline`]).
const TSA_FEATURES: [Field<TsaResult, UnitOf>; 10] = [
    (TSA_REVOLUTIONS, UnitOf::Rev, |r| r.revolutions),
    ("tsa_rms", UnitOf::Signal, |r| r.ci.tsa_rms),
    ("fm0", UnitOf::None, |r| r.ci.fm0),
    ("fm4", UnitOf::None, |r| r.ci.fm4),
    ("m6a", UnitOf::None, |r| r.ci.m6a),
    ("m8a", UnitOf::None, |r| r.ci.m8a),
    ("na4", UnitOf::None, |r| r.ci.na4),
    ("er", UnitOf::None, |r| r.ci.er),
    ("tsa_residual_var", UnitOf::Squared, |r| r.ci.residual_var),
    ("tsa_difference_var", UnitOf::Squared, |r| r.ci.difference_var),
];

/// Tooth-resolved features of a gear, in order (`<gear>_<feature>`).
const TOOTH_FEATURES: [Field<ToothStats, UnitOf>; 3] = [
    ("tooth_energy_ratio", UnitOf::None, |t| t.energy_ratio),
    ("tooth_z", UnitOf::None, |t| t.robust_z),
    ("worst_tooth", UnitOf::None, |t| t.worst_tooth),
];

/// Demodulation features of a gear's mesh, in order (`<gear>_<mesh>_<feature>`); `None`: in
/// radians.
const DEMOD_FEATURES: [Field<Demodulation, Option<UnitOf>>; 3] = [
    ("am_kurtosis", Some(UnitOf::None), |d| d.am_kurtosis),
    ("pm_kurtosis", Some(UnitOf::None), |d| d.pm_kurtosis),
    ("pm_peak", None, |d| d.pm_peak_rad),
];

/// A gear of a case's meshes, for the gear-wise features: its name (that of its tacho), its
/// teeth and the meshes it is in.
#[derive(Debug, Clone, PartialEq)]
pub struct GearOfMeshes<'a> {
    /// Gear name.
    pub name: &'a str,
    /// Teeth.
    pub teeth: u32,
    /// Indices of the meshes it is in, in mesh order.
    pub meshes: Vec<usize>,
}

/// The gears of `meshes`, each once, in order of first appearance (driving before driven).
pub fn gears_of_meshes(meshes: &[MeshRef]) -> Vec<GearOfMeshes<'_>> {
    let mut gears: Vec<GearOfMeshes> = Vec::new();
    for (i, m) in meshes.iter().enumerate() {
        for (name, teeth) in [(&m.driving_gear, m.driving_teeth), (&m.driven_gear, m.driven_teeth)]
        {
            match gears.iter_mut().find(|g| g.name == name.as_str()) {
                Some(g) => g.meshes.push(i),
                None => gears.push(GearOfMeshes { name, teeth, meshes: vec![i] }),
            }
        }
    }
    gears
}

/// The gear-wise features of one signal and gear: tooth-resolved, and per mesh of the gear
/// its demodulation.
#[derive(Debug, Clone, Default)]
struct GearRecord {
    tooth: Option<ToothStats>,
    demod: Vec<Demodulation>,
}

/// Dimensionless unit.
const NO_UNIT: &str = "-";

/// Fewest samples a signal may have after the steady-state cut (and resampling).
pub const MIN_SAMPLES: usize = 64;

fn squared(unit: &str) -> String {
    if unit.is_empty() || unit == NO_UNIT {
        NO_UNIT.to_string()
    } else if unit.chars().all(|c| c.is_ascii_alphanumeric()) {
        format!("{unit}^2")
    } else {
        format!("({unit})^2")
    }
}

fn unit_or_none(unit: &str) -> &str {
    if unit.is_empty() { NO_UNIT } else { unit }
}

/// Everything computed for one featurised signal of a case, kept until the walk emits it.
#[derive(Debug, Clone, Default)]
struct SignalRecord {
    time: Option<TimeStats>,
    peaks: Vec<Peak>,
    centroid_hz: f64,
    bands: Vec<f64>,
    meshes: Vec<MeshLines>,
    tsa: Option<TsaResult>,
    /// Per gear of [`gears_of_meshes`], its TSA's gear-wise features.
    gears: Vec<GearRecord>,
}

/// Computes the features of cases, reusing FFT plans, filters and buffers from call to call.
#[derive(Debug)]
pub struct FeatureExtractor {
    settings: FeatureSettings,
    spectrum: SpectrumAnalyzer,
    spec: Spectrum,
    peak_candidates: Vec<usize>,
    orders: OrderAnalyzer,
    /// Per tacho: its TSA grid and whether it was built for this case (`None`: not yet;
    /// grids are built on first use, so an unused tacho costs nothing).
    grids: Vec<(AngleGrid, Option<bool>)>,
    /// Per featurised signal: (index in the case, tacho used).
    selected: Vec<(usize, Option<usize>)>,
    /// Per featurised signal: what the walk emits.
    records: Vec<SignalRecord>,
    tsa_bufs: Vec<Vec<f64>>,
    tsa_scratch: gear::TsaScratch,
    demodulator: Demodulator,
    /// Scratch of [`tooth_stats`].
    tooth_energies: Vec<f64>,
    tooth_sorted: Vec<f64>,
}

impl FeatureExtractor {
    /// An extractor for `settings` (validated here).
    pub fn new(settings: FeatureSettings) -> Result<Self, FeatureError> {
        settings.validate()?;
        Ok(Self {
            settings,
            spectrum: SpectrumAnalyzer::new(),
            spec: Spectrum::default(),
            peak_candidates: Vec::new(),
            orders: OrderAnalyzer::new(),
            grids: Vec::new(),
            selected: Vec::new(),
            records: Vec::new(),
            tsa_bufs: Vec::new(),
            tsa_scratch: gear::TsaScratch::default(),
            demodulator: Demodulator::new(),
            tooth_energies: Vec::new(),
            tooth_sorted: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &FeatureSettings {
        &self.settings
    }

    /// Number of features per featurised signal of a case with these meshes.
    pub fn features_per_signal(&self, meshes: &[MeshRef]) -> usize {
        let s = &self.settings;
        let gears = gears_of_meshes(meshes);
        TIME_FEATURES.len()
            + 2 * s.peaks
            + 1
            + s.bands.len()
            + meshes.len() * gear::mesh_feature_count(s.mesh_harmonics)
            + TSA_FEATURES.len()
            + gears.len() * TOOTH_FEATURES.len()
            + gears.iter().map(|g| g.meshes.len()).sum::<usize>() * DEMOD_FEATURES.len()
    }

    /// The names `(signal, unit)` of the featurised signals among `signals`, in order: what
    /// decides the feature columns (with the meshes).
    pub fn selected_signals<'a>(&self, signals: &[(&'a str, &'a str)]) -> Vec<(&'a str, &'a str)> {
        signals.iter().copied().filter(|(n, _)| self.settings.selects(n)).collect()
    }

    /// The `(name, unit)` of every feature, in output order, for a case with these signals
    /// `(name, unit)` and meshes. Depends on nothing else.
    pub fn feature_names(
        &self,
        signal_names_units: &[(&str, &str)],
        meshes: &[MeshRef],
    ) -> Vec<(String, String)> {
        let mut sink = NameSink(Vec::new());
        for (sig, unit) in self.selected_signals(signal_names_units) {
            emit_signal(&self.settings, meshes, sig, unit, None, &mut sink);
        }
        sink.0
    }

    /// The features of `case`, named.
    pub fn extract(&mut self, case: &CaseSignals) -> Result<Vec<Feature>, FeatureError> {
        let mut values = Vec::new();
        self.extract_values(case, &mut values)?;
        let su: Vec<(&str, &str)> = case.signals.iter().map(|s| (s.name, s.unit)).collect();
        Ok(self
            .feature_names(&su, case.meshes)
            .into_iter()
            .zip(values)
            .map(|((name, unit), value)| Feature { name, unit, value })
            .collect())
    }

    /// The feature values of `case` into `out` (cleared first), in the order of
    /// [`Self::feature_names`]. Buffers grow to the case size once and are reused.
    pub fn extract_values(
        &mut self,
        case: &CaseSignals,
        out: &mut Vec<f64>,
    ) -> Result<(), FeatureError> {
        out.clear();
        self.emit(case, &mut ValueSink(out))
    }

    /// Computes the features of `case` and hands each to `sink`, in output order.
    ///
    /// Two passes: every signal's time-domain, spectrum and mesh features first, then the TSA
    /// of all signals that share a tacho together ([`gear::tsa_many`]); then the walk.
    pub fn emit(
        &mut self,
        case: &CaseSignals,
        sink: &mut dyn FeatureSink,
    ) -> Result<(), FeatureError> {
        let (start, len) = self.check_case(case)?;
        self.spectral_pass(case, start, len, case.sample_rate_hz)?;
        self.tsa_pass(case, start, len);
        for (slot, &(index, _)) in self.selected.iter().enumerate() {
            let sig = &case.signals[index];
            emit_signal(
                &self.settings,
                case.meshes,
                sig.name,
                sig.unit,
                Some(&self.records[slot]),
                sink,
            );
        }
        Ok(())
    }

    /// Pass 1: per selected signal, its time-domain, spectrum and mesh features into its
    /// record; choose its tacho.
    fn spectral_pass(
        &mut self,
        case: &CaseSignals,
        start: usize,
        len: usize,
        fs: f64,
    ) -> Result<(), FeatureError> {
        self.grids.resize_with(case.tachos.len(), Default::default);
        self.grids.iter_mut().for_each(|g| g.1 = None);
        let Self { settings: s, spectrum, spec, peak_candidates, grids, selected, records, .. } =
            self;
        selected.clear();
        for (index, sig) in case.signals.iter().enumerate().filter(|(_, sig)| s.selects(sig.name)) {
            let slot = selected.len();
            if records.len() <= slot {
                records.push(SignalRecord::default());
            }
            let x = &sig.samples[start..start + len];
            let rec = &mut records[slot];
            // The time-domain statistics ride on the spectrum's windowing pass, which reads
            // the signal from memory once for both.
            let mut sums = MomentSums::about_estimated_mean(x);
            spectrum.amplitude_spectrum_visiting(
                x,
                fs,
                s.window,
                s.welch_segment,
                s.welch_overlap,
                spec,
                &mut |block| sums.add(block),
            )?;
            let t = sums.finish();
            rec.time = Some(t);
            find_peaks(spec, s.peaks, s.peak_min_separation_hz, peak_candidates, &mut rec.peaks);
            rec.centroid_hz = spectrum::spectral_centroid(spec);
            rec.bands.clear();
            rec.bands.extend(s.bands.iter().map(|b| spectrum::band_power(spec, b.lo_hz, b.hi_hz)));
            rec.meshes.resize_with(case.meshes.len(), MeshLines::default);
            for (m, lines) in case.meshes.iter().zip(&mut rec.meshes) {
                gear::mesh_spectrum_features(
                    spec,
                    m,
                    s.mesh_harmonics,
                    s.mesh_tolerance,
                    t.std,
                    lines,
                );
            }
            rec.tsa = None;
            let tacho = tacho_for(case.tachos, sig.name).filter(|&i| {
                let (grid, state) = &mut grids[i];
                *state.get_or_insert_with(|| {
                    let t = &case.tachos[i];
                    build_tacho_grid(s, t, start, len, grid)
                })
            });
            selected.push((index, tacho));
        }
        Ok(())
    }

    /// Pass 2: per tacho, the TSA of every signal that reads it, averaged together: the
    /// signals whose own tacho it is (their condition indicators) and, when the tacho is that
    /// of a gear of the meshes, every featurised signal (that gear's tooth-resolved and
    /// demodulation features).
    fn tsa_pass(&mut self, case: &CaseSignals, start: usize, len: usize) {
        let Self {
            settings: s,
            orders,
            grids,
            selected,
            records,
            tsa_bufs,
            tsa_scratch,
            demodulator,
            tooth_energies,
            tooth_sorted,
            ..
        } = self;
        let gears = gears_of_meshes(case.meshes);
        for rec in records.iter_mut().take(selected.len()) {
            rec.gears.clear();
            rec.gears.resize_with(gears.len(), GearRecord::default);
        }
        for (i, tacho) in case.tachos.iter().enumerate() {
            let gear = gears.iter().position(|g| g.name == tacho.name);
            let reads = |sel: &(usize, Option<usize>)| gear.is_some() || sel.1 == Some(i);
            let members: Vec<usize> =
                (0..selected.len()).filter(|&k| reads(&selected[k])).collect();
            if members.is_empty() {
                continue;
            }
            let (grid, state) = &mut grids[i];
            if !*state.get_or_insert_with(|| build_tacho_grid(s, tacho, start, len, grid)) {
                continue;
            }
            let xs: Vec<&[f64]> = members
                .iter()
                .map(|&k| &case.signals[selected[k].0].samples[start..start + len])
                .collect();
            tsa_bufs.resize_with(tsa_bufs.len().max(members.len()), Vec::new);
            gear::tsa_many(&xs, grid, &mut tsa_bufs[..members.len()], tsa_scratch);
            let sets = OrderSets {
                teeth: tacho.teeth,
                harmonics: s.mesh_harmonics,
                shaft_orders: s.tsa_shaft_orders,
                sidebands: s.tsa_sidebands,
                regular_harmonics: s.tsa_regular_harmonics,
                other_mesh_orders: synchronous_mesh_orders(
                    case,
                    &tacho.angle_rad[start..start + len],
                    tacho.teeth,
                ),
            };
            let revolutions = grid.revolutions as f64;
            for (&k, tsa) in members.iter().zip(tsa_bufs.iter()) {
                let ci = orders.analyze(tsa, &sets);
                if selected[k].1 == Some(i) {
                    records[k].tsa = Some(TsaResult { revolutions, ci });
                }
                let Some(g) = gear else { continue };
                // `analyze` decomposes only a TSA it can resolve; its RMS is then finite.
                let decomposed = ci.tsa_rms.is_finite();
                let rec = &mut records[k].gears[g];
                rec.tooth = decomposed.then(|| {
                    tooth_stats(
                        &orders.residual,
                        tacho.teeth,
                        s.tooth_offset_pitches,
                        tacho.indexed,
                        tooth_energies,
                        tooth_sorted,
                    )
                });
                let carrier = (s.demod_harmonic * tacho.teeth) as usize;
                let half_width = demod::band_half_width(tacho.teeth);
                rec.demod.clear();
                for _ in &gears[g].meshes {
                    // Every mesh of a gear sits at the same orders of its TSA (h z): one band.
                    let d = if decomposed {
                        demodulator.demodulate(
                            orders.spectrum(),
                            tsa.len(),
                            carrier,
                            half_width,
                            &|k| sets.is_other_mesh(k),
                        )
                    } else {
                        Demodulation::NAN
                    };
                    rec.demod.push(d);
                }
            }
        }
    }

    /// Start and length of the analysed window of a signal of `n` samples.
    fn window(&self, fs: f64, n: usize, what: &str) -> Result<(usize, usize), FeatureError> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(FeatureError::range("sample_rate_hz", fs, "a finite rate > 0 Hz"));
        }
        let start = ((self.settings.skip_s * fs).round() as usize).min(n);
        let mut len = n - start;
        if let Some(d) = self.settings.duration_s {
            len = len.min((d * fs).round() as usize);
        }
        if len < MIN_SAMPLES {
            return Err(FeatureError::TooShort {
                what: format!("{what} after skip_s/duration_s"),
                len,
                min: MIN_SAMPLES,
            });
        }
        Ok((start, len))
    }

    /// Checks that the case is consistent; returns the analysed window.
    fn check_case(&self, case: &CaseSignals) -> Result<(usize, usize), FeatureError> {
        let Some(first) = case.signals.first() else {
            return Err(FeatureError::range("signals", "[]", "at least one signal"));
        };
        let n = first.samples.len();
        let mismatch = |name: &str, len: usize| FeatureError::LengthMismatch {
            name: name.to_string(),
            len,
            reference: first.name.to_string(),
            expected: n,
        };
        for s in case.signals {
            if s.samples.len() != n {
                return Err(mismatch(s.name, s.samples.len()));
            }
        }
        for (i, t) in case.tachos.iter().enumerate() {
            if t.angle_rad.len() != n {
                return Err(mismatch(t.name, t.angle_rad.len()));
            }
            if t.teeth == 0 {
                return Err(FeatureError::range(
                    format!("tachos.{i}.teeth"),
                    0,
                    "at least 1 tooth",
                ));
            }
        }
        for (i, m) in case.meshes.iter().enumerate() {
            for (field, v) in [("driving_teeth", m.driving_teeth), ("driven_teeth", m.driven_teeth)]
            {
                if v == 0 {
                    return Err(FeatureError::range(
                        format!("meshes.{i}.{field}"),
                        v,
                        "at least 1 tooth",
                    ));
                }
            }
            for (field, v) in
                [("driving_shaft_hz", m.driving_shaft_hz), ("driven_shaft_hz", m.driven_shaft_hz)]
            {
                // NaN: the speed is unknown (a tachometer with fewer than two pulses in the
                // window); the mesh's lines are then NaN, like any feature that cannot be had.
                if !(v.is_nan() || (v.is_finite() && v > 0.0)) {
                    return Err(FeatureError::range(
                        format!("meshes.{i}.{field}"),
                        v,
                        "a finite frequency > 0 Hz (or NaN: unknown)",
                    ));
                }
            }
        }
        self.window(case.sample_rate_hz, n, &format!("signal `{}`", first.name))
    }
}

/// The walk over one signal's features, in output order: time domain, spectral peaks,
/// centroid, bands, each mesh's lines, the TSA indicators. `rec = None` emits the names with
/// NaN values (the schema of a case known before running it).
fn emit_signal(
    s: &FeatureSettings,
    meshes: &[MeshRef],
    sig: &str,
    unit: &str,
    rec: Option<&SignalRecord>,
    sink: &mut dyn FeatureSink,
) {
    let unit = unit_or_none(unit);
    let sq = squared(unit);
    let unit_of = |u: UnitOf| match u {
        UnitOf::Signal => unit,
        UnitOf::Squared => sq.as_str(),
        UnitOf::None => NO_UNIT,
        UnitOf::Rev => "rev",
    };
    let time = rec.and_then(|r| r.time).unwrap_or(TimeStats::NAN);
    for (f, u, value) in TIME_FEATURES {
        sink.put(sig, format_args!("{f}"), unit_of(u), value(&time));
    }
    for k in 1..=s.peaks {
        let p = rec.and_then(|r| r.peaks.get(k - 1));
        sink.put(sig, format_args!("peak{k}_hz"), "Hz", p.map_or(f64::NAN, |p| p.freq_hz));
        sink.put(sig, format_args!("peak{k}_amp"), unit, p.map_or(f64::NAN, |p| p.amplitude));
    }
    sink.put(sig, format_args!("centroid_hz"), "Hz", rec.map_or(f64::NAN, |r| r.centroid_hz));
    for (i, b) in s.bands.iter().enumerate() {
        let v = rec.and_then(|r| r.bands.get(i).copied()).unwrap_or(f64::NAN);
        sink.put(sig, format_args!("band_{}", b.name), &sq, v);
    }
    for (i, m) in meshes.iter().enumerate() {
        let lines = rec.and_then(|r| r.meshes.get(i));
        MeshLines::emit(lines, sig, &m.name, s.mesh_harmonics, unit, sink);
    }
    let tsa = rec.and_then(|r| r.tsa).unwrap_or(TsaResult::NAN);
    for (f, u, value) in TSA_FEATURES {
        sink.put(sig, format_args!("{f}"), unit_of(u), value(&tsa));
    }
    for (g, gear) in gears_of_meshes(meshes).iter().enumerate() {
        let gr = rec.and_then(|r| r.gears.get(g));
        let tooth = gr.and_then(|r| r.tooth).unwrap_or(ToothStats::NAN);
        for (f, u, value) in TOOTH_FEATURES {
            sink.put(sig, format_args!("{}_{f}", gear.name), unit_of(u), value(&tooth));
        }
        for (j, &mi) in gear.meshes.iter().enumerate() {
            let d = gr.and_then(|r| r.demod.get(j)).copied().unwrap_or(Demodulation::NAN);
            let mesh = &meshes[mi].name;
            for (f, u, value) in DEMOD_FEATURES {
                let unit = u.map_or("rad", unit_of);
                sink.put(sig, format_args!("{}_{mesh}_{f}", gear.name), unit, value(&d));
            }
        }
    }
}

/// Builds the TSA grid of tacho `t` for the analysed window. `false`: no usable grid.
fn build_tacho_grid(
    s: &FeatureSettings,
    t: &TachoRef,
    start: usize,
    len: usize,
    grid: &mut AngleGrid,
) -> bool {
    let angle = &t.angle_rad[start..start + len];
    let max_order = (s.mesh_harmonics * t.teeth + s.tsa_sidebands).max(s.tsa_shaft_orders);
    let m = match s.tsa_samples_per_rev {
        Some(m) => Some(m as usize),
        None => gear::auto_samples_per_rev(angle, max_order),
    };
    match m {
        Some(m) => gear::build_angle_grid(angle, m, s.tsa_revolutions.map(|r| r as usize), grid),
        None => false,
    }
}

/// The tacho of signal `name`: the one whose name followed by `_` starts it, else the first.
fn tacho_for(tachos: &[TachoRef], name: &str) -> Option<usize> {
    tachos
        .iter()
        .position(|t| name.strip_prefix(t.name).is_some_and(|rest| rest.starts_with('_')))
        .or(if tachos.is_empty() { None } else { Some(0) })
}

/// One-shot feature extraction (builds a [`FeatureExtractor`]; keep one to reuse its plans).
pub fn extract(
    case: &CaseSignals,
    settings: &FeatureSettings,
) -> Result<Vec<Feature>, FeatureError> {
    FeatureExtractor::new(settings.clone())?.extract(case)
}

/// One-sided amplitude spectrum of `x` with the settings' window and Welch options
/// (convenience; see [`SpectrumAnalyzer`]).
pub fn amplitude_spectrum(
    x: &[f64],
    fs_hz: f64,
    settings: &FeatureSettings,
) -> Result<Spectrum, FeatureError> {
    let mut spec = Spectrum::default();
    SpectrumAnalyzer::new().amplitude_spectrum(
        x,
        fs_hz,
        settings.window,
        settings.welch_segment,
        settings.welch_overlap,
        &mut spec,
    )?;
    Ok(spec)
}

/// Mean rotation frequency \[Hz\] of an unwrapped angle sampled at `rate_hz`: its slope end
/// to end (NaN for fewer than two samples).
pub fn mean_rotation_hz(angle_rad: &[f64], rate_hz: f64) -> f64 {
    match angle_rad {
        [first, .., last] => {
            (last - first) * rate_hz / (angle_rad.len() - 1) as f64 / std::f64::consts::TAU
        }
        _ => f64::NAN,
    }
}

/// The gear-mesh frequencies of `case` that are whole orders of the gear whose unwrapped
/// angle over the window is `angle_rad` (and not harmonics of its own `teeth`), as those
/// orders. A mesh counts as synchronous when its frequency is within 0.01 of a whole order of
/// the gear's mean speed: integer tooth ratios make it exact up to the shafts' elastic drift.
fn synchronous_mesh_orders(case: &CaseSignals, angle_rad: &[f64], teeth: u32) -> Vec<u32> {
    let gear_hz = mean_rotation_hz(angle_rad, case.sample_rate_hz).abs();
    if !(gear_hz.is_finite() && gear_hz > 0.0) {
        return Vec::new();
    }
    let mut orders: Vec<u32> = case
        .meshes
        .iter()
        .map(|m| m.driving_teeth as f64 * m.driving_shaft_hz / gear_hz)
        .filter(|o| o.is_finite() && *o >= 1.0 && (o - o.round()).abs() < 0.01)
        .map(|o| o.round() as u32)
        .filter(|&o| teeth == 0 || o % teeth != 0)
        .collect();
    orders.sort_unstable();
    orders.dedup();
    orders
}

#[cfg(test)]
mod tests;
