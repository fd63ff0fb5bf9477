//! The planner: the one place where a case index becomes a resolved case. Every consumer (the
//! runner's grouping and execution, validation, the dry run and its memory estimate,
//! `gearsim features`, `merge`, `reproduce`, the report) asks for a [`CasePlan`]; nothing else
//! turns axis values into settings.
//!
//! Two levels, because building a model costs far more than hashing a config:
//! * [`Sweep::case_plan`]: the axis values applied to the base config, the sensor chain and the
//!   feature settings, typed; the case id, the simulation id, the fault labels. Cheap: what
//!   grouping cases by simulation, merging and listing need.
//! * [`CasePlan::build`] (or [`CasePlan::facts`] on a model the caller already built for
//!   a case of the same simulation): the validated model and the [`CaseFacts`] its row depends
//!   on (record timing, feature key, waveform window, memory, warnings), computed once and
//!   checked against the [`DatasetSchema`].
//!
//! The dataset schema is the base case's facts (the spec without any axis value). Every case
//! must share them: an axis that would change a fact of the schema (the waveform rate or
//! length, the feature columns) is refused before anything is written, naming the axis, its
//! value and the fact ([`PlanError::Schema`]). A case that cannot be built is a
//! [`PlanError::Axis`] when one axis value is at fault, else [`PlanError::Case`].

use std::sync::{Arc, Mutex};

use gearsim_core::ModelConfig;
use gearsim_core::acquisition::{FrontEnd, SensorChain, Timing};
use gearsim_core::case::{FeatureKey, feature_key};
use gearsim_core::features::{FeatureError, FeatureExtractor, FeatureSettings};
use gearsim_core::model::faults::FaultLabels;
use gearsim_core::model::{Model, Warning};
use serde::Deserialize;

use crate::design::CaseParams;
use crate::exec::feature_columns;
use crate::hash::{canonical_json, sha256_hex};
use crate::memory::{self, CaseMemory};
use crate::spec::axes::{apply, config_error_field, path_covers};
use crate::spec::{POST_KEYS, Sweep};

/// One case resolved from its index: its settings, typed, and its ids.
#[derive(Debug, Clone)]
pub struct CasePlan {
    /// Index, axis values, seed, repeat.
    pub params: CaseParams,
    /// Case id ([`Sweep::case_plan`] says what it hashes).
    pub id: String,
    /// Simulation id: the physical config only; cases that share it share one simulation.
    pub sim_id: String,
    /// The model config: the base with the case's axis values.
    pub config: ModelConfig,
    /// The sensor chain: the spec's `[sensor]` with the case's `sensor.*` axes.
    pub sensor: SensorChain,
    /// The feature settings: the spec's `[features]` with the case's `features.*` axes.
    pub features: FeatureSettings,
    /// The fault labels of the row (`healthy`, `fault_kind`, ...).
    pub labels: FaultLabels,
}

/// Where a case's sensor record samples fall: the chain's timing on the solver's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordFacts {
    /// Record sample j sits at solver sample `offset + j step`; its rate and length.
    pub timing: Timing,
    /// The solver's output rate \[Hz\].
    pub fs_in_hz: f64,
}

/// What a case's validated model decides about its dataset row, computed once.
#[derive(Debug, Clone)]
pub struct CaseFacts {
    /// What decides the feature columns besides the settings.
    pub feature_key: FeatureKey,
    /// The sensor record.
    pub record: RecordFacts,
    /// The memory the case needs.
    pub memory: CaseMemory,
    /// The model's warnings (validation and time step).
    pub warnings: Vec<Warning>,
}

/// A case whose model is built and whose facts agree with the dataset schema.
#[derive(Debug)]
pub struct BuiltCase {
    /// The plan.
    pub plan: CasePlan,
    /// Its validated model.
    pub model: Model,
    /// Its facts.
    pub facts: CaseFacts,
}

/// A fact every row of a dataset shares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemaFact {
    /// The feature columns (names and units, in order).
    FeatureColumns,
    /// The sample rate of the stored waveforms.
    WaveformRate,
}

impl std::fmt::Display for SchemaFact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SchemaFact::FeatureColumns => "feature columns",
            SchemaFact::WaveformRate => "waveform rate",
        })
    }
}

/// An axis of a case, as errors name it.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisRef {
    /// Position among the spec's axes.
    pub index: usize,
    /// Axis name.
    pub name: String,
    /// The case's value, as written.
    pub value: String,
}

