//! One case end to end, in memory: config -> validated model -> signals -> the sensor record
//! ([`crate::acquisition`]) -> features over its steady-state window. The unit of work of
//! `gearsim simulate` and every sweep worker, so they all compute features the same way.
//!
//! The simulation ([`simulate_case`]) and its post-processing ([`PostProcessor::process`]:
//! record, then features) are separate steps, so one simulation can serve several sensor
//! chains or feature settings (a sweep's post-processing axes).

use thiserror::Error;

use crate::acquisition::{FrontEnd, SensorChain, Timing};
use crate::config::ModelConfig;
use crate::error::{ConfigError, SimError};
use crate::features::{
    CaseSignals, Feature, FeatureError, FeatureExtractor, FeatureSettings, MeshRef, SignalRef,
    TachoRef, TsaReference,
};
use crate::model::{Model, SignalSpec, Warning, mesh_name};
use crate::signals::{Observer, SignalBuffer, SignalView};
use crate::solver::{self, RunStats};
use std::borrow::Cow;

/// Why a case produced no features.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CaseError {
    /// The configuration was rejected.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The simulation diverged or was cancelled.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The features could not be computed (e.g. a steady-state window too short).
    #[error("features: {0}")]
    Feature(#[from] FeatureError),
}

/// Everything a finished case yields.
#[derive(Debug, Clone)]
pub struct CaseOutput {
    /// The validated model.
    pub model: Model,
    /// Validation warnings, then the run's own (`RunStats::warnings`).
    pub warnings: Vec<Warning>,
    /// Every signal, every sample from t = 0.
    pub signals: SignalBuffer,
    /// What the sensor chain recorded: the featurised signals, the tachometers and the
    /// requested extra signals, in model order, from t = 0 at the sensor rate.
    pub record: SignalBuffer,
    /// Solver counters.
    pub stats: RunStats,
    /// Feature values over the steady-state window of `record`, in [`feature_columns`] order.
    pub features: Vec<f64>,
}

/// A finished simulation, before any post-processing.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// The validated model.
    pub model: Model,
    /// Validation warnings, then the run's own.
    pub warnings: Vec<Warning>,
    /// The recorded signals (every one unless the simulation was told to [`Keep`] fewer),
    /// every sample from t = 0.
    pub signals: SignalBuffer,
    /// Solver counters.
    pub stats: RunStats,
}

/// The post-processing of cases: a sensor chain and a feature extractor, whose filters, FFT
/// plans and buffers are reused from case to case.
#[derive(Debug)]
pub struct PostProcessor {
    /// The sensor chain.
    pub front_end: FrontEnd,
    /// The features.
    pub extractor: FeatureExtractor,
}

impl PostProcessor {
    /// A post-processor for these settings (validated here).
    pub fn new(sensor: SensorChain, features: FeatureSettings) -> Result<Self, FeatureError> {
        Ok(Self { front_end: FrontEnd::new(sensor)?, extractor: FeatureExtractor::new(features)? })
    }

    /// The sensor record of `sim` (its featurised signals, tachometers and the signals named
    /// in `extra`) and its features; `seed` seeds the sensor noise.
    pub fn process(
        &mut self,
        sim: &Simulated,
        seed: u64,
        extra: &[String],
    ) -> Result<(SignalBuffer, Vec<f64>), FeatureError> {
        let (record, features) = self.process_into(sim, seed, extra, SignalBuffer::default())?;
        Ok((record.into_buffer(), features))
    }

