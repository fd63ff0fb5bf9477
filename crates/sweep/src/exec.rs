//! Running one case: the only place the sweep touches the solver and the feature extractor.
//!
//! A case is a simulation ([`simulate`]) and its post-processing ([`process`]: the sensor
//! record, the features over its steady window `t >= sim.steady_start_s`, and the optional
//! waveform window cut from the same record), with a per-worker
//! [`gearsim_core::case::PostProcessor`] that keeps its filters, FFT plans and buffers from
//! case to case (a worker's [`Scratch`], held by `WorkerScratch` for the whole run). One
//! simulation can serve several post-processings (cases that differ only in `[sensor]` or
//! `[features]` values, or in their noise seed).

use gearsim_core::acquisition::SensorChain;
use gearsim_core::case::{
    CaseError, Keep, PostProcessor, Simulated, simulate_case_into, simulate_model_into,
};
use gearsim_core::features::{FeatureError, FeatureExtractor, FeatureSettings};
use gearsim_core::model::Model;
use gearsim_core::signals::{SignalBuffer, SignalView, glob_match};
use gearsim_core::{ModelConfig, SimError};

/// The spec's `[features]` table: `gearsim_core`'s feature settings (see `docs/features.md`).
pub type FeatureConfig = FeatureSettings;

/// Indices into [`Model::signals`] of the signals `patterns` select, in the model's order.
pub fn select_signals(model: &Model, patterns: &[String]) -> Vec<usize> {
    (0..model.signals.len())
        .filter(|&i| patterns.iter().any(|p| glob_match(p, &model.signals[i].name)))
        .collect()
}

/// The prefix of quality columns: bookkeeping of the feature computation (how many
/// revolutions a time-synchronous average covered), kept apart from the features so a model
/// trained on `*__*` columns does not learn it (it leaks the load and the run length).
pub const QUALITY_PREFIX: &str = "quality__";

/// The dataset column of a core feature column (`<signal>__<feature>`): the name itself, or
/// `quality__<signal>__<feature>` for the core's bookkeeping features
/// ([`gearsim_core::features::is_bookkeeping`]).
pub fn dataset_column(name: &str) -> String {
    match name.rsplit_once("__") {
        Some((_, f)) if gearsim_core::features::is_bookkeeping(f) => {
            format!("{QUALITY_PREFIX}{name}")
        }
        _ => name.to_string(),
    }
}

/// Whether a dataset column is a quality column.
pub fn is_quality_column(name: &str) -> bool {
    name.starts_with(QUALITY_PREFIX)
}

fn dataset_columns(cols: Vec<(String, String)>) -> Vec<(String, String)> {
    cols.into_iter().map(|(n, u)| (dataset_column(&n), u)).collect()
}

/// The feature columns `(name, unit)` of the dataset a model gives with `features`, known
/// before running (quality columns renamed, [`dataset_column`]; values keep the core's order).
pub fn feature_columns(
    model: &Model,
    features: &FeatureConfig,
) -> Result<Vec<(String, String)>, FeatureError> {
    let extractor = FeatureExtractor::new(features.clone())?;
    Ok(dataset_columns(gearsim_core::case::feature_columns(model, &extractor)))
}

/// Where the waveform window of a case sits in its sensor record.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveformWindow {
    /// Signal names to keep, in order.
    pub signals: Vec<String>,
    /// Start of the window \[s\].
    pub start_s: f64,
    /// Samples kept per signal.
    pub count: usize,
    /// Sample rate \[Hz\]: the sensor record's.
    pub rate_hz: f64,
}

/// How a case ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Ran to the end: features in column order and waveforms in signal order.
    Ok {
        /// Feature values.
        features: Vec<f64>,
        /// Waveform samples (empty when none were requested).
        waveforms: Vec<Vec<f32>>,
    },
    /// The solver stopped on a non-finite or unphysical state: when and where.
    Diverged {
        /// Simulated time of the divergence \[s\].
        time_s: f64,
        /// Time step at which it was seen.
        step: u64,
        /// Which degree of freedom (`gear1 tooth 3`, `mesh1 pair 12 (Drive flank)`).
        location: String,
        /// The whole message.
        message: String,
    },
    /// The motor stalled: the load exceeds its breakdown torque (a physical outcome of the
    /// case, not an error of the tool).
    Stalled {
        /// The whole message (time and slip).
        message: String,
    },
    /// Any other error (invalid case config, feature error).
    Failed(String),
    /// `cancel` returned true (time limit or interruption).
    Cancelled,
}