/// Why a case cannot be planned or built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// One axis value cannot be set, or makes the case invalid.
    #[error("`{}` = {}: {reason}", axis.name, axis.value)]
    Axis {
        /// The axis.
        axis: AxisRef,
        /// The config, sensor or feature path concerned.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The case is invalid and no single axis value is to blame.
    #[error("{reason}")]
    Case {
        /// What is wrong.
        reason: String,
    },
    /// The case would change a fact the whole dataset shares.
    #[error(
        "{} changes the {fact} of the dataset ({dataset}) to {case}: one dataset has one {fact}; {advice}",
        axis.as_ref().map_or("the case".to_string(), |a| format!("`{}` = {}", a.name, a.value)),
        advice = fact_advice(*fact)
    )]
    Schema {
        /// The axis whose value changes it, when one alone does.
        axis: Option<AxisRef>,
        /// Which fact.
        fact: SchemaFact,
        /// The dataset's (the base case's).
        dataset: String,
        /// This case's.
        case: String,
    },
}

fn fact_advice(fact: SchemaFact) -> &'static str {
    match fact {
        SchemaFact::WaveformRate => {
            "set `[sensor] rate_hz` and keep it fixed in a spec with `[waveforms]`, or run one spec per rate"
        }
        SchemaFact::FeatureColumns => {
            "keep the settings that name columns (signals, peaks, bands, orders, TSA) out of the axes, or run one spec per setting"
        }
    }
}

impl PlanError {
    /// The axis at fault, if one is.
    pub fn axis(&self) -> Option<&AxisRef> {
        match self {
            PlanError::Axis { axis, .. } => Some(axis),
            PlanError::Schema { axis, .. } => axis.as_ref(),
            PlanError::Case { .. } => None,
        }
    }
}

/// What every row of the dataset shares: the base case's facts, and the feature columns they
/// give. Built when the sweep is assembled.
#[derive(Debug, Clone)]
pub struct DatasetSchema {
    /// Feature columns `(name, unit)` of the dataset (quality columns renamed).
    pub feature_columns: Vec<(String, String)>,
    /// The base case's feature settings and key: a case with both equal has these columns.
    base_features: FeatureSettings,
    base_key: FeatureKey,
    /// Record rate of the stored waveforms \[Hz\] (`None` without `[waveforms]`).
    pub waveform_rate_hz: Option<f64>,
    /// Units of the waveform signals, in order.
    pub waveform_units: Vec<String>,
    /// Feature settings and keys already found to give `feature_columns`, shared by the
    /// threads that check cases.
    verified: Arc<Mutex<Vec<(FeatureSettings, FeatureKey)>>>,
}

impl DatasetSchema {
    /// The schema of a spec whose base model is `base`, with its feature settings and
    /// waveforms.
    pub(crate) fn new(
        base: &Model,
        features: &FeatureSettings,
        waveforms: Option<&crate::spec::WaveformSpec>,
    ) -> Result<DatasetSchema, FeatureError> {
        let extractor = FeatureExtractor::new(features.clone())?;
        let unit = |s: &String| {
            base.signal_index(s).map_or(String::new(), |i| base.signals[i].unit.into())
        };
        Ok(DatasetSchema {
            feature_columns: feature_columns(base, features)?,
            base_features: features.clone(),
            base_key: feature_key(base, &extractor),
            waveform_rate_hz: waveforms.map(|w| w.rate_hz),
            waveform_units: waveforms.map_or(Vec::new(), |w| w.signals.iter().map(unit).collect()),
            verified: Arc::default(),
        })
    }

    /// Whether a case with these feature settings and key has the dataset's feature columns;
    /// `Err` with the case's column count when it does not.
    fn check_features(
        &self,
        model: &Model,
        features: &FeatureSettings,
        key: &FeatureKey,
    ) -> Result<(), String> {
        if *features == self.base_features && *key == self.base_key {
            return Ok(());
        }
        let known = |v: &Vec<(FeatureSettings, FeatureKey)>| {
            v.iter().any(|(f, k)| f == features && k == key)
        };
        if known(&self.verified.lock().expect("not poisoned")) {
            return Ok(());
        }
        let cols = feature_columns(model, features).map_err(|e| e.to_string())?;
        if cols != self.feature_columns {
            return Err(describe_columns(&cols, &self.feature_columns));
        }
        self.verified.lock().expect("not poisoned").push((features.clone(), key.clone()));
        Ok(())
    }
}