    /// [`Self::process`] into `record`, a buffer of an earlier case whose allocations it
    /// reuses; the record's columns are borrowed from `sim` where the chain records them
    /// unchanged (see [`SensorRecord`]).
    pub fn process_into<'s>(
        &mut self,
        sim: &'s Simulated,
        seed: u64,
        extra: &[String],
        mut record: SignalBuffer,
    ) -> Result<(SensorRecord<'s>, Vec<f64>), FeatureError> {
        let model = &sim.model;
        // Indices into the simulation's record, which may hold fewer signals than the model.
        let which = recorded_signals(model, self.extractor.settings(), extra)
            .into_iter()
            .map(|i| {
                let name = &model.signals[i].name;
                let raw = sim.signals.signals.iter().position(|s| s.name == *name);
                raw.ok_or_else(|| FeatureError::NotRecorded { name: name.clone() })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let fs = 1.0 / model.sample_interval_s();
        let steady = model.config.sim.steady_start_s;
        let unchanged = self.front_end.chain().is_identity();
        let timing = if unchanged {
            self.front_end.record_layout(&sim.signals, fs, &which, &mut record)?
        } else {
            self.front_end.record(&sim.signals, fs, &which, steady, seed, &mut record)?
        };
        let borrowed =
            unchanged.then(|| which.iter().map(|&i| sim.signals.columns[i].as_slice()).collect());
        let record = SensorRecord { buffer: record, borrowed };
        let raw = Some((&sim.signals, &timing));
        let features = case_features(model, raw, &record.view(), timing.rate_hz, self)?;
        Ok((record, features))
    }

    /// The features of a sensor `record` recorded at `rate_hz` (at least the signals of
    /// [`recorded_signals`], in model order, covering the steady window to the record's end),
    /// with no simulation at hand: the features of a stored dataset recomputed. Equal to the
    /// features [`Self::process`] gave for the same record; needs the tachometer reference.
    pub fn features_of_record(
        &mut self,
        model: &Model,
        record: &SignalBuffer,
        rate_hz: f64,
    ) -> Result<Vec<f64>, FeatureError> {
        case_features(model, None, &record.view(), rate_hz, self)
    }
}

/// A case's sensor record as [`PostProcessor::process_into`] leaves it. Where the chain
/// records the solver output unchanged ([`SensorChain::is_identity`]: the main job's, every
/// sample at the solver rate) its columns are the simulation's own, borrowed: a copy was
/// about a tenth of such a case's post-processing, and as much memory again as the
/// simulation's featurised columns (4 MB a column for 5 s at 100 kHz).
#[derive(Debug)]
pub struct SensorRecord<'a> {
    /// The record's signals and sample times; its columns too unless `borrowed`.
    buffer: SignalBuffer,
    /// The simulation's columns, one per signal of `buffer`, when the record is made of them.
    borrowed: Option<Vec<&'a [f64]>>,
}

impl SensorRecord<'_> {
    /// The record, read in place.
    pub fn view(&self) -> SignalView<'_> {
        match &self.borrowed {
            Some(columns) => SignalView {
                signals: &self.buffer.signals,
                t_s: &self.buffer.t_s,
                columns: columns.clone(),
            },
            None => self.buffer.view(),
        }
    }

    /// The record as a buffer of its own, borrowed columns copied in.
    pub fn into_buffer(self) -> SignalBuffer {
        let Self { mut buffer, borrowed } = self;
        if let Some(columns) = borrowed {
            buffer.columns.resize_with(columns.len(), Vec::new);
            for (own, column) in buffer.columns.iter_mut().zip(columns) {
                own.clear();
                own.extend_from_slice(column);
            }
        }
        buffer
    }

    /// The record's allocations, for the next case's [`PostProcessor::process_into`].
    pub fn into_spare(self) -> SignalBuffer {
        self.buffer
    }
}

/// The signals the sensor records for a case, in model order: those the features select,
/// every shaft sensor (tachometer, encoder: the TSA's angle references), and those named in
/// `extra`.
pub fn recorded_signals(model: &Model, features: &FeatureSettings, extra: &[String]) -> Vec<usize> {
    use crate::model::Source;
    (0..model.signals.len())
        .filter(|&i| {
            let s = &model.signals[i];
            features.selects(&s.name)
                || matches!(s.source, Source::Tacho { .. } | Source::Encoder(_))
                || extra.contains(&s.name)
        })
        .collect()
}

impl CaseOutput {
    /// The features with their names and units (the columns of [`feature_columns`]).
    pub fn named_features(&self, extractor: &FeatureExtractor) -> Vec<Feature> {
        feature_columns(&self.model, extractor)
            .into_iter()
            .zip(&self.features)
            .map(|((name, unit), &value)| Feature { name, unit, value })
            .collect()
    }
}

