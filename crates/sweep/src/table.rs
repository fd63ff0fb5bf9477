//! The cases table read back into memory, column by column, for reports: what a dataset holds
//! so far (its finished parts; rows still in a running sweep's journal are not read), with the
//! spec and the runs recorded in the shard manifests.

use std::collections::BTreeMap;
use std::path::Path;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type, UInt64Type};
use arrow_array::{Array, ArrayRef};
use arrow_schema::DataType;

use crate::dataset::manifest::RunRecord;
use crate::dataset::parts::open_part;
use crate::dataset::schema::{LEAD_COLUMNS, SPLIT_COLUMN};
use crate::dataset::{DatasetDir, Table};
use crate::error::SweepError;
use crate::exec::is_quality_column;
use crate::spec::Sweep;

/// One axis column: its values as labels, and as numbers when they are numbers.
#[derive(Debug, Clone)]
pub struct AxisColumn {
    /// Axis name.
    pub name: String,
    /// Value of each row as text (`None`: the base value).
    pub labels: Vec<Option<String>>,
    /// Value of each row as a number (`None`: not a number, or the base value).
    pub numbers: Vec<Option<f64>>,
}

/// One feature column (NaN where null or undefined).
#[derive(Debug, Clone)]
pub struct FeatureColumn {
    /// Column name, `<signal>__<feature>`.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Values.
    pub values: Vec<f64>,
}

/// The cases table of a dataset, in case order.
#[derive(Debug, Clone)]
pub struct CaseTable {
    /// The sweep (from `_spec.json`).
    pub sweep: Sweep,
    /// Case indices.
    pub index: Vec<u64>,
    /// Statuses (`ok`, `failed`, ...).
    pub status: Vec<String>,
    /// Error messages.
    pub error: Vec<Option<String>>,
    /// Wall time per case, s.
    pub wall_s: Vec<f64>,
    /// `split` per case (empty for datasets without the column).
    pub split: Vec<String>,
    /// `sim_id` per case: cases that share it come from one simulated run.
    pub sim_id: Vec<String>,
    /// `healthy` per case (empty for datasets written before the typed labels).
    pub healthy: Vec<Option<bool>>,
    /// `fault_kind` per case (null when healthy).
    pub fault_kind: Vec<Option<String>>,
    /// `fault_severity` per case, in its kind's measure (null when healthy).
    pub fault_severity: Vec<Option<f64>>,
    /// Axis columns, in spec order.
    pub axes: Vec<AxisColumn>,
    /// Feature columns (quality columns left out).
    pub features: Vec<FeatureColumn>,
    /// The runs the shard manifests record.
    pub runs: Vec<(String, RunRecord)>,
    /// Part files read.
    pub parts: usize,
    /// Parts left out because they failed their check (`--skip-damaged`): path and why.
    pub skipped: Vec<(std::path::PathBuf, String)>,
}

fn f64s(a: &ArrayRef) -> Vec<Option<f64>> {
    match a.data_type() {
        DataType::Float64 => a.as_primitive::<Float64Type>().iter().collect(),
        DataType::Int64 => {
            a.as_primitive::<Int64Type>().iter().map(|v| v.map(|x| x as f64)).collect()
        }
        DataType::UInt64 => {
            a.as_primitive::<UInt64Type>().iter().map(|v| v.map(|x| x as f64)).collect()
        }
        _ => vec![None; a.len()],
    }
}

fn labels(a: &ArrayRef) -> Vec<Option<String>> {
    match a.data_type() {
        DataType::Utf8 => a.as_string::<i32>().iter().map(|v| v.map(str::to_string)).collect(),
        DataType::Boolean => a.as_boolean().iter().map(|v| v.map(|b| b.to_string())).collect(),
        _ => f64s(a).into_iter().map(|v| v.map(|x| format!("{x}"))).collect(),
    }
}

impl CaseTable {
    /// Reads the dataset at `dir`, refusing it if a part fails its check
    /// ([`SweepError::Damaged`]).
    pub fn load(dir: &Path) -> Result<CaseTable, SweepError> {
        Self::load_with(dir, false)
    }

