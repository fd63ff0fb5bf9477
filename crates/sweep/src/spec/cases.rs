//! The check that every case of a resolved sweep builds a valid model, with the dataset's
//! facts, before anything runs (each case planned by [`crate::plan`]), and what a case is
//! called in messages.

use std::collections::BTreeMap;
use std::ops::Range;

use rayon::prelude::*;

use super::raw::Cx;
use super::{SpecWarning, Sweep};
use crate::design::CaseParams;
use crate::error::SpecError;
use crate::memory::CaseMemory;
use crate::plan::PlanError;

impl Sweep {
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

/// A checked case: its index, memory estimate and model warnings.
type Checked1 = (u64, CaseMemory, Vec<gearsim_core::model::Warning>);

/// The result of checking cases: how many, the largest memory estimate among them, and the
/// model warnings of each checked case.
pub(crate) struct Checked {
    pub checked: u64,
    pub largest: (u64, CaseMemory),
    pub warnings: Vec<(u64, gearsim_core::model::Warning)>,
}

/// Checks that the sampled cases build valid models whose facts agree with the dataset
/// schema (in parallel); the first invalid case is an error at the axis that made it invalid
/// (or at the first design block).
pub(crate) fn validate(
    cx: &Cx<'_>,
    sweep: &Sweep,
    axis_spans: &[(Range<usize>, String)],
    first_block: Option<Range<usize>>,
) -> Result<Checked, SpecError> {
    let sample = validation_sample(&sweep.plan);
    let results: Vec<Result<Checked1, (u64, PlanError)>> = sample
        .par_iter()
        .map(|&i| {
            let built = sweep.case_plan(i).and_then(|p| p.build(sweep)).map_err(|e| (i, e))?;
            Ok((i, built.facts.memory, built.facts.warnings))
        })
        .collect();
    let mut out = Checked {
        checked: sample.len() as u64,
        largest: (0, CaseMemory::default()),
        warnings: Vec::new(),
    };
    for r in results {
        match r {
            Ok((i, memory, warnings)) => {
                if memory.bytes > out.largest.1.bytes {
                    out.largest = (i, memory);
                }
                out.warnings.extend(warnings.into_iter().map(|w| (i, w)));
            }
            Err((i, e)) => {
                let desc = sweep.describe(&sweep.plan.case(i));
                return Err(match e.axis() {
                    Some(a) => cx.err(
                        Some(axis_spans[a.index].0.clone()),
                        &axis_spans[a.index].1,
                        format!("value {} (case {i}: {desc}) is invalid: {e}", a.value),
                    ),
                    None => {
                        cx.err(first_block, "design", format!("case {i} ({desc}) is invalid: {e}"))
                    }
                });
            }
        }
    }
    Ok(out)
}

/// The warnings the checked cases add beyond the base model's, one per field (its first
/// case's).
pub(crate) fn case_warnings(
    warnings: Vec<(u64, gearsim_core::model::Warning)>,
    base_fields: &[String],
) -> Vec<SpecWarning> {
    let mut extra: BTreeMap<String, (u64, gearsim_core::model::Warning)> = BTreeMap::new();
    for (i, w) in warnings {
        if !base_fields.contains(&w.field) {
            extra.entry(w.field.clone()).or_insert((i, w));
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