fn mesh_refs(model: &Model, shaft_hz: &dyn Fn(usize) -> f64) -> Vec<MeshRef> {
    model
        .meshes
        .iter()
        .enumerate()
        .map(|(i, m)| MeshRef {
            name: mesh_name(i),
            driving_teeth: model.gears[m.driving].teeth() as u32,
            driven_teeth: model.gears[m.driven].teeth() as u32,
            driving_shaft_hz: shaft_hz(m.driving),
            driven_shaft_hz: shaft_hz(m.driven),
            driving_gear: model.gears[m.driving].name.clone(),
            driven_gear: model.gears[m.driven].name.clone(),
        })
        .collect()
}

/// The meshes of a finished case with the true mean shaft speeds over its steady window (the
/// solver's `gear*_omega`; the features themselves take the speeds from their angle
/// reference, see [`PostProcessor::features_of_record`]).
pub fn mesh_refs_of(out: &CaseOutput) -> Vec<MeshRef> {
    let from = out.signals.index_at(out.model.config.sim.steady_start_s);
    mesh_refs(&out.model, &|g| {
        out.signals.get(&format!("{}_omega", out.model.gears[g].name)).map_or(f64::NAN, |w| {
            let w = &w[from..];
            w.iter().sum::<f64>() / w.len() as f64 / std::f64::consts::TAU
        })
    })
}

fn names_units(model: &Model) -> Vec<(&str, &str)> {
    model.signals.iter().map(|s| (s.name.as_str(), s.unit)).collect()
}

/// The `(name, unit)` of every feature column of this model, in order: known before running.
pub fn feature_columns(model: &Model, extractor: &FeatureExtractor) -> Vec<(String, String)> {
    extractor.feature_names(&names_units(model), &mesh_refs(model, &|_| f64::NAN))
}

/// What decides a model's feature columns besides the settings: its featurised signals (name
/// and unit, in order) and its meshes' names and gears. Two models with equal keys have equal
/// [`feature_columns`]; comparing keys is how a sweep checks a case against its schema without
/// building 500 names per case.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FeatureKey {
    signals: Vec<(String, String)>,
    /// Per mesh: its name and those of its driving and driven gears.
    meshes: Vec<[String; 3]>,
}

/// The [`FeatureKey`] of `model` under `extractor`'s settings.
pub fn feature_key(model: &Model, extractor: &FeatureExtractor) -> FeatureKey {
    FeatureKey {
        signals: extractor
            .selected_signals(&names_units(model))
            .into_iter()
            .map(|(n, u)| (n.to_string(), u.to_string()))
            .collect(),
        meshes: (model.meshes.iter().enumerate())
            .map(|(i, m)| {
                let gear = |g: usize| model.gears[g].name.clone();
                [mesh_name(i), gear(m.driving), gear(m.driven)]
            })
            .collect(),
    }
}

/// Feature values of a sensor `record` at `rate_hz` over `[steady_start_s, end]`, in
/// [`feature_columns`] order. `raw` is the solver record and how the sensor sampled it, for an
/// ideal-encoder angle reference; `None` when only the record is at hand.
fn case_features(
    model: &Model,
    raw: Option<(&SignalBuffer, &Timing)>,
    record: &SignalView<'_>,
    rate_hz: f64,
    post: &mut PostProcessor,
) -> Result<Vec<f64>, FeatureError> {
    let from = record.index_at(model.config.sim.steady_start_s);
    let refs: Vec<SignalRef> = record
        .signals
        .iter()
        .zip(&record.columns)
        .map(|(s, c)| SignalRef { name: &s.name, unit: s.unit, samples: &c[from..] })
        .collect();
    let reference = post.extractor.settings().tsa_reference;
    let angles = reference_angles(model, raw, record, &post.front_end, from, reference)?;
    let tachos: Vec<TachoRef> = model
        .gears
        .iter()
        .zip(&angles)
        .filter_map(|(g, a)| {
            a.as_ref().map(|(angle, indexed)| TachoRef {
                name: &g.name,
                angle_rad: angle,
                teeth: g.teeth() as u32,
                indexed: *indexed,
            })
        })
        .collect();
    // The shaft speeds (and so the mesh frequencies) come from the same angle reference as the
    // TSA: with tachometers, what an analyst measures; never the solver's own speeds.
    let meshes = mesh_refs(model, &|g| {
        angles[g].as_ref().map_or(f64::NAN, |a| crate::features::mean_rotation_hz(&a.0, rate_hz))
    });
    let case =
        CaseSignals { sample_rate_hz: rate_hz, signals: &refs, meshes: &meshes, tachos: &tachos };
    let mut values = Vec::new();
    post.extractor.extract_values(&case, &mut values)?;
    Ok(values)
}