    /// Reads the dataset at `dir` through the one read path: its spec checked against its
    /// hash, every part against its recorded digest ([`DatasetDir::check_source`]), only
    /// regular files opened. With `skip_damaged`, damaged parts are left out and listed in
    /// [`CaseTable::skipped`]; otherwise a damaged part refuses the dataset.
    pub fn load_with(dir: &Path, skip_damaged: bool) -> Result<CaseTable, SweepError> {
        let d = DatasetDir::new(dir);
        let sweep = d.load_sweep()?;
        let damaged = d.check_source(skip_damaged, "--skip-damaged")?;
        let axis_names: Vec<String> = sweep.spec.axes.iter().map(|a| a.name.clone()).collect();
        let mut t = CaseTable {
            sweep,
            index: Vec::new(),
            status: Vec::new(),
            error: Vec::new(),
            wall_s: Vec::new(),
            split: Vec::new(),
            sim_id: Vec::new(),
            healthy: Vec::new(),
            fault_kind: Vec::new(),
            fault_severity: Vec::new(),
            axes: axis_names
                .iter()
                .map(|n| AxisColumn { name: n.clone(), labels: Vec::new(), numbers: Vec::new() })
                .collect(),
            features: Vec::new(),
            runs: Vec::new(),
            parts: 0,
            skipped: damaged.iter().map(|x| (x.path.clone(), x.reason.clone())).collect(),
        };
        let skip: Vec<std::path::PathBuf> = damaged.into_iter().map(|x| x.path).collect();
        let mut rows: Vec<(u64, usize, usize)> = Vec::new(); // (case index, batch, row)
        let mut batches = Vec::new();
        for p in d.parts(Table::Cases)?.into_iter().filter(|p| !skip.contains(&p.path)) {
            let reader = open_part(&p.path)?
                .with_batch_size(8192)
                .build()
                .map_err(|e| SweepError::data(&p.path, e))?;
            t.parts += 1;
            for b in reader {
                let b = b.map_err(|e| SweepError::data(&p.path, e))?;
                let idx = b.column(0).as_primitive::<UInt64Type>();
                for r in 0..b.num_rows() {
                    rows.push((idx.value(r), batches.len(), r));
                }
                batches.push(b);
            }
        }
        rows.sort();
        rows.dedup_by_key(|r| r.0);
        let Some(first) = batches.first() else { return Ok(t) };
        let schema = first.schema();
        let col = |name: &str| schema.index_of(name).ok();
        let pick =
            |c: usize| -> Vec<ArrayRef> { batches.iter().map(|b| b.column(c).clone()).collect() };
        let gather_f = |c: usize| -> Vec<Option<f64>> {
            let cols: Vec<Vec<Option<f64>>> = pick(c).iter().map(f64s).collect();
            rows.iter().map(|&(_, b, r)| cols[b][r]).collect()
        };
        let gather_s = |c: usize| -> Vec<Option<String>> {
            let cols: Vec<Vec<Option<String>>> = pick(c).iter().map(labels).collect();
            rows.iter().map(|&(_, b, r)| cols[b][r].clone()).collect()
        };
        t.index = rows.iter().map(|r| r.0).collect();
        if let Some(c) = col("status") {
            t.status = gather_s(c).into_iter().map(Option::unwrap_or_default).collect();
        }
        if let Some(c) = col("error") {
            t.error = gather_s(c);
        }
        if let Some(c) = col("wall_s") {
            t.wall_s = gather_f(c).into_iter().map(|v| v.unwrap_or(f64::NAN)).collect();
        }
        if let Some(c) = col(SPLIT_COLUMN) {
            t.split = gather_s(c).into_iter().map(Option::unwrap_or_default).collect();
        }
        if let Some(c) = col("sim_id") {
            t.sim_id = gather_s(c).into_iter().map(Option::unwrap_or_default).collect();
        }
        if let Some(c) = col("healthy") {
            t.healthy = gather_s(c).into_iter().map(|v| v.map(|b| b == "true")).collect();
        }
        if let Some(c) = col("fault_kind") {
            t.fault_kind = gather_s(c);
        }
        if let Some(c) = col("fault_severity") {
            t.fault_severity = gather_f(c);
        }
        for a in &mut t.axes {
            if let Some(c) = col(&a.name) {
                a.labels = gather_s(c);
                a.numbers = gather_f(c);
            }
        }
        for (k, f) in schema.fields().iter().enumerate() {
            let n = f.name();
            if LEAD_COLUMNS.contains(&n.as_str())
                || axis_names.contains(n)
                || n == SPLIT_COLUMN
                || is_quality_column(n)
                || *f.data_type() != DataType::Float64
            {
                continue;
            }
            t.features.push(FeatureColumn {
                name: n.clone(),
                unit: f.metadata().get("unit").cloned().unwrap_or_default(),
                values: gather_f(k).into_iter().map(|v| v.unwrap_or(f64::NAN)).collect(),
            });
        }
        if let Ok(rd) = std::fs::read_dir(d.shards_dir()) {
            let mut labels: Vec<String> = rd
                .flatten()
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.strip_suffix(".json").filter(|_| !n.starts_with('.')).map(str::to_string)
                })
                .collect();
            labels.sort();
            for l in labels {
                if let Ok(Some(m)) = d.read_shard_manifest(&l) {
                    t.runs.extend(m.runs.into_iter().map(|r| (m.shard.clone(), r)));
                }
            }
        }
        Ok(t)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether no case is present.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Cases per status.
    pub fn status_counts(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for s in &self.status {
            *m.entry(s.clone()).or_default() += 1;
        }
        m
    }
}
