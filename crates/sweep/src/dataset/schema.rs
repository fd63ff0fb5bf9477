//! The columns of the dataset's tables and the Arrow batches of rows. The lead columns of the
//! cases table are listed once, in [`Lead`]: the schema, the batch builder and every reader take
//! their names, types and order from it.

use std::collections::HashMap;
use std::sync::Arc;

use arrow_array::builder::{
    BooleanBuilder, Float32Builder, Float64Builder, Int64Builder, ListBuilder, StringBuilder,
    UInt32Builder, UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::file::metadata::KeyValue;

use super::{CaseRow, Divergence, GEARSIM_VERSION, GIT_COMMIT, Status, WaveRow, keys};
use crate::error::SweepError;
use crate::spec::Sweep;
use crate::value::{ColumnType, Value};

/// The lead columns of the cases table, in order (docs/dataset.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lead {
    /// `case_index`, UInt64.
    CaseIndex,
    /// `case_id`, Utf8.
    CaseId,
    /// `sim_id`, Utf8: hash of the physical configuration.
    SimId,
    /// `healthy`, Boolean: no defect of non-zero severity.
    Healthy,
    /// `fault_kind`, Utf8, null when healthy.
    FaultKind,
    /// `fault_gear`, Utf8, null when healthy.
    FaultGear,
    /// `fault_tooth`, Int64, null when healthy.
    FaultTooth,
    /// `fault_severity`, Float64, null when healthy.
    FaultSeverity,
    /// `status`, Utf8.
    Status,
    /// `error`, Utf8, null when ok.
    Error,
    /// `wall_s`, Float64, s.
    WallS,
    /// `seed`, UInt64.
    Seed,
    /// `repeat`, UInt32.
    Repeat,
    /// `diverged_t_s`, Float64, s: simulated time of a divergence, else null.
    DivergedTS,
    /// `diverged_step`, UInt64: solver step of a divergence, else null.
    DivergedStep,
    /// `diverged_at`, Utf8: the degree of freedom that diverged, else null.
    DivergedAt,
}

impl Lead {
    /// All lead columns, in column order.
    pub const ALL: [Lead; 16] = [
        Lead::CaseIndex,
        Lead::CaseId,
        Lead::SimId,
        Lead::Healthy,
        Lead::FaultKind,
        Lead::FaultGear,
        Lead::FaultTooth,
        Lead::FaultSeverity,
        Lead::Status,
        Lead::Error,
        Lead::WallS,
        Lead::Seed,
        Lead::Repeat,
        Lead::DivergedTS,
        Lead::DivergedStep,
        Lead::DivergedAt,
    ];

