//! Sweep spec files: parsing with source positions, resolution against the base model, and the
//! canonical form that is hashed and stored with the dataset.
//!
//! Three layers, as elsewhere in gearsim: `raw` is the TOML document with a span on every key
//! and value, and typed getters whose errors name the field; one module per table resolves and
//! validates its part ([`run`] the top-level keys and `[run]`, `base` `[base]` and `[sim]`,
//! `features`, [`waveforms`], `designs` the `[[design]]` blocks and their axes, [`axes`] the
//! axis names and paths, `values` lists, generators and distributions); [`cases`] resolves
//! single cases and checks that every case builds a valid model before anything is written. [`Spec`] is the resolved, canonical form (generators expanded, seeds explicit, base
//! config inlined) that `gearsim merge` reads back from the dataset to re-expand the case list.

pub mod axes;
mod base;
pub mod baseline;
pub mod cases;
mod designs;
mod features;
mod raw;
pub mod run;
mod sensor;
pub mod split;
mod values;
pub mod waveforms;

use std::path::Path;

use gearsim_core::acquisition::SensorChain;
use gearsim_core::{Model, ModelConfig};
use serde::{Deserialize, Serialize};
use toml::de::DeTable;

pub use axes::{Axis, WELL_KNOWN_AXES};
pub use baseline::BaselineSpec;
pub use raw::line_col;
pub use run::{RunSettings, check_warning_code};
pub use split::SplitSpec;
pub use values::MAX_AXIS_VALUES;
pub use waveforms::WaveformSpec;

use crate::design::{Design, Plan};
use crate::error::SpecError;
use crate::exec::{FeatureConfig, WaveformWindow};
use crate::hash::{canonical_json, sha256_hex};
use crate::plan::DatasetSchema;
use raw::Cx;

/// Format tag of the canonical spec.
pub const FORMAT: &str = "gearsim-sweep/2";

/// The model version that enters every case id: results of another solver version are other
/// results.
pub fn model_version() -> String {
    format!("gearsim-core {}", env!("CARGO_PKG_VERSION"))
}

/// Most cases one spec may expand to.
pub const MAX_CASES: u64 = 100_000_000;

/// A warning about the spec: a stable code (by which it can be silenced) and the message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecWarning {
    /// Stable code: one of `gearsim_core::model::WARNING_CODES` or [`SWEEP_WARNING_CODES`].
    pub code: String,
    /// What is suspicious.
    pub message: String,
}

impl SpecWarning {
    /// A warning with `code`.
    pub fn new(code: &str, message: impl Into<String>) -> Self {
        SpecWarning { code: code.to_string(), message: message.into() }
    }
}

impl std::fmt::Display for SpecWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}] {}", self.code, self.message)
    }
}

/// Warning codes of the sweep itself (beside the model's), with what they mean.
pub const SWEEP_WARNING_CODES: &[(&str, &str)] = &[
    ("no-feature-columns", "no signal of the base model matches `features.signals`"),
    ("partial-validation", "a spec too large to check every case before running"),
    ("duplicate-values", "an axis or list repeats a value (with `allow_duplicates = true`)"),
    (
        "draws-shared-by-units",
        "every unit repeats the same random draws: a held-out unit's cases can be recognised",
    ),
];

/// The canonical, resolved spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// [`FORMAT`].
    pub format: String,
    /// Sweep name.
    pub name: String,
    /// Free text; stored, but not part of the spec hash (editing it is not another study).
    pub description: String,
    /// [`model_version`] of the writer.
    pub model_version: String,
    /// Master seed.
    pub master_seed: u64,
    /// Noise repeats of every parameter point.
    pub repeats: u32,
    /// Where the base came from (`preset:paper`, `model:models/x.toml`).
    pub base_source: String,
    /// The base config after `[base].set` and `[sim]`.
    pub base: ModelConfig,
    /// Feature settings.
    pub features: FeatureConfig,
    /// `[sensor]`: the acquisition chain (absent from the canonical JSON when it is the
    /// default, so that specs without it keep their hash).
    #[serde(default, skip_serializing_if = "is_default_chain")]
    pub sensor: SensorChain,
    /// Waveform output, if any.
    pub waveforms: Option<WaveformSpec>,
    /// Axes in column order.
    pub axes: Vec<Axis>,
    /// Design blocks.
    pub designs: Vec<Design>,
    /// `[split]`, if given (else the `random` scheme; absent from the canonical
    /// JSON so that specs without it keep their hash).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<SplitSpec>,
    /// `[baseline]`, if given: the unit-normalised columns of `DIR.baseline/` (absent from the
    /// canonical JSON when not given, so that specs without it keep their hash).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<BaselineSpec>,
    /// Spec hash of the dataset whose stored waveforms this dataset's features were recomputed
    /// from (`gearsim features`); `None` for a simulated dataset (and absent from its JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features_from: Option<String>,
}