/// A gear's TSA angle reference over the analysed window, and whether its zero is the gear's
/// own ([`TachoRef::indexed`]).
type ReferenceAngle<'a> = (Cow<'a, [f64]>, bool);

/// Each gear's TSA angle reference over the record's window from sample `from` (see
/// [`TsaReference`]), with whether its zero is the gear's own ([`TachoRef::indexed`]): the
/// simulated hub angle read by an ideal encoder at the record's instants (this needs `raw`),
/// or the angle of the model's recorded shaft sensors. A gear takes its own sensor, else one
/// on its rotor chain (the same speed), else the first sensor times the nominal speed ratio;
/// encoders come before tachometers, as their count is an angle from the index mark where a
/// tachometer's is rebuilt from its pulses and known only up to a whole pulse.
fn reference_angles<'a>(
    model: &Model,
    raw: Option<(&'a SignalBuffer, &Timing)>,
    record: &SignalView<'a>,
    front_end: &FrontEnd,
    from: usize,
    reference: TsaReference,
) -> Result<Vec<Option<ReferenceAngle<'a>>>, FeatureError> {
    if reference == TsaReference::Tacho && model.tachos.is_empty() && model.encoders.is_empty() {
        return Err(FeatureError::range(
            "tsa_reference",
            "tacho",
            "`auto` or `angle` for a model without `[[tachos]]` or `[[encoders]]`",
        ));
    }
    if uses_hub_angles(model, reference) {
        let Some((raw, timing)) = raw else {
            return Err(FeatureError::range(
                "tsa_reference",
                format!("{reference:?}").to_lowercase(),
                "`tacho` (with `[[tachos]]` or `[[encoders]]` in the model) to compute features \
                 from a stored record: the `angle` reference reads the simulated hub angles",
            ));
        };
        let gear_angle = |g: usize| {
            raw.get(&format!("{}_phi", model.gears[g].name))
                .map(|a| (front_end.encoder(a, timing, from), true))
        };
        return Ok((0..model.gears.len()).map(gear_angle).collect());
    }
    // The shaft sensors, encoders first: (gear, angle over the window, the angle's period of
    // ambiguity in turns: 0 for an encoder's count from its index, 1 / pulses for a
    // tachometer's angle rebuilt from its first pulse in the window).
    let name = |g: usize| &model.gears[g].name;
    let encoders = model.encoders.iter().map(|e| {
        // The middle of the count: the hub is somewhere in it, the middle errs least.
        let half = 0.5 * e.count_rad();
        let angle = record
            .get(&format!("encoder_{}", name(e.gear)))
            .map(|x| x[from..].iter().map(|v| v + half).collect::<Vec<f64>>());
        (e.gear, angle, 0.0)
    });
    let tachos = model.tachos.iter().map(|&(g, pulses)| {
        let angle = record.get(&format!("tacho_{}", name(g))).and_then(|x| {
            let mut angle = Vec::new();
            crate::features::angle_from_pulses(&x[from..], pulses, &mut angle).then_some(angle)
        });
        (g, angle, 1.0 / f64::from(pulses))
    });
    let sensors: Vec<(usize, Vec<f64>, f64)> = encoders
        .chain(tachos)
        .filter_map(|(g, angle, period)| angle.map(|a| (g, a, period)))
        .collect();
    let chain = |g: usize| model.gears[g].chain;
    let ratio = |g: usize| model.chain_speed_ratio[chain(g)];
    Ok((0..model.gears.len())
        .map(|g| {
            let pick = sensors
                .iter()
                .find(|s| s.0 == g)
                .or_else(|| sensors.iter().find(|s| chain(s.0) == chain(g)))
                .or(sensors.first())?;
            let (sg, angle, period) = (pick.0, &pick.1, pick.2);
            if chain(sg) == chain(g) {
                return Some((Cow::Owned(angle.clone()), whole(period)));
            }
            let (rg, rs) = (ratio(g)?, ratio(sg)?);
            // The sensor's zero is known up to `period` turns of its own shaft: that many
            // turns times the ratio of this gear, harmless when a whole number.
            let angle = angle.iter().map(|v| v * rg / rs).collect();
            Some((Cow::Owned(angle), whole(rg / rs * period)))
        })
        .collect())
}

