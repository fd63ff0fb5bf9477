//! The baseline view: `DIR.baseline/cases.parquet`, every case row of a complete dataset with
//! its baseline-aware columns appended (NA4\*, FM4\*, and a z-score of every measured feature
//! against the case's unit's healthy history: `gearsim_core::features::baseline`).
//!
//! Written with the split views, when every case has its row and the spec has `[baseline]`:
//! the history of a unit is complete only then, and a column computed from part of it would
//! change as the rest arrives. It is a pure function of the case rows and the spec (the
//! history in case order, the unit from the plan), so every writer that finds the dataset
//! complete writes the same bytes of data; it lives beside `DIR` for the reason the split views
//! do (a `DIR/**/*.parquet` glob would count every case twice).
//!
//! A healthy record's columns are computed against the *other* healthy records of its unit
//! (`BaselineAccumulator::without`): judged against a history that holds itself it would look
//! more normal than a new healthy measurement of that machine does, and a classifier trained
//! on it would learn that difference.

use std::collections::HashMap;
use std::fs;
use std::path::PathBuf;
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use gearsim_core::features::baseline::{BaselineAccumulator, BaselinePlan, BaselineStats};

use super::dir::DatasetDir;
use super::schema::{Lead, TABLE_CASES};
use crate::error::SweepError;
use crate::spec::{BaselineSpec, Sweep};

/// The file name of the view inside `DIR.baseline/`.
pub const FILE: &str = "cases.parquet";

/// The column that counts the healthy records a row's history holds.
pub const RECORDS_COLUMN: &str = "baseline_records";

/// `DIR.baseline`, the sibling of the dataset's root.
pub fn baseline_root(dir: &DatasetDir) -> PathBuf {
    super::dir::sibling(dir.root(), "baseline")
}

/// `DIR.baseline/cases.parquet`.
pub fn baseline_path(dir: &DatasetDir) -> PathBuf {
    baseline_root(dir).join(FILE)
}

/// Removes the view's file (and its folder when left empty), nothing else.
pub(super) fn remove(dir: &DatasetDir) -> Result<(), SweepError> {
    let path = baseline_path(dir);
    if fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
        fs::remove_file(&path).map_err(|e| SweepError::io(&path, e))?;
    }
    let _ = fs::remove_dir(baseline_root(dir));
    Ok(())
}

/// `rows` (every case row, sorted by case index) with the baseline columns appended: the
/// history of each unit is its healthy `ok` rows in case order. Rows that are not `ok` get
/// nulls; a row whose history (without itself) has fewer than `min_records` records gets
/// NaN in every baseline column and its count in [`RECORDS_COLUMN`].
pub fn baseline_table(
    sweep: &Sweep,
    spec: &BaselineSpec,
    rows: &RecordBatch,
) -> Result<RecordBatch, String> {
    let measured: Vec<(String, String)> = sweep
        .schema
        .feature_columns
        .iter()
        .filter(|(n, _)| !n.starts_with("quality__"))
        .cloned()
        .collect();
    let plan = BaselinePlan::new(&measured);
    let column = |name: &str| {
        rows.column_by_name(name).ok_or_else(|| format!("the case rows have no column `{name}`"))
    };
    let values: Vec<&Float64Array> = measured
        .iter()
        .map(|(n, _)| column(n).map(|c| c.as_primitive::<Float64Type>()))
        .collect::<Result<_, _>>()?;
    let index = column(Lead::CaseIndex.name())?.as_primitive::<UInt64Type>();
    let healthy = column(Lead::Healthy.name())?.as_boolean();
    let status = column(Lead::Status.name())?.as_string::<i32>();
    let n = rows.num_rows();
    let ok: Vec<bool> = (0..n).map(|r| status.value(r) == "ok").collect();
    let record = |r: usize| -> Vec<f64> {
        values.iter().map(|c| if c.is_null(r) { f64::NAN } else { c.value(r) }).collect()
    };

    // Each unit's history, pushed in case order (the rows are sorted by case index).
    let units = sweep.unit_keys(index.values());
    let mut history: HashMap<&str, (BaselineAccumulator, Vec<usize>)> = HashMap::new();
    for r in (0..n).filter(|&r| ok[r] && healthy.value(r)) {
        let (acc, rows) = history
            .entry(units[r].as_str())
            .or_insert_with(|| (BaselineAccumulator::new(measured.len()), Vec::new()));
        acc.push(&record(r)).map_err(|e| e.to_string())?;
        rows.push(r);
    }
    let level = Level::new(sweep, spec, index, &ok);

    let width = plan.columns().len();
    let mut out: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(n); width];
    let mut counts = Vec::with_capacity(n);
    let mut scratch = Vec::with_capacity(width);
    // The stats of a unit's whole history serve all its faulty rows: computed once.
    let mut whole: HashMap<&str, Option<BaselineStats>> = HashMap::new();
    for r in 0..n {
        if !ok[r] {
            counts.push(None);
            out.iter_mut().for_each(|c| c.push(None));
            continue;
        }
        let x = record(r);
        let stats = match history.get(units[r].as_str()) {
            None => {
                counts.push(Some(0));
                None
            }
            Some((acc, rows)) => {
                // A healthy row's history is the others; a faulty row's, the whole.
                let rest = if healthy.value(r) {
                    Some(acc.without(&x).map_err(|e| e.to_string())?)
                } else {
                    None
                };
                let records = rest.as_ref().map_or(acc.records(), BaselineAccumulator::records);
                counts.push(Some(records as u32));
                let stats = if records < spec.min_records as usize {
                    None
                } else if let Some(rest) = &rest {
                    Some(rest.finish().map_err(|e| e.to_string())?)
                } else {
                    whole.entry(units[r].as_str()).or_insert_with(|| acc.finish().ok()).clone()
                };
                match (stats, &level) {
                    (Some(mut s), Some(level)) => {
                        s.mean = level.mean(r, rows, &record);
                        Some(s)
                    }
                    (s, _) => s,
                }
            }
        };
        match stats {
            Some(s) => plan.normalise(&s, &x, &mut scratch).map_err(|e| e.to_string())?,
            None => {
                scratch.clear();
                scratch.resize(width, f64::NAN);
            }
        }
        for (c, v) in out.iter_mut().zip(&scratch) {
            c.push(Some(*v));
        }
    }

    let mut fields: Vec<Arc<Field>> = rows.schema().fields().iter().cloned().collect();
    let mut arrays: Vec<ArrayRef> = rows.columns().to_vec();
    let described = |name: &str, data: DataType, what: String| {
        let meta = [("description".to_string(), what), ("unit".to_string(), "-".to_string())];
        Arc::new(Field::new(name, data, true).with_metadata(HashMap::from(meta)))
    };
    fields.push(described(
        RECORDS_COLUMN,
        DataType::UInt32,
        format!(
            "healthy ok records of the case's unit its baseline columns are computed from (the \
             case itself left out); NaN columns below {} records; null when not ok",
            spec.min_records
        ),
    ));
    arrays.push(Arc::new(UInt32Array::from(counts)));
    for ((name, _), col) in plan.columns().iter().zip(out) {
        let what = if let Some(base) = name.strip_suffix("_base_z") {
            format!(
                "`{base}` as a z-score against the healthy history of the case's unit \
                 ((x - mean) / sample std); NaN without a spread"
            )
        } else {
            format!(
                "`{}` with the denominator of the unit's healthy history (Decker 2002: the \
                 mean variance of its healthy records, M' > 1)",
                name.trim_end_matches("_star")
            )
        };
        fields.push(described(name, DataType::Float64, what));
        arrays.push(Arc::new(Float64Array::from(col)));
    }
    let schema = Arc::new(Schema::new_with_metadata(fields, rows.schema().metadata().clone()));
    RecordBatch::try_new(schema, arrays).map_err(|e| e.to_string())
}