/// `N columns` and the first of `cols` that `other` lacks (or the reverse), for messages.
fn describe_columns(cols: &[(String, String)], other: &[(String, String)]) -> String {
    let first_missing = |a: &[(String, String)], b: &[(String, String)]| {
        a.iter().find(|c| !b.contains(c)).map(|c| c.0.clone())
    };
    match (first_missing(cols, other), first_missing(other, cols)) {
        (Some(extra), _) => {
            format!("{} columns (`{extra}` is not a column of the dataset)", cols.len())
        }
        (None, Some(lost)) => format!("{} columns (without `{lost}`)", cols.len()),
        (None, None) => format!("{} columns in another order", cols.len()),
    }
}

/// Takes the post-processing settings (`sensor`, `features`) out of an axis-root JSON, leaving
/// the model config.
fn split_post(json: &mut serde_json::Value) -> (serde_json::Value, serde_json::Value) {
    let m = json.as_object_mut().expect("the axis root is an object");
    let [s, f] = POST_KEYS.map(|k| m.remove(k).unwrap_or(serde_json::Value::Null));
    (s, f)
}

/// A dotted path from a `serde_path_to_error` path (`meshes[0].gap_m` -> `meshes.0.gap_m`).
fn dotted(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        let s = match seg {
            Segment::Seq { index } => index.to_string(),
            Segment::Map { key } => key.clone(),
            Segment::Enum { variant } => variant.clone(),
            Segment::Unknown => continue,
        };
        if !out.is_empty() {
            out.push('.');
        }
        out.push_str(&s);
    }
    out
}

/// Deserialises `json` (the part of the axis root under `root`, `""` for the model), giving
/// the dotted path of the field that fails.
fn typed<T: for<'de> Deserialize<'de>>(
    json: serde_json::Value,
    root: &str,
) -> Result<T, (String, String)> {
    serde_path_to_error::deserialize(json).map_err(|e| {
        let inner = dotted(e.path());
        let path = match (root.is_empty(), inner.is_empty()) {
            (true, _) => inner,
            (false, true) => root.to_string(),
            (false, false) => format!("{root}.{inner}"),
        };
        (path, e.into_inner().to_string())
    })
}

/// The dotted field a sensor or feature error names, under `root`.
fn feature_error_field(e: &FeatureError, root: &str) -> Option<String> {
    match e {
        FeatureError::OutOfRange { field, .. } if field.starts_with(&format!("{root}.")) => {
            Some(field.clone())
        }
        FeatureError::OutOfRange { field, .. } => Some(format!("{root}.{field}")),
        _ => None,
    }
}

impl Sweep {
    /// The axis of `params` whose paths cover `field`, if one does.
    fn axis_at(&self, params: &CaseParams, field: &str) -> Option<AxisRef> {
        self.spec.axes.iter().enumerate().find_map(|(k, a)| {
            let v = params.values[k].as_ref()?;
            a.paths.iter().any(|p| path_covers(p, field)).then(|| AxisRef {
                index: k,
                name: a.name.clone(),
                value: v.to_string(),
            })
        })
    }

    /// The error of a failure at `field` (`None`: no field known): an axis error when an axis
    /// of the case sets that field, else a case error.
    fn fail_at(&self, params: &CaseParams, field: Option<&str>, reason: String) -> PlanError {
        match field.and_then(|f| self.axis_at(params, f).map(|a| (a, f))) {
            Some((axis, path)) => PlanError::Axis { axis, path: path.to_string(), reason },
            None => PlanError::Case { reason },
        }
    }

    /// Case `index`, planned.
    pub fn case_plan(&self, index: u64) -> Result<CasePlan, PlanError> {
        self.plan_params(self.plan.case(index))
    }

    /// The plan of a case with these parameters (the base case: no axis values).
    pub(crate) fn plan_params(&self, params: CaseParams) -> Result<CasePlan, PlanError> {
        let mut json = self.base_json.clone();
        for (k, (axis, v)) in self.spec.axes.iter().zip(&params.values).enumerate() {
            if let Some(v) = v {
                for path in &axis.paths {
                    apply(&mut json, std::slice::from_ref(path), &v.to_json()).map_err(
                        |reason| PlanError::Axis {
                            axis: AxisRef {
                                index: k,
                                name: axis.name.clone(),
                                value: v.to_string(),
                            },
                            path: path.clone(),
                            reason,
                        },
                    )?;
                }
            }
        }
        let (sensor, features) = split_post(&mut json);
        let fail = |(path, reason): (String, String)| {
            let field = (!path.is_empty()).then_some(path.as_str());
            self.fail_at(&params, field, reason)
        };
        let sensor: SensorChain = typed(sensor, POST_KEYS[0]).map_err(fail)?;
        sensor.validate().map_err(|e| {
            self.fail_at(&params, feature_error_field(&e, POST_KEYS[0]).as_deref(), e.to_string())
        })?;
        let features: FeatureSettings = typed(features, POST_KEYS[1]).map_err(fail)?;
        features.validate().map_err(|e| {
            let field = feature_error_field(&e, POST_KEYS[1]);
            self.fail_at(&params, field.as_deref(), format!("features: {e}"))
        })?;
        let config: ModelConfig = typed(json, "").map_err(fail)?;
        let id = self.case_id(&params, &config, &sensor, &features);
        let sim_id = self.sim_id(&config);
        let labels = FaultLabels::of(&config);
        Ok(CasePlan { params, id, sim_id, config, sensor, features, labels })
    }