/// Whether `turns` is a whole number of turns (0 included), as a speed ratio of base radii
/// gives one (to rounding).
fn whole(turns: f64) -> bool {
    (turns - turns.round()).abs() < 1e-9
}

/// What a case's simulation records ([`solver::Recording`]).
#[derive(Debug, Clone, Copy)]
pub enum Keep<'a> {
    /// Every signal and the power balance (`gearsim simulate`, the reports).
    Everything,
    /// Only what post-processing with each of `features` reads (see [`needed_signals`]) and
    /// the signals named in `extra`; no power balance. A sweep's case: a 5 s case at 100 kHz
    /// holds 4 MB per signal, and the ledger is about 8 % of a steady step.
    ForFeatures {
        /// The feature settings the simulation serves (a sweep's post-processing variants).
        features: &'a [&'a FeatureSettings],
        /// Signals kept besides (a sweep's waveforms).
        extra: &'a [String],
    },
}

impl Keep<'_> {
    /// The recording of `model` this asks for.
    pub fn recording(&self, model: &Model) -> solver::Recording {
        match *self {
            Keep::Everything => solver::Recording::everything(model),
            Keep::ForFeatures { features, extra } => {
                let mut keep = vec![false; model.signals.len()];
                for settings in features {
                    for i in needed_signals(model, settings, extra) {
                        keep[i] = true;
                    }
                }
                let signals = (0..keep.len()).filter(|&i| keep[i]).collect();
                solver::Recording { signals, power_balance: false }
            }
        }
    }
}

/// The solver signals post-processing with `features` reads, in model order: those the
/// sensor records ([`recorded_signals`], with `extra`) and, when the TSA takes its angle
/// reference from the simulation, every gear's hub angle.
pub fn needed_signals(model: &Model, features: &FeatureSettings, extra: &[String]) -> Vec<usize> {
    let mut which = recorded_signals(model, features, extra);
    if uses_hub_angles(model, features.tsa_reference) {
        for g in &model.gears {
            if let Some(i) = model.signal_index(&format!("{}_phi", g.name)) {
                which.push(i);
            }
        }
        which.sort_unstable();
        which.dedup();
    }
    which
}

/// Whether the TSA `reference` of `model` is the simulated hub angle read by an ideal
/// encoder (else the recorded tachometers and encoders).
pub fn uses_hub_angles(model: &Model, reference: TsaReference) -> bool {
    match reference {
        TsaReference::Angle => true,
        TsaReference::Auto => model.tachos.is_empty() && model.encoders.is_empty(),
        TsaReference::Tacho => false,
    }
}

/// An observer that keeps every sample and asks `cancel` whether to stop.
struct Collect<'a> {
    buf: SignalBuffer,
    cancel: &'a dyn Fn() -> bool,
}

impl Observer for Collect<'_> {
    fn start(&mut self, signals: &[SignalSpec], samples: usize) {
        self.buf.start(signals, samples);
    }
    fn sample(&mut self, t_s: f64, values: &[f64]) {
        self.buf.sample(t_s, values);
    }
    fn cancelled(&self) -> bool {
        (self.cancel)()
    }
}

/// Simulates one case. `cancel` is polled at every output sample (time limits, Ctrl-C).
/// Every signal is recorded.
pub fn simulate_case(cfg: &ModelConfig, cancel: &dyn Fn() -> bool) -> Result<Simulated, CaseError> {
    simulate_case_into(cfg, cancel, SignalBuffer::default(), Keep::Everything)
}

/// [`simulate_case`] recording what `keep` asks for, into `signals`, the buffer of an
/// earlier case, whose allocations it reuses: a 5 s case at 100 kHz holds 84 MB of samples
/// (every signal), and a fresh buffer has every page faulted in and zeroed by the kernel again
/// (about 5 % of the case's time).
pub fn simulate_case_into(
    cfg: &ModelConfig,
    cancel: &dyn Fn() -> bool,
    signals: SignalBuffer,
    keep: Keep<'_>,
) -> Result<Simulated, CaseError> {
    let (model, warnings) = crate::validate(cfg)?;
    simulate_model_into(model, warnings, cancel, signals, keep)
}