/// The level of a case against the healthy records nearest to it in the operating condition
/// (`[baseline] condition`): each axis scaled by its range over the dataset's ok rows, so a
/// load in N m and a speed in rad/s weigh alike; ties go to the earlier case.
struct Level {
    /// Per row, its condition values over their axes' ranges.
    at: Vec<Vec<f64>>,
    neighbours: usize,
}

impl Level {
    fn new(
        sweep: &Sweep,
        spec: &BaselineSpec,
        index: &arrow_array::UInt64Array,
        ok: &[bool],
    ) -> Option<Level> {
        if spec.condition.is_empty() {
            return None;
        }
        let mut at = sweep.axis_numbers(index.values(), &spec.condition);
        for k in 0..spec.condition.len() {
            let live = || at.iter().zip(ok).filter(|(_, o)| **o).map(|(v, _)| v[k]);
            let (lo, hi) = live()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
            let span = if hi > lo { hi - lo } else { 1.0 };
            at.iter_mut().for_each(|v| v[k] /= span);
        }
        Some(Level { at, neighbours: spec.neighbours as usize })
    }

    /// The mean of the `neighbours` rows of `healthy` (other than `r`) nearest to row `r`.
    fn mean(&self, r: usize, healthy: &[usize], record: &dyn Fn(usize) -> Vec<f64>) -> Vec<f64> {
        let dist = |j: usize| -> f64 {
            self.at[r].iter().zip(&self.at[j]).map(|(a, b)| (a - b) * (a - b)).sum()
        };
        let mut near: Vec<(f64, usize)> =
            healthy.iter().filter(|&&j| j != r).map(|&j| (dist(j), j)).collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut acc = BaselineAccumulator::new(record(r).len());
        for &(_, j) in near.iter().take(self.neighbours) {
            acc.push(&record(j)).expect("rows of one table have one width");
        }
        acc.means()
    }
}

/// Writes the view for a complete dataset's `rows` when the spec has `[baseline]` (and
/// removes a stale one when it has not); returns the rows written.
pub(super) fn write(
    dir: &DatasetDir,
    sweep: &Sweep,
    rows: &RecordBatch,
    layout: &super::schema::Layout,
) -> Result<Option<usize>, SweepError> {
    let Some(spec) = &sweep.spec.baseline else {
        remove(dir)?;
        return Ok(None);
    };
    let path = baseline_path(dir);
    let table = baseline_table(sweep, spec, rows).map_err(|m| SweepError::data(&path, m))?;
    crate::safe_io::ensure_dir(&baseline_root(dir))?;
    super::views::write_view(
        &path,
        layout.key_values(TABLE_CASES, "baseline"),
        &table,
        sweep.run.row_group_cases,
    )?;
    Ok(Some(table.num_rows()))
}