/// What a worker reuses from case to case: the post-processor (filters, FFT plans,
/// buffers), built on first use, and the sample buffers of the last case (its signals and its
/// sensor record: reused, their pages are not faulted in again: about 5 % of a 5 s case at
/// 100 kHz).
#[derive(Debug, Default)]
pub struct Scratch {
    post: Option<PostProcessor>,
    spare: Vec<SignalBuffer>,
}

/// Sample buffers a worker keeps between cases: a simulation's and its sensor record's.
const SPARE_BUFFERS: usize = 2;

/// One [`Scratch`] per worker of a rayon pool, kept for the whole run. (rayon's
/// `for_each_init` and `map_init` build one per rayon job instead: one per run of consecutive
/// items, or one per item once each item is its own job.)
pub(crate) struct WorkerScratch(Vec<std::sync::Mutex<Scratch>>);

impl WorkerScratch {
    /// Scratch for the workers of `pool`.
    pub(crate) fn for_pool(pool: &rayon::ThreadPool) -> Self {
        Self((0..pool.current_num_threads()).map(|_| Default::default()).collect())
    }

    /// Runs `f` with the calling worker's scratch. A worker's own scratch is free unless this
    /// worker took the item while waiting inside another one (nested rayon work): `f` then
    /// gets a fresh one, as it does off the pool.
    pub(crate) fn with<R>(&self, f: impl FnOnce(&mut Scratch) -> R) -> R {
        let mine = rayon::current_thread_index().and_then(|i| self.0.get(i));
        match mine.and_then(|m| m.try_lock().ok()) {
            Some(mut own) => f(&mut own),
            None => f(&mut Scratch::default()),
        }
    }
}

/// How one case is post-processed: its sensor chain, its feature settings, its noise seed.
#[derive(Debug, Clone, Copy)]
pub struct Post<'a> {
    /// The sensor chain.
    pub sensor: &'a SensorChain,
    /// The feature settings.
    pub features: &'a FeatureConfig,
    /// The case seed (it seeds the sensor noise).
    pub seed: u64,
}

/// Simulates a case into a buffer of `scratch`'s; an `Err` is the case's outcome (diverged,
/// stalled, failed, cancelled). Hand the signals back with [`Scratch::recycle`] when done.
pub fn simulate(
    cfg: &ModelConfig,
    keep: Keep<'_>,
    cancel: &dyn Fn() -> bool,
    scratch: &mut Scratch,
) -> Result<Simulated, Outcome> {
    let buffer = scratch.spare.pop().unwrap_or_default();
    simulate_case_into(cfg, cancel, buffer, keep).map_err(outcome_of)
}

/// [`simulate`] for a model the caller validated (a case plan's, `gearsim_core::validate`
/// with its `warnings`): it is not built again.
pub fn simulate_model(
    model: Model,
    warnings: Vec<gearsim_core::model::Warning>,
    keep: Keep<'_>,
    cancel: &dyn Fn() -> bool,
    scratch: &mut Scratch,
) -> Result<Simulated, Outcome> {
    let buffer = scratch.spare.pop().unwrap_or_default();
    simulate_model_into(model, warnings, cancel, buffer, keep).map_err(outcome_of)
}

/// The outcome of a case whose simulation failed.
fn outcome_of(e: CaseError) -> Outcome {
    match e {
        CaseError::Sim(SimError::Cancelled { .. }) => Outcome::Cancelled,
        CaseError::Sim(e @ SimError::Diverged { .. }) => {
            let (time_s, step, location) = e.place().expect("a divergence has a place");
            let location = location.to_string();
            Outcome::Diverged { time_s, step, location, message: e.to_string() }
        }
        CaseError::Sim(e @ SimError::Stalled { .. }) => Outcome::Stalled { message: e.to_string() },
        CaseError::Config(e) => Outcome::Failed(format!("invalid case config: {e}")),
        e => Outcome::Failed(e.to_string()),
    }
}

impl Scratch {
    /// Keeps a finished case's sample buffer for the next case.
    pub fn recycle(&mut self, buffer: SignalBuffer) {
        if self.spare.len() < SPARE_BUFFERS {
            self.spare.push(buffer);
        }
    }

    /// The post-processor for `post`'s settings (rebuilt when they changed).
    pub fn processor(&mut self, post: Post<'_>) -> Result<&mut PostProcessor, Outcome> {
        let stale = self.post.as_ref().is_none_or(|p| {
            p.extractor.settings() != post.features || p.front_end.chain() != post.sensor
        });
        if stale {
            let p = PostProcessor::new(post.sensor.clone(), post.features.clone())
                .map_err(|e| Outcome::Failed(format!("sensor or feature settings: {e}")))?;
            self.post = Some(p);
        }
        Ok(self.post.as_mut().expect("built above"))
    }
}

