//! `[baseline]`: each unit's healthy history, and the baseline-aware columns computed from it
//! once the dataset is complete (`DIR.baseline/`, `crate::dataset::baseline`).
//!
//! The history of a unit is the study's own healthy records of that unit (the `healthy` label,
//! status `ok`), so it is taken at conditions drawn as the study's are and with each record's
//! own sensor noise. A healthy record is never judged against itself: its columns use the
//! unit's other healthy records, as a new healthy measurement of that machine would be.
//! With `condition`, a case's level is that of the healthy records nearest to it in those axes
//! (a machine's signature moves with its load by more than a small fault moves it); the spread
//! stays the whole history's.

use serde::{Deserialize, Serialize};

use super::Axis;
use super::raw::{self, Cx, Node};
use super::split::AxisRoles;
use crate::error::SpecError;
use crate::value::ColumnType;

/// Fewest healthy records a unit's history may be asked to have: a spread needs two.
pub const MIN_RECORDS_FLOOR: u32 = gearsim_core::features::baseline::MIN_RECORDS as u32;

/// Default of `min_records`.
pub const DEFAULT_MIN_RECORDS: u32 = 3;

/// Most `neighbours` a spec may ask for.
pub const MAX_NEIGHBOURS: u32 = 1000;

/// The `[baseline]` table.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineSpec {
    /// Healthy records (other than the case itself) a unit's history needs; a case of a unit
    /// with fewer gets NaN baseline columns.
    pub min_records: u32,
    /// Axes of the operating condition (numeric) by which a case's level is taken from the
    /// healthy records nearest to it; empty: the level is the whole history's mean.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub condition: Vec<String>,
    /// With `condition`: how many of the nearest healthy records give the level (their mean);
    /// the spread is always the whole history's.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub neighbours: u32,
}

fn one() -> u32 {
    1
}

fn is_one(n: &u32) -> bool {
    *n == 1
}

impl Default for BaselineSpec {
    fn default() -> Self {
        Self { min_records: DEFAULT_MIN_RECORDS, condition: Vec::new(), neighbours: 1 }
    }
}

/// Reads `[baseline]` against the spec's axes (a condition must be one of them, numeric, and
/// neither the unit nor a defect).
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: &Node<'_>,
    axes: &[Axis],
) -> Result<BaselineSpec, SpecError> {
    let t = raw::table(cx, node, "baseline", "a table: [baseline]")?;
    raw::check_keys(cx, t, "baseline", &["min_records", "condition", "neighbours"])?;
    let mut spec = BaselineSpec::default();
    if let Some((_, v)) = raw::get(t, "condition") {
        let names = raw::strings(cx, v, "baseline.condition")?;
        let roles = AxisRoles::of(axes);
        for (i, name) in names.iter().enumerate() {
            let field = format!("baseline.condition.{i}");
            let k = axes.iter().position(|a| &a.name == name);
            let numeric = |k: usize| matches!(axes[k].ty, ColumnType::Float64 | ColumnType::Int64);
            let why = match k {
                None => Some(format!(
                    "`{name}` is not an axis of the spec ({})",
                    if axes.is_empty() {
                        "it has none".to_string()
                    } else {
                        axes.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ")
                    }
                )),
                Some(k) if !numeric(k) => {
                    Some(format!("`{name}` is not numeric: a condition needs a distance"))
                }
                Some(k) if roles.unit.contains(&k) => {
                    Some(format!("`{name}` names the unit, not its operating condition"))
                }
                Some(k) if roles.fault.contains(&k) => {
                    Some(format!("`{name}` sets a defect, not the operating condition"))
                }
                Some(_) if names[..i].contains(name) => Some(format!("`{name}` is listed twice")),
                Some(_) => None,
            };
            if let Some(why) = why {
                return Err(cx.at(v, &field, why));
            }
        }
        spec.condition = names;
    }
    if let Some((_, v)) = raw::get(t, "neighbours") {
        let n = raw::int(cx, v, "baseline.neighbours")?;
        if spec.condition.is_empty() {
            return Err(cx.at(
                v,
                "baseline.neighbours",
                "needs `condition`: the neighbours are the nearest in the condition".to_string(),
            ));
        }
        if n < 1 || n > i64::from(MAX_NEIGHBOURS) {
            return Err(cx.at(
                v,
                "baseline.neighbours",
                format!("{n}: must be an integer in [1, {MAX_NEIGHBOURS}]"),
            ));
        }
        spec.neighbours = n as u32;
    }
    if let Some((_, v)) = raw::get(t, "min_records") {
        let n = raw::int(cx, v, "baseline.min_records")?;
        let max = 1_000_000;
        if n < i64::from(MIN_RECORDS_FLOOR) || n > max {
            return Err(cx.at(
                v,
                "baseline.min_records",
                format!(
                    "{n}: must be an integer in [{MIN_RECORDS_FLOOR}, {max}] (a spread needs \
                     {MIN_RECORDS_FLOOR} healthy records)"
                ),
            ));
        }
        spec.min_records = n as u32;
    }
    Ok(spec)
}