/// [`simulate_case_into`] for a model already validated (by [`crate::validate`], whose
/// `warnings` it carries on): a caller that checked the model before running (a sweep's case
/// plan) does not build it twice.
pub fn simulate_model_into(
    model: Model,
    mut warnings: Vec<Warning>,
    cancel: &dyn Fn() -> bool,
    signals: SignalBuffer,
    keep: Keep<'_>,
) -> Result<Simulated, CaseError> {
    let mut obs = Collect { buf: signals, cancel };
    let stats = solver::simulate_recording(&model, &mut obs, &keep.recording(&model))?;
    warnings.extend(stats.warnings.iter().cloned());
    Ok(Simulated { model, warnings, signals: obs.buf, stats })
}

/// Runs one case with a caller's (reused) post-processor: simulation, sensor record (with the
/// signals named in `extra` besides the featurised ones), features; `seed` seeds the noise.
pub fn run_case_with(
    cfg: &ModelConfig,
    post: &mut PostProcessor,
    seed: u64,
    extra: &[String],
    cancel: &dyn Fn() -> bool,
) -> Result<CaseOutput, CaseError> {
    let sim = simulate_case(cfg, cancel)?;
    let (record, features) = post.process(&sim, seed, extra)?;
    let Simulated { model, warnings, signals, stats } = sim;
    Ok(CaseOutput { model, warnings, signals, record, stats, features })
}

