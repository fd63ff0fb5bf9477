//! The top-level keys (`name`, `description`, `master_seed`, `repeats`) and `[run]`, the
//! execution settings, which are not part of the spec hash and may change on `--resume`.

use serde::{Deserialize, Serialize};
use toml::de::DeTable;

use super::raw::{self, Cx, Node};
use crate::error::SpecError;

/// Most noise repeats of one parameter point.
pub const MAX_REPEATS: i64 = 1_000_000;

/// Execution settings (`[run]`): they change how a sweep runs, not what it computes, so they
/// are not part of the spec hash and may change between a run and its resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSettings {
    /// Wall-time limit of one case, s; a case over it becomes a `timeout` row. Default: none.
    pub case_timeout_s: Option<f64>,
    /// Cases per row group of the Parquet parts. Default 256.
    pub row_group_cases: usize,
    /// Cases per part file: the writer closes a part after this many. Default 4096.
    pub rows_per_part: usize,
    /// Longest time a finished case waits before its part file is closed, s. Default 600.
    pub part_interval_s: f64,
    /// Warning codes not to print (`base-pitch-mismatch`, ...): known, accepted warnings.
    pub allow_warnings: Vec<String>,
    /// Most memory the shard's cases may need at once, GB (default: what the machine has).
    pub memory_limit_gb: Option<f64>,
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            case_timeout_s: None,
            row_group_cases: 256,
            rows_per_part: 4096,
            part_interval_s: 600.0,
            allow_warnings: Vec::new(),
            memory_limit_gb: None,
        }
    }
}

/// The keys a spec may have at the top level.
pub(crate) const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "master_seed",
    "repeats",
    "base",
    "sim",
    "features",
    "sensor",
    "waveforms",
    "split",
    "baseline",
    "run",
    "design",
];

/// The top-level scalars.
pub(crate) struct Top {
    pub name: Option<String>,
    pub description: String,
    pub master_seed: u64,
    pub repeats: u32,
}

/// Reads the top-level scalars; the tables are read by their own modules.
pub(crate) fn top(cx: &Cx<'_>, doc: &DeTable<'_>) -> Result<Top, SpecError> {
    raw::check_keys(cx, doc, "", TOP_KEYS)?;
    let name = raw::get(doc, "name").map(|(_, v)| raw::string(cx, v, "name")).transpose()?;
    let description = raw::get(doc, "description")
        .map(|(_, v)| raw::string(cx, v, "description"))
        .transpose()?
        .unwrap_or("");
    let master_seed = match raw::get(doc, "master_seed") {
        None => 0,
        Some((_, v)) => raw::int_in(cx, v, "master_seed", 0..=i64::MAX)? as u64,
    };
    let repeats = match raw::get(doc, "repeats") {
        None => 1,
        Some((_, v)) => raw::int_in(cx, v, "repeats", 1..=MAX_REPEATS)? as u32,
    };
    Ok(Top {
        name: name.map(str::to_string),
        description: description.to_string(),
        master_seed,
        repeats,
    })
}

/// Reads `[run]`, each key with its own type and range.
pub(crate) fn run(cx: &Cx<'_>, node: Option<&Node<'_>>) -> Result<RunSettings, SpecError> {
    let mut r = RunSettings::default();
    let Some(node) = node else { return Ok(r) };
    let t = raw::table(cx, node, "run", "a table: [run]")?;
    raw::check_keys(
        cx,
        t,
        "run",
        &[
            "case_timeout_s",
            "row_group_cases",
            "rows_per_part",
            "part_interval_s",
            "allow_warnings",
            "memory_limit_gb",
        ],
    )?;
    let positive = |key: &str, v: &Node<'_>| -> Result<f64, SpecError> {
        let f = format!("run.{key}");
        let x = raw::number(cx, v, &f)?;
        if x > 0.0 {
            Ok(x)
        } else {
            let unit = if key.ends_with("_gb") { "gigabytes" } else { "seconds" };
            Err(cx.at(v, &f, format!("{x}: must be a number of {unit} > 0")))
        }
    };
    for (k, v) in t.iter() {
        let key = k.get_ref().as_ref();
        let f = format!("run.{key}");
        match key {
            "case_timeout_s" => r.case_timeout_s = Some(positive(key, v)?),
            "part_interval_s" => r.part_interval_s = positive(key, v)?,
            "row_group_cases" => {
                r.row_group_cases = raw::int_in(cx, v, &f, 1..=1_000_000)? as usize
            }
            "rows_per_part" => r.rows_per_part = raw::int_in(cx, v, &f, 1..=100_000_000)? as usize,
            "memory_limit_gb" => r.memory_limit_gb = Some(positive(key, v)?),
            "allow_warnings" => {
                for (i, item) in raw::array(cx, v, &f)?.iter().enumerate() {
                    let code = raw::string(cx, item, &format!("{f}.{i}"))?;
                    check_warning_code(code).map_err(|e| cx.at(item, &format!("{f}.{i}"), e))?;
                    r.allow_warnings.push(code.to_string());
                }
            }
            _ => unreachable!("keys checked above"),
        }
    }
    Ok(r)
}

/// Checks that `code` names a warning (of the model or of the sweep), listing them if not.
pub fn check_warning_code(code: &str) -> Result<(), String> {
    let known: Vec<&str> = gearsim_core::model::WARNING_CODES
        .iter()
        .chain(super::SWEEP_WARNING_CODES)
        .map(|(c, _)| *c)
        .collect();
    if known.contains(&code) {
        Ok(())
    } else {
        Err(format!("unknown warning code `{code}`; codes are: {}", known.join(", ")))
    }
}