fn is_default_chain(c: &SensorChain) -> bool {
    *c == SensorChain::default()
}

/// A loaded and validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Canonical spec.
    pub spec: Spec,
    /// Execution settings.
    pub run: RunSettings,
    /// Canonical JSON of [`Sweep::spec`] (sorted keys), as stored in the dataset.
    pub canonical_json: String,
    /// SHA-256 of the canonical JSON without `description`, hex.
    pub hash: String,
    /// The expanded case list.
    pub plan: Plan,
    /// What every row shares: the feature columns, the waveform rate and units (the base
    /// case's facts, [`crate::plan`]).
    pub schema: DatasetSchema,
    /// Warnings about the base model and the cases (deduplicated).
    pub warnings: Vec<SpecWarning>,
    /// Cases checked before running (all of them up to `cases::VALIDATE_ALL`), and the largest
    /// memory estimate among them `(case, estimate)`; `None` for a sweep read from a dataset.
    pub checked: Option<(u64, (u64, crate::memory::CaseMemory))>,
    /// The base config's JSON with the spec's `sensor` and `features` settings under those two
    /// keys: axes set paths in it, model paths and post-processing paths alike.
    pub(crate) base_json: serde_json::Value,
}

/// The base JSON axes apply to: the model config, plus `sensor` and `features`.
fn axis_root(
    base: &serde_json::Value,
    sensor: &SensorChain,
    features: &FeatureConfig,
) -> serde_json::Value {
    let mut root = base.clone();
    if let Some(m) = root.as_object_mut() {
        m.insert(POST_KEYS[0].into(), serde_json::to_value(sensor).expect("sensor serialises"));
        m.insert(POST_KEYS[1].into(), serde_json::to_value(features).expect("features serialise"));
    }
    root
}

/// The top-level keys of the axis root that are post-processing settings, not the model.
pub(crate) const POST_KEYS: [&str; 2] = ["sensor", "features"];

/// The spec hash: SHA-256 of the canonical JSON of `spec` without its free-text `description`.
pub fn spec_hash(spec: &Spec) -> String {
    let mut v = serde_json::to_value(spec).expect("spec serialises");
    if let Some(m) = v.as_object_mut() {
        m.remove("description");
    }
    sha256_hex(canonical_json(&v).as_bytes())
}