    /// Case id: the first 16 hex digits of SHA-256 over the canonical JSON of
    /// `{config, features, model_version, seed}`, plus `sensor` when the chain is not the
    /// default (so that ids of specs without `[sensor]` stay as they were).
    fn case_id(
        &self,
        params: &CaseParams,
        config: &ModelConfig,
        sensor: &SensorChain,
        features: &FeatureSettings,
    ) -> String {
        let mut v = serde_json::json!({
            "config": serde_json::to_value(config).expect("config serialises"),
            "features": serde_json::to_value(features).expect("features serialise"),
            "model_version": self.spec.model_version,
            "seed": params.seed,
        });
        if *sensor != SensorChain::default() {
            v["sensor"] = serde_json::to_value(sensor).expect("sensor serialises");
        }
        sha256_hex(canonical_json(&v).as_bytes())[..16].to_string()
    }

    /// Simulation id: the first 16 hex digits of SHA-256 over the canonical JSON of
    /// `{config, model_version}`: the physical case only. Cases that differ in their sensor
    /// chain, features or noise seed share it.
    fn sim_id(&self, config: &ModelConfig) -> String {
        let v = serde_json::json!({
            "config": serde_json::to_value(config).expect("config serialises"),
            "model_version": self.spec.model_version,
        });
        sha256_hex(canonical_json(&v).as_bytes())[..16].to_string()
    }
}

impl CasePlan {
    /// The case's validated model and its warnings (validation and time step). Cases of one
    /// simulation (equal `sim_id`) have equal models: a caller builds it once for them.
    pub fn model(&self, sweep: &Sweep) -> Result<(Model, Vec<Warning>), PlanError> {
        let (model, warnings) = gearsim_core::validate(&self.config).map_err(|e| {
            sweep.fail_at(&self.params, config_error_field(&e), format!("invalid case config: {e}"))
        })?;
        // A defect that drifts against its own gear makes rows whose labels are wrong for
        // every gear-synchronous feature: in a dataset it is an error.
        if let Some(w) = warnings.iter().find(|w| w.code == "driven-defect-drift") {
            let reason = format!("`{}`: {} (an error in a sweep)", w.field, w.message);
            return Err(sweep.fail_at(&self.params, Some(&w.field), reason));
        }
        Ok((model, warnings))
    }

    /// The case's facts on `model` (its own, or that of a case of the same simulation) with
    /// the model's `warnings`, checked against `sweep`'s dataset schema.
    pub fn facts(
        &self,
        sweep: &Sweep,
        model: &Model,
        warnings: Vec<Warning>,
    ) -> Result<CaseFacts, PlanError> {
        let facts = self.facts_unchecked(sweep, model, warnings)?;
        sweep.check_facts(self, model, &facts)?;
        Ok(facts)
    }

    /// Builds the case's model (once) and its facts, checked against the dataset schema.
    pub fn build(self, sweep: &Sweep) -> Result<BuiltCase, PlanError> {
        let (model, warnings) = self.model(sweep)?;
        let facts = self.facts(sweep, &model, warnings)?;
        Ok(BuiltCase { plan: self, model, facts })
    }

    fn facts_unchecked(
        &self,
        sweep: &Sweep,
        model: &Model,
        warnings: Vec<Warning>,
    ) -> Result<CaseFacts, PlanError> {
        let extractor = FeatureExtractor::new(self.features.clone()).map_err(|e| {
            let field = feature_error_field(&e, POST_KEYS[1]);
            sweep.fail_at(&self.params, field.as_deref(), format!("features: {e}"))
        })?;
        let fs_in_hz = 1.0 / model.sample_interval_s();
        let timing = FrontEnd::new(self.sensor.clone())
            .and_then(|f| f.layout(fs_in_hz, model.samples()))
            .map_err(|e| {
                let field = feature_error_field(&e, POST_KEYS[0]);
                sweep.fail_at(&self.params, field.as_deref(), format!("sensor: {e}"))
            })?;
        let waves = sweep.spec.waveforms.as_ref();
        let record = memory::Record {
            sensor: &self.sensor,
            features: &self.features,
            waveforms: waves.map_or(&[][..], |w| w.signals.as_slice()),
            features_vary: sweep
                .spec
                .axes
                .iter()
                .any(|a| a.paths.iter().any(|p| path_covers("features", p))),
        };
        let window_samples = waves.map_or(0, |w| w.count() as u64);
        Ok(CaseFacts {
            feature_key: feature_key(model, &extractor),
            record: RecordFacts { timing, fs_in_hz },
            memory: CaseMemory::of(model, &self.config, &record, window_samples),
            warnings,
        })
    }
}

