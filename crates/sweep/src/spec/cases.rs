//! Cases of a resolved sweep: each case's config (base plus its axis values), its id, its
//! description, and the check that every case builds a valid model before anything runs.

use std::collections::BTreeMap;
use std::ops::Range;

use gearsim_core::acquisition::SensorChain;
use gearsim_core::features::FeatureSettings;
use gearsim_core::{Model, ModelConfig};
use rayon::prelude::*;

use super::axes::{apply, config_error_field, path_covers, to_config};
use super::raw::Cx;
use super::{SpecWarning, Sweep};
use crate::design::CaseParams;
use crate::error::SpecError;
use crate::hash::{canonical_json, sha256_hex};

/// One case, resolved.
#[derive(Debug, Clone)]
pub struct ResolvedCase {
    /// Parameters.
    pub params: CaseParams,
    /// Config.
    pub config: ModelConfig,
    /// Its sensor chain (the spec's, with its `sensor.*` axes applied).
    pub sensor: SensorChain,
    /// Its feature settings (the spec's, with its `features.*` axes applied).
    pub features: FeatureSettings,
    /// Case id.
    pub id: String,
}

/// A case's settings: model config, sensor chain, feature settings.
type CaseSettings = (ModelConfig, SensorChain, FeatureSettings);

impl Sweep {
    /// The config of a case, or the axis (index) whose value could not be applied and why.
    pub(crate) fn try_config(
        &self,
        params: &CaseParams,
    ) -> Result<ModelConfig, (Option<usize>, String)> {
        self.try_settings(params).map(|s| s.0)
    }

    /// The settings of a case (axes applied to the model, the sensor chain and the features),
    /// or the axis (index) whose value could not be applied and why.
    pub(crate) fn try_settings(
        &self,
        params: &CaseParams,
    ) -> Result<CaseSettings, (Option<usize>, String)> {
        let mut json = self.base_json.clone();
        for (k, (axis, v)) in self.spec.axes.iter().zip(&params.values).enumerate() {
            if let Some(v) = v {
                apply(&mut json, &axis.paths, &v.to_json()).map_err(|e| (Some(k), e))?;
            }
        }
        let (sensor, features) = split_post(&mut json);
        let post_axis = |prefix: &str| {
            self.spec
                .axes
                .iter()
                .zip(&params.values)
                .position(|(a, v)| v.is_some() && a.paths.iter().any(|p| p.starts_with(prefix)))
        };
        let sensor: SensorChain = serde_json::from_value(sensor)
            .map_err(|e| (post_axis("sensor."), format!("sensor: {e}")))?;
        sensor.validate().map_err(|e| (post_axis("sensor."), e.to_string()))?;
        let features: FeatureSettings = serde_json::from_value(features)
            .map_err(|e| (post_axis("features."), format!("features: {e}")))?;
        features.validate().map_err(|e| (post_axis("features."), format!("features: {e}")))?;
        let config = to_config(&json).map_err(|e| (self.blame(params), e))?;
        Ok((config, sensor, features))
    }

    /// The axis whose value alone makes the config fail to deserialise, if one does.
    fn blame(&self, params: &CaseParams) -> Option<usize> {
        (0..self.spec.axes.len()).find(|&k| {
            let Some(v) = &params.values[k] else { return false };
            let mut json = self.base_json.clone();
            let applied = apply(&mut json, &self.spec.axes[k].paths, &v.to_json());
            split_post(&mut json);
            applied.is_err() || to_config(&json).is_err()
        })
    }

    /// The config of a case.
    pub fn case_config(&self, params: &CaseParams) -> Result<ModelConfig, String> {
        self.try_config(params).map_err(|(_, e)| e)
    }