/// Runs one case with the default sensor chain (the solver output as it is) and the given
/// feature settings.
pub fn run_case(
    cfg: &ModelConfig,
    settings: &FeatureSettings,
    seed: u64,
    cancel: &dyn Fn() -> bool,
) -> Result<CaseOutput, CaseError> {
    let mut post = PostProcessor::new(SensorChain::default(), settings.clone())?;
    run_case_with(cfg, &mut post, seed, &[], cancel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets;

    #[test]
    fn features_follow_the_announced_columns() {
        let mut cfg = presets::paper();
        cfg.sim.t_end_s = 0.3;
        cfg.sim.steady_start_s = 0.1;
        cfg.sim.output_rate_hz = 20_000.0;
        let settings =
            FeatureSettings { signals: vec!["gear*_alpha".into()], ..Default::default() };
        let out = run_case(&cfg, &settings, 7, &|| false).unwrap();
        let extractor = FeatureExtractor::new(settings).unwrap();
        let cols = feature_columns(&out.model, &extractor);
        assert_eq!(cols.len(), out.features.len());
        let named = out.named_features(&extractor);
        let rms = named.iter().find(|f| f.name == "gear1_alpha__rms").unwrap();
        assert!(rms.value.is_finite() && rms.value > 0.0);
        // The key decides the columns: a defect elsewhere keeps it, another mesh count not.
        let key = feature_key(&out.model, &extractor);
        let mut other = cfg.clone();
        other.defects[0].tooth = 3;
        assert_eq!(feature_key(&Model::new(&other).unwrap().0, &extractor), key);
        other.meshes.pop();
        assert_ne!(feature_key(&Model::new(&other).unwrap().0, &extractor), key);
    }

    /// Recording only what the features read changes none of what is recorded: the kept
    /// columns and the features equal the full run's to the bit, with the hub angles kept for
    /// the paper's angle reference and the housing driven for the rig's accelerometers. The
    /// kept run has no ledger, so its lazy teeth keep no moments (the paper's teeth are lazy
    /// out of the zones; the rig's scattered teeth are all held).
    #[test]
    fn a_recording_for_the_features_gives_their_values_to_the_bit() {
        let (paper, rig) = (presets::paper(), presets::rig());
        let cases = [
            (paper, vec!["gear*_alpha", "mesh1_force"], "motor_omega", true),
            (rig, vec!["housing_accel_top"], "mesh2_te", false),
        ];
        for (mut cfg, signals, extra, angle_reference) in cases {
            cfg.sim.t_end_s = 0.25;
            cfg.sim.steady_start_s = 0.1;
            cfg.sim.output_rate_hz = 20_000.0;
            let settings = FeatureSettings {
                signals: signals.iter().map(|s| s.to_string()).collect(),
                ..Default::default()
            };
            let extra = [extra.to_string()];
            let full = simulate_case(&cfg, &|| false).unwrap();
            let keep = Keep::ForFeatures { features: &[&settings], extra: &extra };
            let kept = simulate_case_into(&cfg, &|| false, SignalBuffer::default(), keep).unwrap();
            let model = &full.model;
            let expected: Vec<&str> = (model.signals.iter().map(|s| s.name.as_str()))
                .filter(|n| {
                    settings.selects(n)
                        || n.starts_with("tacho_")
                        || *n == extra[0]
                        || (angle_reference && n.ends_with("_phi"))
                })
                .collect();
            let names: Vec<&str> = kept.signals.signals.iter().map(|s| s.name.as_str()).collect();
            assert_eq!(names, expected);
            assert!(names.len() < model.signals.len(), "{names:?}");
            assert!(full.stats.power.is_some() && kept.stats.power.is_none());
            let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            for name in names {
                let (a, b) = (full.signals.get(name).unwrap(), kept.signals.get(name).unwrap());
                assert_eq!(bits(a), bits(b), "{name}");
            }
            assert_eq!(full.signals.t_s, kept.signals.t_s);
            let mut post = PostProcessor::new(SensorChain::default(), settings.clone()).unwrap();
            let (_, from_full) = post.process(&full, 3, &extra).unwrap();
            let (record, from_kept) = post.process(&kept, 3, &extra).unwrap();
            assert_eq!(bits(&from_full), bits(&from_kept));
            assert!(record.get(&extra[0]).is_some());
            // Settings that read a signal the simulation did not keep fail and name it.
            let other = FeatureSettings { signals: vec!["motor_torque".into()], ..settings };
            let mut post = PostProcessor::new(SensorChain::default(), other).unwrap();
            let err = post.process(&kept, 3, &[]).unwrap_err();
            assert_eq!(err, FeatureError::NotRecorded { name: "motor_torque".into() });
        }
    }

    /// A chain that records the solver output unchanged lends the simulation's columns: the
    /// record and the features equal those of the copying path to the bit. (The copying chain
    /// is not the identity only by a zero noise, which adds nothing.)
    #[test]
    fn an_unchanged_record_lends_the_columns_and_gives_the_bits_of_a_copy() {
        let mut cfg = presets::paper();
        cfg.sim.t_end_s = 0.25;
        cfg.sim.steady_start_s = 0.1;
        cfg.sim.output_rate_hz = 20_000.0;
        let settings = FeatureSettings {
            signals: vec!["gear*_alpha".into(), "mesh1_force".into()],
            ..Default::default()
        };
        let sim = simulate_case(&cfg, &|| false).unwrap();
        let extra = ["motor_omega".to_string()];
        let copying = SensorChain {
            channels: vec![crate::acquisition::ChannelSettings {
                signals: "*".into(),
                noise_rms: Some(0.0),
                range: None,
            }],
            ..Default::default()
        };
        assert!(SensorChain::default().is_identity() && !copying.is_identity());
        let mut lend = PostProcessor::new(SensorChain::default(), settings.clone()).unwrap();
        let mut copy = PostProcessor::new(copying, settings).unwrap();
        let (lent, lent_features) =
            lend.process_into(&sim, 3, &extra, SignalBuffer::default()).unwrap();
        let (copied, copied_features) =
            copy.process_into(&sim, 3, &extra, SignalBuffer::default()).unwrap();
        assert!(lent.borrowed.is_some() && copied.borrowed.is_none());
        let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&lent_features), bits(&copied_features));
        let (a, b) = (lent.view(), copied.view());
        assert_eq!((a.signals, a.t_s), (b.signals, b.t_s));
        assert_eq!(a.columns.len(), b.columns.len());
        for (x, y) in a.columns.iter().zip(&b.columns) {
            assert_eq!(bits(x), bits(y));
        }
        let own = lent.into_buffer();
        assert_eq!(own.columns, copied.into_buffer().columns);
        assert!(own.get("motor_omega").is_some() && own.get("tacho_gear1").is_none());
    }

    #[test]
    fn cancel_stops_the_run() {
        let mut cfg = presets::paper();
        cfg.sim.t_end_s = 0.2;
        cfg.sim.steady_start_s = 0.1;
        let err = run_case(&cfg, &FeatureSettings::default(), 0, &|| true).unwrap_err();
        assert!(matches!(err, CaseError::Sim(SimError::Cancelled { .. })), "{err:?}");
    }
}