/// Post-processes a simulated case: its sensor record, features and waveforms. The feature
/// values come in the columns of the case's facts (`crate::plan`), which the caller checked
/// against the dataset's.
pub fn process(
    sim: &Simulated,
    post: Post<'_>,
    window: Option<&WaveformWindow>,
    scratch: &mut Scratch,
) -> Outcome {
    let buffer = scratch.spare.pop().unwrap_or_default();
    let processor = match scratch.processor(post) {
        Ok(p) => p,
        Err(outcome) => return outcome,
    };
    let extra = window_signals(window);
    let (record, features) = match processor.process_into(sim, post.seed, extra, buffer) {
        Ok(r) => r,
        Err(e) => return Outcome::Failed(format!("features: {e}")),
    };
    let outcome = cut_waveforms(&record.view(), window, features);
    scratch.recycle(record.into_spare());
    outcome
}

/// The case's outcome: its `features` and the waveform `window` cut from its `record`.
fn cut_waveforms(
    record: &SignalView<'_>,
    window: Option<&WaveformWindow>,
    features: Vec<f64>,
) -> Outcome {
    let mut waveforms = Vec::new();
    if let Some(w) = window {
        let start = record.index_at(w.start_s);
        if start + w.count > record.t_s.len() {
            return Outcome::Failed(format!(
                "the waveform window ({} samples from {} s) runs past the end of this case's sensor record ({} samples)",
                w.count,
                w.start_s,
                record.t_s.len()
            ));
        }
        for name in &w.signals {
            let Some(col) = record.get(name) else {
                return Outcome::Failed(format!(
                    "waveform signal `{name}` does not exist in this case"
                ));
            };
            waveforms.push(col[start..start + w.count].iter().map(|&v| v as f32).collect());
        }
    }
    Outcome::Ok { features, waveforms }
}

/// The signals of a waveform window (none without one), recorded besides the featurised ones.
fn window_signals(window: Option<&WaveformWindow>) -> &[String] {
    window.map_or(&[][..], |w| w.signals.as_slice())
}

/// What a simulation post-processed with each of `features` and cut into `window` records.
pub fn keep<'a>(features: &'a [&'a FeatureConfig], window: Option<&'a WaveformWindow>) -> Keep<'a> {
    Keep::ForFeatures { features, extra: window_signals(window) }
}