    /// Column name.
    pub const fn name(self) -> &'static str {
        match self {
            Lead::CaseIndex => "case_index",
            Lead::CaseId => "case_id",
            Lead::SimId => "sim_id",
            Lead::Healthy => "healthy",
            Lead::FaultKind => "fault_kind",
            Lead::FaultGear => "fault_gear",
            Lead::FaultTooth => "fault_tooth",
            Lead::FaultSeverity => "fault_severity",
            Lead::Status => "status",
            Lead::Error => "error",
            Lead::WallS => "wall_s",
            Lead::Seed => "seed",
            Lead::Repeat => "repeat",
            Lead::DivergedTS => "diverged_t_s",
            Lead::DivergedStep => "diverged_step",
            Lead::DivergedAt => "diverged_at",
        }
    }

    /// Arrow type and whether nulls are allowed.
    pub fn data_type(self) -> (DataType, bool) {
        match self {
            Lead::CaseIndex | Lead::Seed => (DataType::UInt64, false),
            Lead::CaseId | Lead::SimId | Lead::Status => (DataType::Utf8, false),
            Lead::Error | Lead::DivergedAt | Lead::FaultKind | Lead::FaultGear => {
                (DataType::Utf8, true)
            }
            Lead::Healthy => (DataType::Boolean, false),
            Lead::FaultTooth => (DataType::Int64, true),
            Lead::FaultSeverity => (DataType::Float64, true),
            Lead::WallS => (DataType::Float64, false),
            Lead::Repeat => (DataType::UInt32, false),
            Lead::DivergedTS => (DataType::Float64, true),
            Lead::DivergedStep => (DataType::UInt64, true),
        }
    }

    /// The column's unit, if it has one.
    pub fn unit(self) -> Option<&'static str> {
        matches!(self, Lead::WallS | Lead::DivergedTS).then_some("s")
    }

    /// What the column means (its field metadata `description`).
    pub fn description(self) -> &'static str {
        match self {
            Lead::CaseIndex => "position of the case in the spec's case order (0-based), unique",
            Lead::CaseId => {
                "16 hex digits of SHA-256 over the resolved config, feature settings, model version and seed"
            }
            Lead::SimId => {
                "16 hex digits of SHA-256 over the resolved physical config and model version: cases that share it share one simulation"
            }
            Lead::Healthy => "true when the case has no defect of non-zero severity",
            Lead::FaultKind => {
                "kinds of the case's defects of non-zero severity joined by +, in config order (stiffness, crack, pitting, broken, missing, eccentric); null when healthy"
            }
            Lead::FaultGear => "gear of the first defect; null when healthy",
            Lead::FaultTooth => "tooth of the first defect, 1-based; null when healthy",
            Lead::FaultSeverity => {
                "severity of the first defect in its kind's measure (D, crack_depth_ratio, pit_length_ratio, broken_height_ratio, 1 for missing, eccentricity_m in m); null when healthy"
            }
            Lead::Status => "ok, failed, diverged, stalled or timeout",
            Lead::Error => "what failed and where; null when ok",
            Lead::WallS => "wall time of the case on its worker (varies from run to run)",
            Lead::Seed => "case seed (sensor noise)",
            Lead::Repeat => "repeat number, 0..repeats",
            Lead::DivergedTS => "simulated time of the divergence; null unless diverged",
            Lead::DivergedStep => "solver step of the divergence; null unless diverged",
            Lead::DivergedAt => "degree of freedom that diverged; null unless diverged",
        }
    }

    /// The Arrow field, with its `description` (and `unit`) in the field metadata.
    pub fn field(self) -> Field {
        let (ty, nullable) = self.data_type();
        let mut m = vec![("description", self.description().to_string())];
        if let Some(u) = self.unit() {
            m.push(("unit", u.to_string()));
        }
        Field::new(self.name(), ty, nullable).with_metadata(meta(&m))
    }

    /// Whether the column is a function of others (`healthy`, of the fault labels): the
    /// journal does not store it.
    pub const fn derived(self) -> bool {
        matches!(self, Lead::Healthy)
    }

    /// The column's value in `row`: what its Arrow column and the journal hold.
    pub fn cell(self, r: &CaseRow) -> Cell<'_> {
        fn text(s: &Option<String>) -> Cell<'_> {
            s.as_deref().map_or(Cell::Null, Cell::Str)
        }
        let number = |v: Option<f64>| v.map_or(Cell::Null, Cell::F64);
        let dv = r.diverged.as_ref();
        match self {
            Lead::CaseIndex => Cell::U64(r.index),
            Lead::CaseId => Cell::Str(&r.id),
            Lead::SimId => Cell::Str(&r.sim_id),
            Lead::Healthy => Cell::Bool(r.labels.healthy()),
            Lead::FaultKind => text(&r.labels.kind),
            Lead::FaultGear => text(&r.labels.gear),
            Lead::FaultTooth => r.labels.tooth.map_or(Cell::Null, |t| Cell::I64(t.into())),
            Lead::FaultSeverity => number(r.labels.severity),
            Lead::Status => Cell::Str(r.status.as_str()),
            Lead::Error => text(&r.error),
            Lead::WallS => Cell::F64(r.wall_s),
            Lead::Seed => Cell::U64(r.seed),
            Lead::Repeat => Cell::U32(r.repeat),
            Lead::DivergedTS => number(dv.map(|d| d.time_s)),
            Lead::DivergedStep => dv.map_or(Cell::Null, |d| Cell::U64(d.step)),
            Lead::DivergedAt => dv.map_or(Cell::Null, |d| Cell::Str(&d.location)),
        }
    }

    /// Sets the column in `row` from `cell` (read back from a journal); `None` when the cell
    /// is not a value of the column. A derived column sets nothing.
    pub fn set(self, r: &mut CaseRow, cell: Cell<'_>) -> Option<()> {
        let text = || match &cell {
            Cell::Null => Some(None),
            Cell::Str(s) => Some(Some(s.to_string())),
            _ => None,
        };
        match (self, &cell) {
            (Lead::CaseIndex, Cell::U64(v)) => r.index = *v,
            (Lead::CaseId, Cell::Str(s)) => r.id = s.to_string(),
            (Lead::SimId, Cell::Str(s)) => r.sim_id = s.to_string(),
            (Lead::Healthy, _) => {}
            (Lead::FaultKind, _) => r.labels.kind = text()?,
            (Lead::FaultGear, _) => r.labels.gear = text()?,
            (Lead::FaultTooth, Cell::Null) => r.labels.tooth = None,
            (Lead::FaultTooth, Cell::I64(t)) => r.labels.tooth = Some(u32::try_from(*t).ok()?),
            (Lead::FaultSeverity, Cell::Null) => r.labels.severity = None,
            (Lead::FaultSeverity, Cell::F64(v)) => r.labels.severity = Some(*v),
            (Lead::Status, Cell::Str(s)) => r.status = Status::parse(s)?,
            (Lead::Error, _) => r.error = text()?,
            (Lead::WallS, Cell::F64(v)) => r.wall_s = *v,
            (Lead::Seed, Cell::U64(v)) => r.seed = *v,
            (Lead::Repeat, Cell::U32(v)) => r.repeat = *v,
            (Lead::DivergedTS | Lead::DivergedStep | Lead::DivergedAt, Cell::Null) => {
                r.diverged = None
            }
            // The three divergence columns are null together or set together.
            (Lead::DivergedTS, Cell::F64(v)) => r.divergence().time_s = *v,
            (Lead::DivergedStep, Cell::U64(v)) => r.divergence().step = *v,
            (Lead::DivergedAt, Cell::Str(s)) => r.divergence().location = s.to_string(),
            _ => return None,
        }
        Some(())
    }

    /// The column of `rows`.
    fn column(self, rows: &[CaseRow]) -> ArrayRef {
        let n = rows.len();
        let cells = rows.iter().map(|r| self.cell(r));
        match self.data_type().0 {
            DataType::UInt64 => {
                let mut b = UInt64Builder::with_capacity(n);
                cells.for_each(|c| {
                    b.append_option(if let Cell::U64(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
            DataType::UInt32 => {
                let mut b = UInt32Builder::with_capacity(n);
                cells.for_each(|c| {
                    b.append_option(if let Cell::U32(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
            DataType::Int64 => {
                let mut b = Int64Builder::with_capacity(n);
                cells.for_each(|c| {
                    b.append_option(if let Cell::I64(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
            DataType::Float64 => {
                let mut b = Float64Builder::with_capacity(n);
                cells.for_each(|c| {
                    b.append_option(if let Cell::F64(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
            DataType::Boolean => {
                let mut b = BooleanBuilder::with_capacity(n);
                cells.for_each(|c| {
                    b.append_option(if let Cell::Bool(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
            _ => {
                let mut b = StringBuilder::new();
                cells.for_each(|c| {
                    b.append_option(if let Cell::Str(v) = c { Some(v) } else { None })
                });
                Arc::new(b.finish())
            }
        }
    }
}

impl CaseRow {
    /// The row's divergence, made (empty) if it has none yet.
    fn divergence(&mut self) -> &mut Divergence {
        self.diverged.get_or_insert_with(|| Divergence {
            time_s: f64::NAN,
            step: 0,
            location: String::new(),
        })
    }
}

/// The value of one lead column of a row, of the column's Arrow type ([`Lead::data_type`]):
/// the one form the batch builder and the journal codec both read and write.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// A null (only in a nullable column).
    Null,
    /// `UInt64`.
    U64(u64),
    /// `UInt32`.
    U32(u32),
    /// `Int64`.
    I64(i64),
    /// `Float64`.
    F64(f64),
    /// `Boolean`.
    Bool(bool),
    /// `Utf8`.
    Str(&'a str),
}

/// Names of the lead columns, in order.
pub const LEAD_COLUMNS: [&str; 16] = {
    let mut out = [""; 16];
    let mut i = 0;
    while i < 16 {
        out[i] = Lead::ALL[i].name();
        i += 1;
    }
    out
};

/// The split column (train / val / test), after the axes.
pub const SPLIT_COLUMN: &str = "split";

/// Columns left out of value comparisons: they measure the machine, not the case.
pub const VOLATILE_COLUMNS: [&str; 1] = ["wall_s"];

fn arrow_type(t: ColumnType) -> DataType {
    match t {
        ColumnType::Float64 => DataType::Float64,
        ColumnType::Int64 => DataType::Int64,
        ColumnType::Utf8 => DataType::Utf8,
        ColumnType::Boolean => DataType::Boolean,
    }
}

fn meta(pairs: &[(&str, String)]) -> HashMap<String, String> {
    pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
}

/// The table a part belongs to, as its `gearsim.table` metadata says.
pub const TABLE_CASES: &str = "cases";
/// See [`TABLE_CASES`].
pub const TABLE_WAVEFORMS: &str = "waveforms";

/// How waveforms are cut into windows.
#[derive(Debug, Clone)]
struct Windowed {
    len: usize,
    hop: usize,
    n: usize,
    start_s: f64,
    rate_hz: f64,
    sweep: Arc<Sweep>,
}

/// The lead columns a window row repeats from its case.
const WINDOW_LEADS: [Lead; 6] = [
    Lead::SimId,
    Lead::Healthy,
    Lead::FaultKind,
    Lead::FaultGear,
    Lead::FaultTooth,
    Lead::FaultSeverity,
];

/// `window_index` column of a windowed waveforms table.
pub const WINDOW_INDEX: &str = "window_index";
/// `t_start_s` column of a windowed waveforms table.
pub const WINDOW_START: &str = "t_start_s";

/// Schemas and metadata of a sweep's tables.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Cases table schema.
    pub cases: SchemaRef,
    /// Waveforms table schema, when the spec asks for waveforms.
    pub waves: Option<SchemaRef>,
    axis_types: Vec<ColumnType>,
    /// The `split` column, then one per `split_<scheme>` column: each case's side.
    splits: Arc<Vec<crate::spec::split::Sides>>,
    windowed: Option<Windowed>,
    n_features: usize,
    common: Vec<(String, String)>,
    wave_json: String,
}

impl Layout {
    /// The layout of `sweep`'s dataset.
    pub fn new(sweep: &Sweep) -> Layout {
        let mut fields: Vec<Field> = Lead::ALL.iter().map(|l| l.field()).collect();
        for a in &sweep.spec.axes {
            fields.push(Field::new(&a.name, arrow_type(a.ty), true).with_metadata(meta(&[
                ("gearsim.paths", a.paths.join(",")),
                ("unit", axis_unit_in(sweep, a)),
                (
                    "description",
                    if a.paths.is_empty() {
                        format!("sweep axis (label): `{}`, which sets no field", a.name)
                    } else {
                        format!("sweep axis (label): the value of `{}`", a.paths.join("`, `"))
                    },
                ),
            ])));
        }
        let split = sweep.split_spec();
        let scheme_splits = sweep.scheme_splits();
        let split_field = |name: &str, what: String| {
            Field::new(name, DataType::Utf8, true).with_metadata(meta(&[(
                "description",
                format!(
                    "train, val or test, null when left out (its unit on another side): {what} \
                     (docs/dataset.md, Splits)"
                ),
            )]))
        };
        fields.push(split_field(SPLIT_COLUMN, split.describe()));
        for (scheme, _) in &scheme_splits {
            let what = format!("scheme `{}`: holds out {}", scheme.name(), scheme.what());
            fields.push(split_field(&scheme.column(), what));
        }
        let label_fields = fields[Lead::ALL.len()..].to_vec();
        let sim = &sweep.spec.base.sim;
        for (name, unit) in &sweep.schema.feature_columns {
            fields.push(Field::new(name, DataType::Float64, true).with_metadata(meta(&[
                ("unit", unit.clone()),
                ("description", feature_description(name, sim.steady_start_s, sim.t_end_s)),
            ])));
        }
        let waves = sweep.spec.waveforms.as_ref().map(|w| {
            let mut f = vec![Lead::CaseIndex.field(), Lead::CaseId.field()];
            if w.window.is_some() {
                f.push(Field::new(WINDOW_INDEX, DataType::UInt32, false).with_metadata(meta(&[(
                    "description",
                    "window number within the case, from 0".to_string(),
                )])));
                f.push(Field::new(WINDOW_START, DataType::Float64, false).with_metadata(meta(&[
                    ("unit", "s".to_string()),
                    ("description", "simulated time of the window's first sample".to_string()),
                ])));
                // The case's labels, as in the cases table: a window needs no join.
                f.extend(WINDOW_LEADS.iter().map(|l| l.field()));
                f.extend(label_fields.iter().cloned());
            }
            let (count, what) = match w.windows() {
                Some((len, _, _)) => (len, "one window of"),
                None => (w.count(), "samples of"),
            };
            for (s, u) in w.signals.iter().zip(&sweep.schema.waveform_units) {
                let item = Arc::new(Field::new("item", DataType::Float32, true));
                f.push(Field::new(s, DataType::List(item), false).with_metadata(meta(&[
                    ("unit", u.clone()),
                    ("rate_hz", w.rate_hz.to_string()),
                    ("start_s", w.start_s.to_string()),
                    ("samples", count.to_string()),
                    (
                        "description",
                        format!(
                            "{what} signal `{s}` ({count} samples at {} Hz, docs/model.md)",
                            w.rate_hz
                        ),
                    ),
                ])));
            }
            f
        });
        let units: serde_json::Map<String, serde_json::Value> = sweep
            .schema
            .feature_columns
            .iter()
            .map(|(n, u)| (n.clone(), serde_json::Value::String(u.clone())))
            .collect();
        let units_json = serde_json::Value::Object(units);
        let common = vec![
            (keys::SPEC.to_string(), sweep.canonical_json.clone()),
            (keys::SPEC_HASH.to_string(), sweep.hash.clone()),
            (keys::BASE_CONFIG.to_string(), json(&sweep.spec.base)),
            (keys::VERSION.to_string(), GEARSIM_VERSION.to_string()),
            (keys::MODEL_VERSION.to_string(), sweep.spec.model_version.clone()),
            (keys::GIT_COMMIT.to_string(), GIT_COMMIT.to_string()),
            (keys::FEATURE_UNITS.to_string(), units_json.to_string()),
            (keys::AXES.to_string(), json(&sweep.spec.axes)),
        ];
        let schema_meta = |table: &str| -> HashMap<String, String> {
            let mut m: HashMap<String, String> = common.iter().cloned().collect();
            m.insert(keys::TABLE.to_string(), table.to_string());
            // pandas (>= 2.1) turns this key into `DataFrame.attrs`.
            let attrs = serde_json::json!({ "gearsim": {
                "name": sweep.spec.name,
                "table": table,
                "spec_hash": sweep.hash,
                "version": GEARSIM_VERSION,
                "model_version": sweep.spec.model_version,
                "git_commit": GIT_COMMIT,
                "feature_units": units_json,
            }});
            m.insert("PANDAS_ATTRS".to_string(), attrs.to_string());
            m
        };
        let cases = Arc::new(Schema::new_with_metadata(fields, schema_meta(TABLE_CASES)));
        let waves =
            waves.map(|f| Arc::new(Schema::new_with_metadata(f, schema_meta(TABLE_WAVEFORMS))));
        Layout {
            cases,
            waves,
            axis_types: sweep.spec.axes.iter().map(|a| a.ty).collect(),
            splits: Arc::new(
                std::iter::once(sweep.splits())
                    .chain(scheme_splits.into_iter().map(|(_, s)| s))
                    .collect(),
            ),
            windowed: sweep.spec.waveforms.as_ref().and_then(|w| {
                let (len, hop, n) = w.windows()?;
                Some(Windowed {
                    len,
                    hop,
                    n,
                    start_s: w.start_s,
                    rate_hz: w.rate_hz,
                    sweep: Arc::new(sweep.clone()),
                })
            }),
            n_features: sweep.schema.feature_columns.len(),
            common,
            wave_json: json(&sweep.spec.waveforms),
        }
    }

    /// File metadata for a part of `table` ([`TABLE_CASES`] or [`TABLE_WAVEFORMS`]) written by
    /// `shard`.
    pub fn key_values(&self, table: &str, shard: &str) -> Vec<KeyValue> {
        let mut kv: Vec<KeyValue> =
            self.common.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect();
        kv.push(KeyValue::new(keys::SHARD.to_string(), shard.to_string()));
        kv.push(KeyValue::new(keys::TABLE.to_string(), table.to_string()));
        if table == TABLE_WAVEFORMS {
            kv.push(KeyValue::new(keys::WAVEFORMS.to_string(), self.wave_json.clone()));
        }
        kv
    }

    /// Rows as a batch of the cases schema (in the given order).
    pub fn case_batch(&self, rows: &[CaseRow]) -> Result<RecordBatch, SweepError> {
        let n = rows.len();
        let mut cols: Vec<ArrayRef> = Lead::ALL.iter().map(|l| l.column(rows)).collect();
        for (k, ty) in self.axis_types.iter().enumerate() {
            let vals = rows.iter().map(|r| r.axes.get(k).and_then(|v| v.as_ref()));
            cols.push(axis_column(*ty, n, vals));
        }
        cols.extend(self.split_columns(rows.iter().map(|r| (r.index, 1))));
        for k in 0..self.n_features {
            let mut b = Float64Builder::with_capacity(n);
            for r in rows {
                b.append_option(r.features.as_ref().map(|f| f[k]));
            }
            cols.push(Arc::new(b.finish()));
        }
        RecordBatch::try_new(self.cases.clone(), cols)
            .map_err(|e| SweepError::data("cases batch", e))
    }

    /// Waveform rows as a batch of the waveforms schema (one row per window when windowed).
    pub fn wave_batch(&self, rows: &[WaveRow]) -> Result<RecordBatch, SweepError> {
        if let Some(w) = &self.windowed {
            return self.window_batch(w, rows);
        }
        let schema = self.waves.clone().expect("the spec has waveforms");
        let mut index = UInt64Builder::with_capacity(rows.len());
        let mut id = StringBuilder::new();
        let n_sig = schema.fields().len() - 2;
        let mut lists: Vec<ListBuilder<Float32Builder>> =
            (0..n_sig).map(|_| ListBuilder::new(Float32Builder::new())).collect();
        for r in rows {
            index.append_value(r.index);
            id.append_value(&r.id);
            for (b, w) in lists.iter_mut().zip(&r.waves) {
                b.values().append_slice(w);
                b.append(true);
            }
        }
        let mut cols: Vec<ArrayRef> = vec![Arc::new(index.finish()), Arc::new(id.finish())];
        cols.extend(lists.into_iter().map(|mut b| Arc::new(b.finish()) as ArrayRef));
        RecordBatch::try_new(schema, cols).map_err(|e| SweepError::data("waveforms batch", e))
    }
}

impl Layout {
    /// The `split` and `split_<scheme>` columns of rows given as (case index, how many rows
    /// of that case).
    fn split_columns(&self, rows: impl Iterator<Item = (u64, usize)> + Clone) -> Vec<ArrayRef> {
        self.splits
            .iter()
            .map(|sides| {
                let mut b = StringBuilder::new();
                for (index, times) in rows.clone() {
                    let side = sides.get(index as usize).copied().flatten();
                    let name = side.map(|k| crate::spec::split::SPLITS[k as usize]);
                    (0..times).for_each(|_| b.append_option(name));
                }
                Arc::new(b.finish()) as ArrayRef
            })
            .collect()
    }

    fn window_batch(&self, w: &Windowed, rows: &[WaveRow]) -> Result<RecordBatch, SweepError> {
        let schema = self.waves.clone().expect("the spec has waveforms");
        let total = rows.len() * w.n;
        let mut index = UInt64Builder::with_capacity(total);
        let mut id = StringBuilder::new();
        let mut win = UInt32Builder::with_capacity(total);
        let mut start = Float64Builder::with_capacity(total);
        // Each window repeats its case's labels: the case row as planned, once per window.
        let mut labels: Vec<CaseRow> = Vec::with_capacity(total);
        let n_sig = rows.first().map_or(0, |r| r.waves.len());
        let mut lists: Vec<ListBuilder<Float32Builder>> =
            (0..n_sig).map(|_| ListBuilder::new(Float32Builder::new())).collect();
        for r in rows {
            let plan = w.sweep.case_plan(r.index).map_err(|e| {
                SweepError::data("waveform windows batch", format!("case {}: {e}", r.index))
            })?;
            let row = CaseRow::of_plan(plan, 0.0);
            for j in 0..w.n {
                let from = j * w.hop;
                index.append_value(r.index);
                id.append_value(&r.id);
                win.append_value(j as u32);
                start.append_value(w.start_s + from as f64 / w.rate_hz);
                labels.push(row.clone());
                for (b, wave) in lists.iter_mut().zip(&r.waves) {
                    let to = (from + w.len).min(wave.len());
                    b.values().append_slice(&wave[from.min(to)..to]);
                    b.append(true);
                }
            }
        }
        let mut cols: Vec<ArrayRef> = vec![
            Arc::new(index.finish()),
            Arc::new(id.finish()),
            Arc::new(win.finish()),
            Arc::new(start.finish()),
        ];
        cols.extend(WINDOW_LEADS.iter().map(|l| l.column(&labels)));
        for (k, ty) in self.axis_types.iter().enumerate() {
            let vals = labels.iter().map(|r| r.axes.get(k).and_then(|v| v.as_ref()));
            cols.push(axis_column(*ty, total, vals));
        }
        cols.extend(self.split_columns(rows.iter().map(|r| (r.index, w.n))));
        if n_sig == 0 {
            let n = schema.fields().len() - cols.len();
            cols.extend(
                (0..n).map(|_| {
                    Arc::new(ListBuilder::new(Float32Builder::new()).finish()) as ArrayRef
                }),
            );
        }
        cols.extend(lists.into_iter().map(|mut b| Arc::new(b.finish()) as ArrayRef));
        RecordBatch::try_new(schema, cols)
            .map_err(|e| SweepError::data("waveform windows batch", e))
    }
}

/// An axis column of type `ty` from the rows' values (`None`: null).
fn axis_column<'a>(
    ty: ColumnType,
    n: usize,
    vals: impl Iterator<Item = Option<&'a Value>>,
) -> ArrayRef {
    match ty {
        ColumnType::Float64 => {
            let mut b = Float64Builder::with_capacity(n);
            vals.for_each(|v| b.append_option(v.and_then(Value::as_f64)));
            Arc::new(b.finish())
        }
        ColumnType::Int64 => {
            let mut b = Int64Builder::with_capacity(n);
            vals.for_each(|v| {
                b.append_option(v.and_then(|v| if let Value::Int(i) = v { Some(*i) } else { None }))
            });
            Arc::new(b.finish())
        }
        ColumnType::Utf8 => {
            let mut b = StringBuilder::new();
            vals.for_each(|v| {
                b.append_option(
                    v.and_then(|v| if let Value::Str(s) = v { Some(s.as_str()) } else { None }),
                )
            });
            Arc::new(b.finish())
        }
        ColumnType::Boolean => {
            let mut b = BooleanBuilder::with_capacity(n);
            vals.for_each(|v| {
                b.append_option(
                    v.and_then(|v| if let Value::Bool(x) = v { Some(*x) } else { None }),
                )
            });
            Arc::new(b.finish())
        }
    }
}

/// The unit of a well-known axis (docs/sweeps.md, "Axes"); `""` for a plain config path.
pub fn axis_unit(name: &str) -> &'static str {
    match name {
        "defect_size" | "restitution" => "-",
        "gap_m" | "coast_gap_m" => "m",
        "tooth_damping" => "N s/m",
        "hertz_k" => "N/m^n",
        "load_torque" | "load_random_rms" => "N m",
        "supply_omega_rad_s" => "rad/s",
        "noise_snr_db" => "dB",
        "shaft_beta" => "s",
        _ if name.ends_with("_m") => "m",
        _ if name.ends_with("_s") => "s",
        _ => "",
    }
}

/// The unit of axis `a` of `sweep`: a well-known axis's ([`axis_unit`]), or for a sensor
/// channel's `noise_rms` or `range` (`sensor.channels.N.noise_rms`) the unit of the signals the
/// channel names (m/s^2 for `housing_accel_*`), found among the feature columns' units.
pub fn axis_unit_in(sweep: &Sweep, a: &crate::spec::Axis) -> String {
    let known = axis_unit(&a.name);
    if !known.is_empty() {
        return known.to_string();
    }
    for p in &a.paths {
        let parts: Vec<&str> = p.split('.').collect();
        let ["sensor", "channels", i, "noise_rms" | "range"] = parts[..] else { continue };
        let Some(ch) = i.parse::<usize>().ok().and_then(|i| sweep.spec.sensor.channels.get(i))
        else {
            continue;
        };
        let unit = sweep.schema.feature_columns.iter().find_map(|(name, unit)| {
            let (signal, feature) = name.split_once("__")?;
            (feature == "rms" && gearsim_core::signals::glob_match(&ch.signals, signal))
                .then(|| unit.clone())
        });
        if let Some(u) = unit {
            return u;
        }
    }
    String::new()
}

/// The `description` of a feature column `<signal>__<feature>` (or `quality__...`).
fn feature_description(name: &str, from_s: f64, to_s: f64) -> String {
    let plain = name.strip_prefix(crate::exec::QUALITY_PREFIX);
    let (signal, feature) = plain.unwrap_or(name).split_once("__").unwrap_or((name, ""));
    match plain {
        Some(_) => format!(
            "quality (bookkeeping, not a feature): `{feature}` of the computation on signal `{signal}` over [{from_s}, {to_s}] s"
        ),
        None => format!(
            "feature `{feature}` of signal `{signal}` over the steady-state window [{from_s}, {to_s}] s (docs/features.md)"
        ),
    }
}

/// JSON text of a value that always serialises.
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("serialises")
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearsim_core::model::faults::FaultLabels;

    /// Each lead column's cell is of the Arrow type it declares (null only where nullable),
    /// and setting every stored column of an empty row from another row's cells gives that row
    /// back: the description the batches and the journal share is complete.
    /// A sensor channel's noise axis has the unit of the channel's signals, the SNR axis dB.
    #[test]
    fn channel_axes_carry_the_unit_of_their_signals() {
        let text = "name = \"u\"\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\n\
             [sensor]\nrate_hz = 20000\nchannels = [{ signals = \"housing_accel_*\", noise_rms = 0.5 }, \
             { signals = \"motor_torque\", range = 100.0 }]\n\
             [[design]]\nkind = \"grid\"\naxes.\"sensor.channels.0.noise_rms\" = [0.1, 0.5]\n\
             axes.\"sensor.channels.1.range\" = [50.0, 100.0]\naxes.noise_snr_db = [20.0, 40.0]\n";
        let sweep = Sweep::parse(text, "t.toml", std::path::Path::new("."), "t").unwrap();
        let units: Vec<String> = sweep.spec.axes.iter().map(|a| axis_unit_in(&sweep, a)).collect();
        assert_eq!(units, ["m/s^2", "N m", "dB"]);
        let layout = Layout::new(&sweep);
        let f = layout.cases.field_with_name("sensor.channels.0.noise_rms").unwrap();
        assert_eq!(f.metadata().get("unit").map(String::as_str), Some("m/s^2"));
    }

    #[test]
    fn lead_cells_match_their_types_and_rebuild_the_row() {
        let full = CaseRow {
            index: 3,
            id: "id".into(),
            sim_id: "sim".into(),
            labels: FaultLabels {
                kind: Some("crack".into()),
                gear: Some("gear3".into()),
                tooth: Some(7),
                severity: Some(0.5),
            },
            status: Status::Diverged,
            error: Some("e".into()),
            wall_s: 1.5,
            seed: 9,
            repeat: 2,
            diverged: Some(Divergence { time_s: 0.1, step: 4, location: "x".into() }),
            axes: Vec::new(),
            features: None,
        };
        let empty = CaseRow {
            labels: FaultLabels::default(),
            status: Status::Ok,
            error: None,
            diverged: None,
            ..full.clone()
        };
        for row in [&full, &empty] {
            let mut back = CaseRow {
                index: 0,
                id: String::new(),
                sim_id: String::new(),
                labels: FaultLabels { kind: Some("?".into()), ..Default::default() },
                status: Status::Failed,
                error: Some("?".into()),
                wall_s: 0.0,
                seed: 0,
                repeat: 0,
                diverged: None,
                axes: Vec::new(),
                features: None,
            };
            for lead in Lead::ALL {
                let cell = lead.cell(row);
                let (ty, nullable) = lead.data_type();
                let of_type = match cell {
                    Cell::Null => nullable,
                    Cell::U64(_) => ty == DataType::UInt64,
                    Cell::U32(_) => ty == DataType::UInt32,
                    Cell::I64(_) => ty == DataType::Int64,
                    Cell::F64(_) => ty == DataType::Float64,
                    Cell::Bool(_) => ty == DataType::Boolean,
                    Cell::Str(_) => ty == DataType::Utf8,
                };
                assert!(of_type, "{}: {cell:?} is not a {ty:?}", lead.name());
                if !lead.derived() {
                    lead.set(&mut back, cell).unwrap_or_else(|| panic!("{}", lead.name()));
                }
            }
            assert_eq!(&back, row);
        }
    }
}