    /// Case id: the first 16 hex digits of SHA-256 over the canonical JSON of
    /// `{config, features, model_version, seed}`, plus `sensor` when the chain is not the
    /// default (so that ids of specs without `[sensor]` stay as they were).
    pub fn case_id(&self, params: &CaseParams, settings: &CaseSettings) -> String {
        let (config, sensor, features) = settings;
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
    pub fn sim_id(&self, config: &ModelConfig) -> String {
        let v = serde_json::json!({
            "config": serde_json::to_value(config).expect("config serialises"),
            "model_version": self.spec.model_version,
        });
        sha256_hex(canonical_json(&v).as_bytes())[..16].to_string()
    }

    /// Resolves case `index`.
    pub fn case(&self, index: u64) -> Result<ResolvedCase, String> {
        let params = self.plan.case(index);
        let settings = self.try_settings(&params).map_err(|(_, e)| e)?;
        let id = self.case_id(&params, &settings);
        let (config, sensor, features) = settings;
        Ok(ResolvedCase { params, config, sensor, features, id })
    }

    /// `axis=value` pairs of a case, for messages.
    pub fn describe(&self, params: &CaseParams) -> String {
        let mut parts: Vec<String> = self
            .spec
            .axes
            .iter()
            .zip(&params.values)
            .filter_map(|(a, v)| v.as_ref().map(|v| format!("{}={v}", a.name)))
            .collect();
        if self.spec.repeats > 1 {
            parts.push(format!("repeat={}", params.repeat));
        }
        if parts.is_empty() { "base".into() } else { parts.join(", ") }
    }

    /// Case `i`'s memory estimate, or why it is invalid: the axis concerned (if one) and the
    /// message.
    fn check_case(
        &self,
        i: u64,
        waveform_samples: u64,
    ) -> Result<(u64, crate::memory::CaseMemory), (Option<usize>, String, CaseParams)> {
        let params = self.plan.case(i);
        let (cfg, sensor, features) = match self.try_settings(&params) {
            Err((axis, msg)) => return Err((axis, msg, params)),
            Ok(settings) => settings,
        };
        let axis_of = |field: &str| {
            self.spec.axes.iter().enumerate().position(|(k, a)| {
                params.values[k].is_some() && a.paths.iter().any(|p| path_covers(p, field))
            })
        };
        match Model::new(&cfg) {
            Ok((model, warnings)) => {
                // A defect that drifts against its own gear makes rows whose labels are wrong
                // for every gear-synchronous feature: in a dataset it is an error.
                if let Some(w) = warnings.iter().find(|w| w.code == "driven-defect-drift") {
                    let msg = format!("`{}`: {} (an error in a sweep)", w.field, w.message);
                    return Err((axis_of(&w.field), msg, params));
                }
                let waves = self.spec.waveforms.as_ref().map_or(&[][..], |w| w.signals.as_slice());
                let record = crate::memory::Record {
                    sensor: &sensor,
                    features: &features,
                    waveforms: waves,
                    features_vary: self
                        .spec
                        .axes
                        .iter()
                        .any(|a| a.paths.iter().any(|p| path_covers("features", p))),
                };
                Ok((i, crate::memory::CaseMemory::of(&model, &cfg, &record, waveform_samples)))
            }
            Err(e) => {
                let field = config_error_field(&e).unwrap_or("").to_string();
                Err((axis_of(&field), e.to_string(), params))
            }
        }
    }
}

/// Takes the post-processing settings (`sensor`, `features`) out of an axis-root JSON, leaving
/// the model config.
fn split_post(json: &mut serde_json::Value) -> (serde_json::Value, serde_json::Value) {
    let m = json.as_object_mut().expect("the axis root is an object");
    let [s, f] = super::POST_KEYS.map(|k| m.remove(k).unwrap_or(serde_json::Value::Null));
    (s, f)
}

/// Specs of up to this many cases have every case checked before anything runs.
pub const VALIDATE_ALL: u64 = 100_000;
/// Cases spread evenly over a larger spec that are checked, besides every axis value.
const VALIDATE_SPREAD: u64 = 10_000;
/// Most values of one axis checked in a larger spec (spread evenly over the axis).
const VALIDATE_PER_AXIS: usize = 10_000;

/// The cases checked before running: all of a spec of up to [`VALIDATE_ALL`] cases; of a
/// larger one, a case for every value of every axis (up to `VALIDATE_PER_AXIS` per axis,
/// the other blocks at their first row) and `VALIDATE_SPREAD` cases spread over the list.
pub fn validation_sample(plan: &crate::design::Plan) -> Vec<u64> {
    let n = plan.len();
    if n <= VALIDATE_ALL {
        return (0..n).collect();
    }
    let mut out: Vec<u64> =
        (0..VALIDATE_SPREAD).map(|k| k * (n - 1) / (VALIDATE_SPREAD - 1)).collect();
    let mut rows = vec![0usize; plan.blocks.len()];
    for (b, block) in plan.blocks.iter().enumerate() {
        let len = block.len();
        let step = len.div_ceil(VALIDATE_PER_AXIS * block.axes.len().max(1)).max(1);
        // Rows of a grid cycle the last axis fastest: a run of consecutive rows shows every
        // value of the last axes, a stride the first ones. Both, evenly.
        for r in (0..len).step_by(step).chain(0..len.min(VALIDATE_PER_AXIS)) {
            rows[b] = r;
            out.push(plan.index_of(&rows, 0));
        }
        rows[b] = 0;
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// A valid case and its memory estimate.
type Memory = (u64, crate::memory::CaseMemory);
/// An invalid case: its index, the axis to blame, the message, its parameters.
type Invalid = (u64, Option<usize>, String, CaseParams);

/// The result of checking cases: the largest memory estimate among them.
pub(crate) struct Checked {
    pub checked: u64,
    pub largest: (u64, crate::memory::CaseMemory),
}

/// Checks that the sampled cases build valid models (in parallel); the first invalid case is
/// an error at the axis that made it invalid (or at the first design block).
pub(crate) fn validate(
    cx: &Cx<'_>,
    sweep: &Sweep,
    axis_spans: &[(Range<usize>, String)],
    first_block: Option<Range<usize>>,
) -> Result<Checked, SpecError> {
    let sample = validation_sample(&sweep.plan);
    let waves = sweep.spec.waveforms.as_ref().map_or(0, |w| w.count() as u64);
    let results: Vec<Result<Memory, Invalid>> = sample
        .par_iter()
        .map(|&i| sweep.check_case(i, waves).map_err(|(a, m, p)| (i, a, m, p)))
        .collect();
    let mut largest = (0, crate::memory::CaseMemory::default());
    for r in results {
        match r {
            Ok((i, m)) if m.bytes > largest.1.bytes => largest = (i, m),
            Ok(_) => {}
            Err((i, axis, msg, params)) => {
                let desc = sweep.describe(&params);
                return Err(match axis {
                    Some(k) => {
                        let v =
                            params.values[k].as_ref().map_or("(base)".into(), |v| v.to_string());
                        cx.err(
                            Some(axis_spans[k].0.clone()),
                            &axis_spans[k].1,
                            format!("value {v} (case {i}: {desc}) is invalid: {msg}"),
                        )
                    }
                    None => cx.err(
                        first_block,
                        "design",
                        format!("case {i} ({desc}) is invalid: {msg}"),
                    ),
                });
            }
        }
    }
    Ok(Checked { checked: sample.len() as u64, largest })
}

/// Warnings the cases add beyond the base model's (deduplicated by field), from up to 1000
/// cases spread over the case list.
pub(crate) fn case_warnings(sweep: &Sweep, base_fields: &[String]) -> Vec<SpecWarning> {
    let mut extra: BTreeMap<String, (u64, gearsim_core::model::Warning)> = BTreeMap::new();
    let step = (sweep.plan.len() / 1000).max(1);
    for i in (0..sweep.plan.len()).step_by(step as usize) {
        if let Ok(cfg) = sweep.try_config(&sweep.plan.case(i))
            && let Ok((_, ws)) = Model::new(&cfg)
        {
            for w in ws {
                if !base_fields.contains(&w.field) {
                    extra.entry(w.field.clone()).or_insert((i, w));
                }
            }
        }
    }
    extra
        .into_values()
        .map(|(i, w)| {
            SpecWarning::new(
                w.code,
                format!("case {i} and maybe others: `{}`: {}", w.field, w.message),
            )
        })
        .collect()
}