/// Runs one case: [`simulate`], then [`process`].
pub fn execute(
    cfg: &ModelConfig,
    post: Post<'_>,
    window: Option<&WaveformWindow>,
    cancel: &dyn Fn() -> bool,
    scratch: &mut Scratch,
) -> Outcome {
    match simulate(cfg, keep(&[post.features], window), cancel, scratch) {
        Ok(sim) => {
            let outcome = process(&sim, post, window, scratch);
            scratch.recycle(sim.signals);
            outcome
        }
        Err(outcome) => outcome,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_case_gives_the_announced_columns() {
        let cfg = gearsim_core::presets::paper()
            .with_overrides(&[
                "sim.t_end_s=0.05",
                "sim.steady_start_s=0.02",
                "sim.output_rate_hz=20000",
            ])
            .unwrap();
        let (model, _) = Model::new(&cfg).unwrap();
        let f = FeatureConfig::default();
        let cols = feature_columns(&model, &f).unwrap();
        assert_eq!(cols[0].0, "motor_torque__mean");
        let w = WaveformWindow {
            signals: vec!["motor_omega".into()],
            start_s: 0.01,
            count: 10,
            rate_hz: 20000.0,
        };
        let mut scratch = Scratch::default();
        let sensor = SensorChain::default();
        let post = Post { sensor: &sensor, features: &f, seed: 1 };
        match execute(&cfg, post, Some(&w), &|| false, &mut scratch) {
            Outcome::Ok { features, waveforms } => {
                assert_eq!(features.len(), cols.len());
                assert_eq!(waveforms.len(), 1);
                assert_eq!(waveforms[0].len(), 10);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(execute(&cfg, post, None, &|| true, &mut scratch), Outcome::Cancelled);
    }

    /// A worker's reused buffers change nothing: cases of different lengths, rates and
    /// sensor chains run through one scratch give the outcomes they give on fresh ones, to
    /// the bit.
    #[test]
    fn reused_buffers_give_the_fresh_outcomes() {
        let case = |t_end: &str, rate: &str, defect: &str| {
            gearsim_core::presets::paper()
                .with_overrides(&[
                    &format!("sim.t_end_s={t_end}"),
                    "sim.steady_start_s=0.02",
                    &format!("sim.output_rate_hz={rate}"),
                    &format!("defects.0.size={defect}"),
                ])
                .unwrap()
        };
        let cases = [
            case("0.06", "20000", "0.8"),
            case("0.04", "50000", "0.2"),
            case("0.05", "20000", "0.5"),
        ];
        let f = FeatureConfig::default();
        let decimated = SensorChain { rate_hz: Some(10_000.0), ..SensorChain::default() };
        let sensors = [SensorChain::default(), decimated];
        let mut shared = Scratch::default();
        for (i, cfg) in cases.iter().enumerate() {
            let w = WaveformWindow {
                signals: vec!["mesh1_force".into()],
                start_s: 0.03,
                count: 50,
                rate_hz: 10_000.0,
            };
            let post = Post { sensor: &sensors[i % 2], features: &f, seed: 7 };
            let fresh = execute(cfg, post, Some(&w), &|| false, &mut Scratch::default());
            let reused = execute(cfg, post, Some(&w), &|| false, &mut shared);
            let bits = |o: &Outcome| match o {
                Outcome::Ok { features, waveforms } => (
                    features.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    waveforms.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>(),
                ),
                other => panic!("case {i}: {other:?}"),
            };
            assert_eq!(bits(&fresh), bits(&reused), "case {i}");
        }
        assert_eq!(shared.spare.len(), SPARE_BUFFERS);
    }

    /// A case's simulation keeps only the signals its features and waveforms read, and its
    /// outcome is, to the bit, the one a simulation of every signal gives.
    #[test]
    fn the_kept_signals_give_the_outcome_of_every_signal() {
        let cfg = gearsim_core::presets::paper()
            .with_overrides(&["sim.t_end_s=0.06", "sim.steady_start_s=0.02"])
            .unwrap();
        let f = FeatureConfig { signals: vec!["gear*_alpha".into()], ..Default::default() };
        let (model, _) = Model::new(&cfg).unwrap();
        let w = WaveformWindow {
            signals: vec!["mesh1_force".into()],
            start_s: 0.03,
            count: 50,
            rate_hz: 100_000.0,
        };
        let sensor = SensorChain::default();
        let post = Post { sensor: &sensor, features: &f, seed: 7 };
        let mut scratch = Scratch::default();
        let keep = Keep::ForFeatures { features: &[&f], extra: &w.signals };
        let kept = simulate(&cfg, keep, &|| false, &mut scratch).unwrap();
        // The four hub accelerations, the four hub angles (the TSA's reference) and the
        // waveform's mesh force.
        assert_eq!(kept.signals.signals.len(), 9, "{:?}", kept.signals.signals);
        let full = simulate(&cfg, Keep::Everything, &|| false, &mut Scratch::default()).unwrap();
        assert_eq!(full.signals.signals.len(), model.signals.len());
        let bits = |o: Outcome| match o {
            Outcome::Ok { features, waveforms } => (
                features.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                waveforms.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>(),
            ),
            other => panic!("{other:?}"),
        };
        let from_kept = bits(process(&kept, post, Some(&w), &mut scratch));
        let from_full = bits(process(&full, post, Some(&w), &mut Scratch::default()));
        assert_eq!(from_kept, from_full);
        assert_eq!(from_kept.1.len(), 50);
    }

    #[test]
    fn each_worker_keeps_its_own_scratch_and_nested_work_gets_a_fresh_one() {
        use rayon::prelude::*;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let workers = WorkerScratch::for_pool(&pool);
        let address = |s: &mut Scratch| std::ptr::from_mut(s) as usize;
        let seen: Vec<usize> = pool.install(|| {
            (0..64).into_par_iter().with_max_len(1).map(|_| workers.with(address)).collect()
        });
        // Every item ran on one of the two workers' own scratches.
        let mine: Vec<usize> = workers.0.iter().map(|m| address(&mut m.lock().unwrap())).collect();
        assert!(seen.iter().all(|a| mine.contains(a)), "{seen:?} not in {mine:?}");
        // An item that runs while its worker's scratch is held (nested work) gets another, and
        // so does a call off the pool.
        let (outer, inner) = pool.install(|| workers.with(|s| (address(s), workers.with(address))));
        assert!(mine.contains(&outer) && !mine.contains(&inner) && inner != outer);
        assert!(!mine.contains(&workers.with(address)));
    }
}