impl Sweep {
    /// Reads and validates a spec file.
    pub fn load(path: &Path) -> Result<Sweep, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|e| SpecError {
            file: path.display().to_string(),
            line: 0,
            col: 0,
            field: String::new(),
            message: format!("cannot read the spec: {e}"),
        })?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::parse(
            &text,
            &path.display().to_string(),
            path.parent().unwrap_or(Path::new(".")),
            &stem,
        )
    }

    /// Parses and validates spec text; `file` names it in errors, model paths are relative to
    /// `dir`, `default_name` names a spec without `name`.
    pub fn parse(
        text: &str,
        file: &str,
        dir: &Path,
        default_name: &str,
    ) -> Result<Sweep, SpecError> {
        let cx = Cx { file: file.to_string(), text };
        let doc = DeTable::parse(text).map_err(|e| {
            let message = e.message().trim();
            // toml says only "duplicate key"; its span is the key, which the user needs.
            let key = e.span().and_then(|s| text.get(s)).map(str::trim).unwrap_or("");
            let message = match message {
                "duplicate key" if !key.is_empty() => format!("duplicate key `{key}`"),
                _ => message.to_string(),
            };
            cx.err(e.span(), "", message)
        })?;
        let doc = doc.get_ref();
        let top = run::top(&cx, doc)?;
        let node = |k: &str| raw::get(doc, k).map(|(_, v)| v);
        let base_node = node("base").ok_or_else(|| {
            cx.err(None, "base", "missing: a spec needs [base] with `preset` or `model`")
        })?;
        let base = base::resolve(&cx, base_node, node("sim"), dir)?;
        let mut warnings: Vec<SpecWarning> = base
            .warnings
            .iter()
            .map(|w| SpecWarning::new(w.code, format!("base model: `{}`: {}", w.field, w.message)))
            .collect();
        let features = features::resolve(&cx, node("features"), &base.model)?;
        let sensor = sensor::resolve(&cx, node("sensor"))?;
        let waveforms = node("waveforms")
            .map(|n| waveforms::resolve(&cx, n, &base.model, &base.config.sim, &sensor))
            .transpose()?;
        let run = run::run(&cx, node("run"))?;
        let root = axis_root(&base.json, &sensor, &features);
        // Refuses more than MAX_CASES cases, counted before any block's values are made.
        let d = designs::resolve(
            &cx,
            node("design"),
            &root,
            &base.fixed,
            top.master_seed,
            top.repeats,
        )?;
        warnings.extend(d.warnings.iter().cloned());
        let axes: Vec<Axis> = d.axes.iter().map(|a| a.axis.clone()).collect();
        let split = node("split").map(|n| split::resolve(&cx, n, &axes)).transpose()?;
        let baseline = node("baseline").map(|n| baseline::resolve(&cx, n, &axes)).transpose()?;
        let blocks: Vec<Design> = d.blocks.iter().map(|(b, _)| b.clone()).collect();
        warnings.extend(split::shared_draws(&blocks, &axes));
        let spec = Spec {
            format: FORMAT.into(),
            name: top.name.unwrap_or_else(|| default_name.to_string()),
            description: top.description,
            model_version: model_version(),
            master_seed: top.master_seed,
            repeats: top.repeats,
            base_source: base.source,
            base: base.config,
            features,
            sensor,
            waveforms,
            axes,
            designs: blocks,
            split,
            baseline,
            features_from: None,
        };
        let schema = DatasetSchema::new(&base.model, &spec.features, spec.waveforms.as_ref())
            .map_err(|e| cx.err(node("features").map(|n| n.span()), "features", e.to_string()))?;
        if schema.feature_columns.is_empty() {
            warnings.push(SpecWarning::new(
                "no-feature-columns",
                "no signal of the base model matches `features.signals`: the dataset has no feature columns",
            ));
        }
        let mut sweep = Sweep::assemble(spec, run, root, schema, warnings);
        let spans: Vec<_> = d.axes.iter().map(|a| (a.span.clone(), a.field.clone())).collect();
        let checked = cases::validate(&cx, &sweep, &spans, d.blocks.first().map(|b| b.1.clone()))?;
        if checked.checked < sweep.plan.len() {
            sweep.warnings.push(SpecWarning::new(
                "partial-validation",
                format!(
                    "{} of the {} cases were checked before running (every value of every axis, and cases spread over the list); the others are checked as they run: an invalid one becomes a `failed` row",
                    checked.checked,
                    sweep.plan.len()
                ),
            ));
        }
        sweep.checked = Some((checked.checked, checked.largest));
        let base_fields: Vec<String> = base.warnings.iter().map(|w| w.field.clone()).collect();
        sweep.warnings.extend(cases::case_warnings(checked.warnings, &base_fields));
        Ok(sweep)
    }

    fn assemble(
        spec: Spec,
        run: RunSettings,
        base_json: serde_json::Value,
        schema: DatasetSchema,
        warnings: Vec<SpecWarning>,
    ) -> Sweep {
        let value = serde_json::to_value(&spec).expect("spec serialises");
        let canonical_json = canonical_json(&value);
        let hash = spec_hash(&spec);
        let names: Vec<String> = spec.axes.iter().map(|a| a.name.clone()).collect();
        let plan = Plan::new(&spec.designs, &names, spec.repeats, spec.master_seed);
        Sweep { spec, run, canonical_json, hash, plan, schema, warnings, checked: None, base_json }
    }

    /// The split settings: `[split]`, or the default (scheme `random`).
    pub fn split_spec(&self) -> SplitSpec {
        self.spec.split.clone().unwrap_or_default()
    }

    pub(crate) fn split_input(&self) -> split::SplitInput<'_> {
        split::SplitInput {
            plan: &self.plan,
            axes: &self.spec.axes,
            base_json: &self.base_json,
            master_seed: self.spec.master_seed,
        }
    }

    /// The `split` column: every case's side (an index into [`split::SPLITS`], `None` when
    /// left out), in case order.
    pub fn splits(&self) -> split::Sides {
        self.split_spec().assign(&self.split_input())
    }

    /// The `split_<scheme>` columns: the sides under every scheme that applies to this spec.
    pub fn scheme_splits(&self) -> Vec<(split::Scheme, split::Sides)> {
        self.split_spec().assign_all(&self.split_input())
    }

    /// The unit of each case of `indices` as a key (equal keys: the same gearbox; `[]` for
    /// every case when no axis varies the unit; see `[baseline]`).
    pub fn unit_keys(&self, indices: &[u64]) -> Vec<String> {
        let input = self.split_input();
        let (roles, base_of) = (split::AxisRoles::of(input.axes), split::base_values(&input));
        let key = |i| split::resolved_values(&input, &base_of, i, &roles.unit);
        indices.iter().map(|&i| canonical_json(&serde_json::Value::Array(key(i)))).collect()
    }

    /// The values of the axes `names` for each case of `indices`, one per name (NaN where a
    /// name is not an axis or its value not a number).
    pub fn axis_numbers(&self, indices: &[u64], names: &[String]) -> Vec<Vec<f64>> {
        let input = self.split_input();
        let base_of = split::base_values(&input);
        let which: Vec<Option<usize>> =
            names.iter().map(|n| self.spec.axes.iter().position(|a| &a.name == n)).collect();
        let found: Vec<usize> = which.iter().flatten().copied().collect();
        let numbers = |i| {
            let mut values = split::resolved_values(&input, &base_of, i, &found).into_iter();
            which
                .iter()
                .map(|w| w.and_then(|_| values.next()).and_then(|v| v.as_f64()).unwrap_or(f64::NAN))
                .collect()
        };
        indices.iter().map(|&i| numbers(i)).collect()
    }

    /// Rebuilds a sweep from its canonical JSON (as stored in a dataset's parts).
    pub fn from_canonical_json(text: &str) -> Result<Sweep, String> {
        let spec: Spec = serde_json::from_str(text)
            .map_err(|e| format!("not a canonical gearsim sweep spec: {e}"))?;
        Self::from_spec(spec)
    }

    /// Rebuilds a sweep from its canonical spec (as stored in a dataset's `_spec.json`).
    pub fn from_spec(spec: Spec) -> Result<Sweep, String> {
        if spec.format != FORMAT {
            return Err(format!("spec format `{}`, this gearsim reads `{FORMAT}`", spec.format));
        }
        spec.designs.iter().try_for_each(Design::check)?;
        let (model, _) = Model::new(&spec.base).map_err(|e| format!("stored base model: {e}"))?;
        let schema = DatasetSchema::new(&model, &spec.features, spec.waveforms.as_ref())
            .map_err(|e| format!("stored feature settings: {e}"))?;
        let base_json = serde_json::to_value(&spec.base).expect("config serialises");
        let root = axis_root(&base_json, &spec.sensor, &spec.features);
        Ok(Sweep::assemble(spec, RunSettings::default(), root, schema, Vec::new()))
    }

    /// The warnings to print: all but those whose code `[run] allow_warnings` or `also` lists.
    pub fn shown_warnings<'a>(
        &'a self,
        also: &'a [String],
    ) -> impl Iterator<Item = &'a SpecWarning> + 'a {
        self.warnings
            .iter()
            .filter(move |w| !self.run.allow_warnings.contains(&w.code) && !also.contains(&w.code))
    }

    /// The waveform window, if the spec asks for waveforms.
    pub fn waveform_window(&self) -> Option<WaveformWindow> {
        self.spec.waveforms.as_ref().map(WaveformSpec::window)
    }
}

#[cfg(test)]
mod tests;
