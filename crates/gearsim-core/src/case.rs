//! One case end to end, in memory: config -> validated model -> signals -> features over the
//! steady-state window. The unit of work of `gearsim simulate`, the paper reproduction and every
//! sweep worker, so they all compute features the same way.

use thiserror::Error;

use crate::config::ModelConfig;
use crate::error::{ConfigError, SimError};
use crate::features::{
    CaseSignals, Feature, FeatureError, FeatureExtractor, FeatureSettings, MeshRef, SignalRef,
    TachoRef,
};
use crate::model::{Model, SignalSpec, Warning, mesh_name};
use crate::signals::{Observer, SignalBuffer};
use crate::solver::{self, RunStats};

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
    /// Validation warnings.
    pub warnings: Vec<Warning>,
    /// Every signal, every sample from t = 0.
    pub signals: SignalBuffer,
    /// Solver counters.
    pub stats: RunStats,
    /// Features over the steady-state window, in [`feature_columns`] order.
    pub features: Vec<Feature>,
}

fn mesh_refs(model: &Model, buf: Option<(&SignalBuffer, usize)>) -> Vec<MeshRef> {
    let shaft_hz = |g: usize| -> f64 {
        buf.and_then(|(b, from)| {
            b.get(&format!("{}_omega", model.gears[g].name)).map(|w| (b, from, w))
        })
        .map_or(f64::NAN, |(_, from, w)| {
            let w = &w[from..];
            w.iter().sum::<f64>() / w.len() as f64 / (2.0 * std::f64::consts::PI)
        })
    };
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
        })
        .collect()
}

/// The `(name, unit)` of every feature column of this model, in order: known before running.
pub fn feature_columns(model: &Model, extractor: &FeatureExtractor) -> Vec<(String, String)> {
    let su: Vec<(&str, &str)> = model.signals.iter().map(|s| (s.name.as_str(), s.unit)).collect();
    extractor.feature_names(&su, &mesh_refs(model, None))
}

/// Features of a finished run over `[steady_start_s, end]`.
pub fn case_features(
    model: &Model,
    signals: &SignalBuffer,
    extractor: &mut FeatureExtractor,
    seed: u64,
) -> Result<Vec<Feature>, FeatureError> {
    let from = signals.index_at(model.config.sim.steady_start_s);
    let refs: Vec<SignalRef> = signals
        .signals
        .iter()
        .zip(&signals.columns)
        .map(|(s, c)| SignalRef { name: &s.name, unit: s.unit, samples: &c[from..] })
        .collect();
    let angle_names: Vec<String> = model.gears.iter().map(|g| format!("{}_phi", g.name)).collect();
    let tachos: Vec<TachoRef> = model
        .gears
        .iter()
        .zip(&angle_names)
        .filter_map(|(g, a)| {
            signals.get(a).map(|angle| TachoRef {
                name: &g.name,
                angle_rad: &angle[from..],
                teeth: g.teeth() as u32,
            })
        })
        .collect();
    let meshes = mesh_refs(model, Some((signals, from)));
    let case = CaseSignals {
        sample_rate_hz: 1.0 / model.sample_interval_s(),
        signals: &refs,
        meshes: &meshes,
        tachos: &tachos,
        seed,
    };
    extractor.extract(&case)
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

/// Runs one case with a caller's (reused) feature extractor. `cancel` is polled at every
/// output sample (time limits, Ctrl-C); `seed` seeds the sensor noise.
pub fn run_case_with(
    cfg: &ModelConfig,
    extractor: &mut FeatureExtractor,
    seed: u64,
    cancel: &dyn Fn() -> bool,
) -> Result<CaseOutput, CaseError> {
    let (model, warnings) = crate::validate(cfg)?;
    let mut obs = Collect { buf: SignalBuffer::default(), cancel };
    let stats = solver::simulate(&model, &mut obs)?;
    let signals = obs.buf;
    let features = case_features(&model, &signals, extractor, seed)?;
    Ok(CaseOutput { model, warnings, signals, stats, features })
}

/// Runs one case with the given feature settings.
pub fn run_case(
    cfg: &ModelConfig,
    settings: &FeatureSettings,
    seed: u64,
    cancel: &dyn Fn() -> bool,
) -> Result<CaseOutput, CaseError> {
    let mut extractor = FeatureExtractor::new(settings.clone())?;
    run_case_with(cfg, &mut extractor, seed, cancel)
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
        let settings = FeatureSettings::default();
        let out = run_case(&cfg, &settings, 7, &|| false).unwrap();
        let cols = feature_columns(&out.model, &FeatureExtractor::new(settings).unwrap());
        assert_eq!(cols.len(), out.features.len());
        for ((n, u), f) in cols.iter().zip(&out.features) {
            assert_eq!((n, u), (&f.name, &f.unit));
        }
        let rms = out.features.iter().find(|f| f.name == "gear1_alpha__rms").unwrap();
        assert!(rms.value.is_finite() && rms.value > 0.0);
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