impl RecordFacts {
    /// Record rate \[Hz\].
    pub fn rate_hz(&self) -> f64 {
        self.timing.rate_hz
    }

    /// Record samples from t = 0.
    pub fn samples(&self) -> usize {
        self.timing.len
    }

    /// Time of record sample `j` \[s\] (the solver's first sample is at t = 0).
    pub fn time_s(&self, j: usize) -> f64 {
        self.timing.time_s(0.0, self.fs_in_hz, j)
    }

    /// Index of the first record sample at or after `t_s` (as `SignalView::index_at` finds
    /// it on the record).
    pub fn index_at(&self, t_s: f64) -> usize {
        let (mut lo, mut hi) = (0, self.samples());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.time_s(mid) < t_s - 1e-12 { lo = mid + 1 } else { hi = mid }
        }
        lo
    }
}

impl Sweep {
    /// Checks a case's facts against the dataset schema: the waveform rate and window, the
    /// feature columns.
    fn check_facts(
        &self,
        plan: &CasePlan,
        model: &Model,
        facts: &CaseFacts,
    ) -> Result<(), PlanError> {
        let schema = &self.schema;
        let params = &plan.params;
        let rate_hz = facts.record.rate_hz();
        if let Some(rate) = schema.waveform_rate_hz
            && !same_rate(rate, rate_hz)
        {
            let differs =
                |_: &CasePlan, _: &Model, f: &CaseFacts| !same_rate(rate, f.record.rate_hz());
            return Err(PlanError::Schema {
                axis: self.blame(params, &differs),
                fact: SchemaFact::WaveformRate,
                dataset: format!("{} Hz", round_rate(rate)),
                case: format!("{} Hz", round_rate(rate_hz)),
            });
        }
        if let Err(case) = schema.check_features(model, &plan.features, &facts.feature_key) {
            let differs = |p: &CasePlan, m: &Model, f: &CaseFacts| {
                schema.check_features(m, &p.features, &f.feature_key).is_err()
            };
            return Err(PlanError::Schema {
                axis: self.blame(params, &differs),
                fact: SchemaFact::FeatureColumns,
                dataset: format!("{} columns", schema.feature_columns.len()),
                case,
            });
        }
        if let Some(w) = &self.spec.waveforms {
            let start = facts.record.index_at(w.start_s);
            if start + w.count() > facts.record.samples() {
                return Err(self.fail_at(
                    params,
                    Some("sim.t_end_s"),
                    format!(
                        "the waveform window ({} samples from {} s) runs past the end of this case's sensor record ({} samples)",
                        w.count(),
                        w.start_s,
                        facts.record.samples()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The axis of `params` whose value alone (the other axes at the base) gives a case for
    /// which `differs` holds: who to blame for a fact of the case that differs from the
    /// dataset's.
    fn blame(
        &self,
        params: &CaseParams,
        differs: &dyn Fn(&CasePlan, &Model, &CaseFacts) -> bool,
    ) -> Option<AxisRef> {
        (0..self.spec.axes.len()).find_map(|k| {
            let v = params.values[k].as_ref()?;
            let mut alone = params.clone();
            alone.values = (0..params.values.len())
                .map(|j| if j == k { Some(v.clone()) } else { None })
                .collect();
            let plan = self.plan_params(alone).ok()?;
            let (model, _) = plan.model(self).ok()?;
            let facts = plan.facts_unchecked(self, &model, Vec::new()).ok()?;
            differs(&plan, &model, &facts).then(|| AxisRef {
                index: k,
                name: self.spec.axes[k].name.clone(),
                value: v.to_string(),
            })
        })
    }
}

/// Whether two record rates are the same rate (they are computed, not written).
fn same_rate(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// A record rate as people write it: 1 / 1e-5 s is 99999.99999999999 Hz in binary.
fn round_rate(hz: f64) -> f64 {
    let r = hz.round();
    if same_rate(r, hz) { r } else { hz }
}
