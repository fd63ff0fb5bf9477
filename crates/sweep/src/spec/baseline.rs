//! `[baseline]`: each unit's healthy history, and the baseline-aware columns computed from it
//! once the dataset is complete (`DIR.baseline/`, `crate::dataset::baseline`).
//!
//! The history of a unit is the study's own healthy records of that unit (the `healthy` label,
//! status `ok`), so it is taken at conditions drawn as the study's are and with each record's
//! own sensor noise. A healthy record is never judged against itself: its columns use the
//! unit's other healthy records, as a new healthy measurement of that machine would be.

use serde::{Deserialize, Serialize};

use super::raw::{self, Cx, Node};
use crate::error::SpecError;

/// Fewest healthy records a unit's history may be asked to have: a spread needs two.
pub const MIN_RECORDS_FLOOR: u32 = gearsim_core::features::baseline::MIN_RECORDS as u32;

/// Default of `min_records`.
pub const DEFAULT_MIN_RECORDS: u32 = 3;

/// The `[baseline]` table.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineSpec {
    /// Healthy records (other than the case itself) a unit's history needs; a case of a unit
    /// with fewer gets NaN baseline columns.
    pub min_records: u32,
}

impl Default for BaselineSpec {
    fn default() -> Self {
        Self { min_records: DEFAULT_MIN_RECORDS }
    }
}

/// Reads `[baseline]`.
pub(crate) fn resolve(cx: &Cx<'_>, node: &Node<'_>) -> Result<BaselineSpec, SpecError> {
    let t = raw::table(cx, node, "baseline", "a table: [baseline]")?;
    raw::check_keys(cx, t, "baseline", &["min_records"])?;
    let mut spec = BaselineSpec::default();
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
