//! `[[design]]` blocks: each becomes a [`Design`] (generators expanded, seeds explicit), and
//! every axis it names is registered once, resolved to config paths against the base model and
//! typed. An axis may belong to one block only and may not set a field the spec fixes in
//! `[base] set` or `[sim]` (which one would win?).
//!
//! Each block's rows are counted from what the spec writes (list lengths, generator counts,
//! `n`) before its values are made, so a spec of more than [`MAX_CASES`] cases is refused in
//! constant memory, whatever its kind. A `sobol` or `morris` block (factors with distributions,
//! optional `groups`) is a sensitivity study's whole design: the only block, with `repeats = 1`.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

use super::MAX_CASES;
use super::axes::{Axis, path_covers, resolve_axis_name};
use super::base::Fixed;
use super::raw::{self, Cx, Node};
use super::values;
use crate::design::{AxisDist, AxisValues, Design, Dist, FactorGroup, block_seed};
pub use crate::design::{STEP_AXIS, UNIT_AXIS};
use crate::error::SpecError;
use crate::value::{ColumnType, Value};

const DESIGN_KINDS: &str =
    "`grid`, `zip`, `list`, `random`, `lhs`, `trajectory`, `sobol`, `morris`";

/// Most factors of a `sobol` design: the Sobol' sequence has 2 dimensions per factor.
const MAX_SOBOL_FACTORS: usize = sensitivity::sequence::MAX_DIMS / 2;

/// Where a trajectory's unit number goes by default: the unit's manufacturing scatter.
pub const DEFAULT_UNIT_PATH: &str = "scatter.seed";

/// A registered axis: where it was named and its dotted field.
pub(crate) struct AxisReg {
    pub axis: Axis,
    pub span: Range<usize>,
    pub field: String,
}

/// Everything the design blocks give.
pub(crate) struct Designs {
    pub axes: Vec<AxisReg>,
    pub blocks: Vec<(Design, Range<usize>)>,
    pub warnings: Vec<super::SpecWarning>,
}

/// The axis registry while blocks are read.
struct Registry<'a, 'c> {
    cx: &'a Cx<'c>,
    base: &'a serde_json::Value,
    fixed: &'a [Fixed],
    axes: Vec<AxisReg>,
    warnings: Vec<super::SpecWarning>,
}

impl Registry<'_, '_> {
    /// Registers axis `name` of block field `f`; `ty_from` turns the path's type hint (if the
    /// field exists in the base) into the axis type.
    fn register(
        &mut self,
        name: &toml::Spanned<std::borrow::Cow<'_, str>>,
        field: String,
        ty_from: &dyn Fn(Option<ColumnType>) -> Result<ColumnType, String>,
    ) -> Result<ColumnType, SpecError> {
        let cx = self.cx;
        let n = name.get_ref().as_ref();
        let (paths, hint) =
            resolve_axis_name(self.base, n).map_err(|e| cx.err(Some(name.span()), &field, e))?;
        let ty = ty_from(hint).map_err(|e| cx.err(Some(name.span()), &field, e))?;
        self.add(n, name.span(), field, paths, ty)?;
        Ok(ty)
    }

    /// Registers axis `n` (named at `span`, block field `field`) setting `paths`, after the
    /// checks: not named twice, not setting what another axis or a fixed override sets.
    fn add(
        &mut self,
        n: &str,
        span: Range<usize>,
        field: String,
        paths: Vec<String>,
        ty: ColumnType,
    ) -> Result<(), SpecError> {
        let cx = self.cx;
        if let Some(prev) = self.axes.iter().find(|a| a.axis.name == n) {
            return Err(cx.err(
                Some(span),
                field,
                format!("duplicate axis `{n}` (first given on line {})", cx.line(&prev.span)),
            ));
        }
        for a in &self.axes {
            if let Some(p) = paths.iter().find(|p| a.axis.paths.iter().any(|q| path_covers(q, p))) {
                return Err(cx.err(
                    Some(span.clone()),
                    field,
                    format!(
                        "duplicate axis: `{n}` sets `{p}`, which axis `{}` (line {}) also sets",
                        a.axis.name,
                        cx.line(&a.span)
                    ),
                ));
            }
        }
        for f in self.fixed {
            // A field inside a table the spec sets whole is the axis's: it applies after.
            let inside = |q: &str, p: &str| p.strip_prefix(q).is_some_and(|r| r.starts_with('.'));
            let conflict = |q: &String, p: &String| path_covers(q, p) && !(f.table && inside(q, p));
            if let Some(p) = paths.iter().find(|p| f.paths.iter().any(|q| conflict(q, p))) {
                return Err(cx.err(
                    Some(span.clone()),
                    field,
                    format!(
                        "axis `{n}` sets `{p}`, which `{}` (line {}) fixes for every case: an axis and a fixed override of one field conflict; remove one",
                        f.field,
                        cx.line(&f.span)
                    ),
                ));
            }
        }
        self.axes.push(AxisReg { axis: Axis { name: n.to_string(), paths, ty }, span, field });
        Ok(())
    }
}

const MIXED: &str = "values must all be numbers, all strings or all booleans";

/// Reads every `[[design]]` block; `repeats` multiplies the case count.
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: Option<&Node<'_>>,
    base: &serde_json::Value,
    fixed: &[Fixed],
    master_seed: u64,
    repeats: u32,
) -> Result<Designs, SpecError> {
    let mut reg = Registry { cx, base, fixed, axes: Vec::new(), warnings: Vec::new() };
    let mut blocks: Vec<(Design, Range<usize>)> = Vec::new();
    let mut total = u64::from(repeats.max(1));
    let Some(node) = node else {
        return Ok(Designs { axes: reg.axes, blocks, warnings: reg.warnings });
    };
    let items = match node.get_ref() {
        DeValue::Array(a) => a,
        DeValue::Table(_) => {
            return Err(cx.at(
                node,
                "design",
                "write each design block as [[design]] (an array of tables); [design] is a single table",
            ));
        }
        other => {
            return Err(cx.at(
                node,
                "design",
                format!("expected [[design]] blocks, got {}", raw::kind(other)),
            ));
        }
    };
    for (b, d) in items.iter().enumerate() {
        let f = |s: &str| format!("design.{b}.{s}");
        let t = raw::table(cx, d, &format!("design.{b}"), "a [[design]] table")?;
        raw::check_keys(
            cx,
            t,
            &format!("design.{b}"),
            &[
                "kind",
                "axes",
                "cases",
                "n",
                "seed",
                "allow_duplicates",
                "units",
                "unit_path",
                "second_order",
                "groups",
                "r",
                "levels",
            ],
        )?;
        let (_, kind_node) = raw::get(t, "kind")
            .ok_or_else(|| cx.at(d, &f("kind"), format!("missing: one of {DESIGN_KINDS}")))?;
        let kind = raw::string(cx, kind_node, &f("kind"))?;
        let allowed: &[&str] = match kind {
            "grid" | "zip" => &["kind", "axes", "allow_duplicates"],
            "list" => &["kind", "cases", "allow_duplicates"],
            "random" | "lhs" => &["kind", "axes", "n", "seed"],
            "trajectory" => &["kind", "units", "unit_path", "axes", "allow_duplicates"],
            "sobol" => &["kind", "axes", "n", "seed", "second_order", "groups"],
            "morris" => &["kind", "axes", "r", "levels", "seed", "groups"],
            other => {
                return Err(cx.at(
                    kind_node,
                    &f("kind"),
                    format!("unknown design kind `{other}`; kinds are {DESIGN_KINDS}"),
                ));
            }
        };
        for (k, _) in t.iter() {
            if !allowed.contains(&k.get_ref().as_ref()) {
                return Err(cx.err(
                    Some(k.span()),
                    f(k.get_ref()),
                    format!("`{}` does not apply to a `{kind}` design", k.get_ref()),
                ));
            }
        }
        let dups = match raw::get(t, "allow_duplicates") {
            Some((_, v)) => raw::boolean(cx, v, &f("allow_duplicates"))?,
            None => false,
        };
        // Rows of a block of listed values are counted before a value is made.
        let planned = planned_rows(cx, t, kind, b)?;
        if let Some(rows) = planned {
            count(cx, &mut total, rows, d)?;
        }
        let design = match kind {
            "grid" | "zip" => grid_or_zip(&mut reg, d, t, b, kind == "zip", dups)?,
            "list" => list(&mut reg, d, t, b, dups)?,
            "trajectory" => trajectory(&mut reg, d, t, b, dups)?,
            "sobol" | "morris" => sensitivity_design(&mut reg, d, t, b, kind, master_seed)?,
            _ => sampled(&mut reg, d, t, b, kind == "lhs", master_seed)?,
        };
        if planned.is_none() {
            count(cx, &mut total, design.len() as u64, d)?;
        }
        blocks.push((design, d.span()));
    }
    if let Some((design, span)) = blocks.iter().find(|(d, _)| d.study().is_some()) {
        let kind = design.kind();
        if blocks.len() > 1 {
            return Err(cx.err(
                Some(span.clone()),
                "design",
                format!(
                    "a `{kind}` design is the spec's only [[design]] block: its indices need its rows as they are, and another block would repeat them for each of its rows; give the other axes to the `{kind}` block as factors, or fix them in `[base] set`"
                ),
            ));
        }
        if repeats > 1 {
            return Err(cx.err(
                Some(span.clone()),
                "repeats",
                format!(
                    "repeats = {repeats} with a `{kind}` design: its indices need one output per row; noise enters each case through its seed already"
                ),
            ));
        }
    }
    Ok(Designs { axes: reg.axes, blocks, warnings: reg.warnings })
}

/// Multiplies the running case count by a block's rows, refusing a spec over [`MAX_CASES`].
fn count(cx: &Cx<'_>, total: &mut u64, rows: u64, d: &Node<'_>) -> Result<(), SpecError> {
    *total = total.checked_mul(rows).filter(|&t| t <= MAX_CASES).ok_or_else(|| {
        cx.err(Some(d.span()), "design", format!("the spec expands to more than {MAX_CASES} cases"))
    })?;
    Ok(())
}

/// The rows of a `grid`, `zip`, `list` or `trajectory` block from the lengths the spec writes
/// (a zip's first axis: unequal lengths are an error later); `None` for the kinds whose
/// resolution makes nothing in proportion to their rows.
fn planned_rows(
    cx: &Cx<'_>,
    t: &DeTable<'_>,
    kind: &str,
    b: usize,
) -> Result<Option<u64>, SpecError> {
    let len = |key: &str| -> Result<Option<u64>, SpecError> {
        let Some((_, v)) = raw::get(t, key) else { return Ok(None) };
        let f = format!("design.{b}.{key}");
        Ok(Some(values::read_values(cx, v, &f)?.len() as u64))
    };
    let axes = || -> Result<Vec<u64>, SpecError> {
        let Some((_, a)) = raw::get(t, "axes") else { return Ok(Vec::new()) };
        let DeValue::Table(at) = a.get_ref() else { return Ok(Vec::new()) };
        at.iter()
            .map(|(name, v)| {
                let f = format!("design.{b}.axes.{}", name.get_ref());
                Ok(values::read_values(cx, v, &f)?.len() as u64)
            })
            .collect()
    };
    Ok(match kind {
        "grid" => Some(axes()?.iter().fold(1u64, |p, &l| p.saturating_mul(l))),
        "zip" => axes()?.first().copied(),
        "list" => match raw::get(t, "cases").map(|(_, c)| c.get_ref()) {
            Some(DeValue::Array(items)) => Some(items.len() as u64),
            _ => None,
        },
        "trajectory" => match (len("units")?, axes()?.first()) {
            (Some(u), Some(&s)) => Some(u.saturating_mul(s)),
            _ => None,
        },
        _ => None,
    })
}

/// A design's `axes` table: required and non-empty.
fn required_axes<'a, 'i>(
    cx: &Cx<'_>,
    d: &Node<'_>,
    t: &'a DeTable<'i>,
    b: usize,
    kind: &str,
) -> Result<(&'a DeTable<'i>, &'a Node<'i>), SpecError> {
    let field = format!("design.{b}.axes");
    let (_, a) = raw::get(t, "axes")
        .ok_or_else(|| cx.at(d, &field, format!("a `{kind}` design needs `axes`")))?;
    let at = raw::table(cx, a, &field, "a table of axes: axes.NAME = values")?;
    if at.is_empty() {
        return Err(cx.at(a, &field, "no axes: give at least one"));
    }
    Ok((at, a))
}

/// A value as a hashable key: floats by bit pattern (`-0.0` as `0.0`), so equal values meet.
#[derive(PartialEq, Eq, Hash)]
enum Key<'v> {
    Float(u64),
    Int(i64),
    Str(&'v str),
    Bool(bool),
}

fn key(v: &Value) -> Key<'_> {
    match v {
        Value::Float(x) => Key::Float(if *x == 0.0 { 0 } else { x.to_bits() }),
        Value::Int(i) => Key::Int(*i),
        Value::Str(s) => Key::Str(s),
        Value::Bool(b) => Key::Bool(*b),
    }
}

/// Most values (or rows) checked for duplicates; generators of more values cannot repeat one
/// unless degenerate, and a check would cost memory in proportion.
const MAX_DUPLICATE_CHECK: usize = 1_000_000;

/// The first item that repeats an earlier one, as `(later, earlier)` positions.
fn first_duplicate<K: std::hash::Hash + Eq>(
    keys: impl ExactSizeIterator<Item = K>,
) -> Option<(usize, usize)> {
    if keys.len() > MAX_DUPLICATE_CHECK {
        return None;
    }
    let mut seen = std::collections::HashMap::with_capacity(keys.len());
    for (j, k) in keys.enumerate() {
        if let Some(&i) = seen.get(&k) {
            return Some((j, i));
        }
        seen.insert(k, j);
    }
    None
}

fn grid_or_zip(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &DeTable<'_>,
    b: usize,
    zip: bool,
    allow_duplicates: bool,
) -> Result<Design, SpecError> {
    let cx = reg.cx;
    let kind = if zip { "zip" } else { "grid" };
    let (entries, anode) = required_axes(cx, d, t, b, kind)?;
    let mut list = Vec::new();
    for (name, v) in entries.iter() {
        let field = format!("design.{b}.axes.{}", name.get_ref());
        let vals = values::axis_values(cx, v, &field)?;
        if vals.is_empty() {
            return Err(cx.at(v, &field, "empty axis: give at least one value"));
        }
        let inferred = ColumnType::infer(&vals);
        let ty = reg.register(name, field.clone(), &|hint| {
            hint.or(inferred).ok_or_else(|| MIXED.to_string())
        })?;
        let vals = vals
            .iter()
            .enumerate()
            .map(|(i, x)| {
                x.coerce(ty).map_err(|e| cx.at(v, &field, format!("item {}: {e}", i + 1)))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let dup = if zip { None } else { first_duplicate(vals.iter().map(key)) };
        if let Some((j, i)) = dup
            && allow_duplicates
        {
            let line = cx.line(&v.span());
            reg.warnings.push(super::SpecWarning::new(
                "duplicate-values",
                format!(
                    "`{field}` (line {line}): item {} repeats item {}: duplicate cases",
                    j + 1,
                    i + 1
                ),
            ));
        } else if let Some((j, i)) = dup {
            return Err(cx.at(
                v,
                &field,
                format!(
                    "item {} ({}) repeats item {}: duplicate values give duplicate cases; remove it, or set `allow_duplicates = true` in this block",
                    j + 1,
                    vals[j],
                    i + 1
                ),
            ));
        }
        list.push(AxisValues { name: name.get_ref().to_string(), values: vals });
    }
    if !zip {
        return Ok(Design::Grid { axes: list });
    }
    let lens: Vec<usize> = list.iter().map(|a| a.values.len()).collect();
    if lens.iter().any(|&l| l != lens[0]) {
        let desc: Vec<String> =
            list.iter().map(|a| format!("{} has {}", a.name, a.values.len())).collect();
        return Err(cx.at(
            anode,
            &format!("design.{b}.axes"),
            format!("zip axes must have equal lengths: {}", desc.join(", ")),
        ));
    }
    let rows = (0..lens[0]).map(|i| list.iter().map(|a| key(&a.values[i])).collect::<Vec<_>>());
    let dup = first_duplicate(rows);
    if let Some((j, i)) = dup
        && allow_duplicates
    {
        reg.warnings.push(super::SpecWarning::new(
            "duplicate-values",
            format!(
                "`design.{b}.axes` (line {}): row {} repeats row {}: duplicate cases",
                cx.line(&anode.span()),
                j + 1,
                i + 1
            ),
        ));
    } else if let Some((j, i)) = dup {
        return Err(cx.at(
            anode,
            &format!("design.{b}.axes"),
            format!("row {} repeats row {}: duplicate rows give duplicate cases; remove it, or set `allow_duplicates = true` in this block", j + 1, i + 1),
        ));
    }
    Ok(Design::Zip { axes: list })
}

fn list(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &DeTable<'_>,
    b: usize,
    allow_duplicates: bool,
) -> Result<Design, SpecError> {
    let cx = reg.cx;
    let cf = format!("design.{b}.cases");
    let (_, cases) = raw::get(t, "cases").ok_or_else(|| {
        cx.at(d, &cf, "a `list` design needs `cases = [{ axis = value, ... }, ...]`")
    })?;
    let items = raw::array(cx, cases, &cf)?;
    if items.is_empty() {
        return Err(cx.at(cases, &cf, "empty list: give at least one case"));
    }
    type Key<'k> = toml::Spanned<std::borrow::Cow<'k, str>>;
    let mut names: Vec<&Key<'_>> = Vec::new();
    let mut raw_rows: Vec<Vec<(usize, Value, &Node<'_>)>> = Vec::new();
    for (ci, c) in items.iter().enumerate() {
        let ct = raw::table(cx, c, &format!("{cf}.{ci}"), "a table { axis = value, ... }")?;
        let mut row = Vec::new();
        for (name, v) in ct.iter() {
            let k = match names.iter().position(|n| n.get_ref() == name.get_ref()) {
                Some(k) => k,
                None => {
                    names.push(name);
                    names.len() - 1
                }
            };
            row.push((k, values::scalar(cx, v, &format!("{cf}.{}", name.get_ref()))?, v));
        }
        if row.is_empty() {
            return Err(cx.at(c, &cf, "empty case: give at least one axis value"));
        }
        raw_rows.push(row);
    }
    let mut tys = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let vals: Vec<Value> =
            raw_rows.iter().flatten().filter(|r| r.0 == k).map(|r| r.1.clone()).collect();
        let inferred = ColumnType::infer(&vals);
        let field = format!("{cf}.{}", name.get_ref());
        tys.push(
            reg.register(name, field, &|hint| hint.or(inferred).ok_or_else(|| MIXED.to_string()))?,
        );
    }
    let mut rows = Vec::new();
    for row in raw_rows {
        let mut out = vec![None; names.len()];
        for (k, x, node) in row {
            let field = format!("{cf}.{}", names[k].get_ref());
            out[k] = Some(x.coerce(tys[k]).map_err(|e| cx.at(node, &field, e))?);
        }
        rows.push(out);
    }
    let keys = rows.iter().map(|r| r.iter().map(|v| v.as_ref().map(key)).collect::<Vec<_>>());
    let dup = first_duplicate(keys);
    if let Some((j, i)) = dup
        && allow_duplicates
    {
        reg.warnings.push(super::SpecWarning::new(
            "duplicate-values",
            format!(
                "`{cf}.{j}` (line {}): case {} repeats case {}: duplicate cases",
                cx.line(&items[j].span()),
                j + 1,
                i + 1
            ),
        ));
    } else if let Some((j, i)) = dup {
        return Err(cx.at(
            &items[j],
            &format!("{cf}.{j}"),
            format!("case {} repeats case {}: remove it, or set `allow_duplicates = true` in this block", j + 1, i + 1),
        ));
    }
    Ok(Design::List { axes: names.iter().map(|n| n.get_ref().to_string()).collect(), cases: rows })
}

/// A `trajectory`: each unit of `units` (a gearbox: the number goes to `unit_path`, by default
/// its scatter seed) run through the severity steps of `axes` (zipped: step k takes the k-th
/// value of each), unit after unit. Its rows carry the unit (`unit`) and the step
/// (`trajectory_step`, 0-based, a label that sets nothing): run-to-failure sequences.
fn trajectory(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &DeTable<'_>,
    b: usize,
    allow_duplicates: bool,
) -> Result<Design, SpecError> {
    let cx = reg.cx;
    let uf = format!("design.{b}.units");
    let (_, unode) = raw::get(t, "units").ok_or_else(|| {
        cx.at(d, &uf, "a `trajectory` design needs `units = [1, 2, ...]`: the unit numbers")
    })?;
    let units = values::axis_values(cx, unode, &uf)?;
    if units.is_empty() {
        return Err(cx.at(unode, &uf, "no units: give at least one"));
    }
    let units = units
        .iter()
        .enumerate()
        .map(|(i, v)| match v.coerce(ColumnType::Int64) {
            Ok(Value::Int(u)) if u >= 0 => Ok(Value::Int(u)),
            _ => Err(cx.at(unode, &uf, format!("item {} ({v}): a unit is an integer >= 0", i + 1))),
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some((j, i)) = first_duplicate(units.iter().map(key)) {
        return Err(cx.at(
            unode,
            &uf,
            format!("item {} repeats item {}: units are distinct", j + 1, i + 1),
        ));
    }
    let unit_path = match raw::get(t, "unit_path") {
        Some((_, v)) => {
            (raw::string(cx, v, &format!("design.{b}.unit_path"))?.to_string(), v.span())
        }
        None => (DEFAULT_UNIT_PATH.to_string(), unode.span()),
    };
    let Design::Zip { axes: steps } = grid_or_zip(reg, d, t, b, true, allow_duplicates)? else {
        unreachable!("a zip gives a zip");
    };
    let (paths, _) = resolve_axis_name(reg.base, &unit_path.0).map_err(|e| {
        cx.err(
            Some(unit_path.1.clone()),
            format!("design.{b}.unit_path"),
            format!("{e} (the unit number sets it; the base needs it, e.g. `[scatter]` for `scatter.seed`)"),
        )
    })?;
    reg.add(UNIT_AXIS, unode.span(), uf, paths, ColumnType::Int64)?;
    reg.add(STEP_AXIS, d.span(), format!("design.{b}"), Vec::new(), ColumnType::Int64)?;
    // Rows are computed from (unit, step) on demand: nothing is made per case.
    Ok(Design::Trajectory { units, steps })
}

/// Whether distribution `dist` fits an axis of type `ty`.
fn fits(dist: &Dist, ty: ColumnType) -> Result<ColumnType, String> {
    match (dist, ty) {
        (Dist::Choice(_), _)
        | (Dist::Int(_), ColumnType::Int64)
        | (
            Dist::Uniform(_) | Dist::Loguniform(_) | Dist::Normal(_) | Dist::Truncnormal(_),
            ColumnType::Float64,
        ) => Ok(ty),
        _ => Err(format!(
            "this distribution does not fit an axis of {}; use {}",
            ty.describe(),
            match ty {
                ColumnType::Int64 => "`int` or `choice`",
                ColumnType::Float64 => {
                    "`uniform`, `loguniform`, `normal`, `truncnormal` or `choice`"
                }
                _ => "`choice`",
            }
        )),
    }
}

fn sampled(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &DeTable<'_>,
    b: usize,
    lhs: bool,
    master_seed: u64,
) -> Result<Design, SpecError> {
    let cx = reg.cx;
    let kind = if lhs { "lhs" } else { "random" };
    let nf = format!("design.{b}.n");
    let (_, n) = raw::get(t, "n").ok_or_else(|| {
        cx.at(d, &nf, format!("a `{kind}` design needs `n`, the number of samples"))
    })?;
    let n = raw::int_in(cx, n, &nf, 1..=values::MAX_AXIS_VALUES as i64)? as usize;
    let seed = match raw::get(t, "seed") {
        None => block_seed(master_seed, b),
        Some((_, s)) => raw::int_in(cx, s, &format!("design.{b}.seed"), 0..=i64::MAX)? as u64,
    };
    let list = dist_axes(reg, d, t, b, kind)?.into_iter().map(|(a, _)| a).collect();
    Ok(if lhs {
        Design::Lhs { n, seed, axes: list }
    } else {
        Design::Random { n, seed, axes: list }
    })
}

/// A block's `axes` of distributions, registered and typed, each with its node.
fn dist_axes<'a>(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &'a DeTable<'a>,
    b: usize,
    kind: &str,
) -> Result<Vec<(AxisDist, &'a Node<'a>)>, SpecError> {
    let cx = reg.cx;
    let (entries, _) = required_axes(cx, d, t, b, kind)?;
    let mut list = Vec::new();
    for (name, v) in entries.iter() {
        let field = format!("design.{b}.axes.{}", name.get_ref());
        let mut dist = values::dist(cx, v, &field)?;
        let dty = dist.column_type();
        let ty =
            reg.register(name, field.clone(), &|hint| fits(&dist, hint.or(dty).ok_or(MIXED)?))?;
        if let Dist::Choice(vals) = &mut dist {
            for x in vals.iter_mut() {
                *x = x.coerce(ty).map_err(|e| cx.at(v, &field, e))?;
            }
        }
        list.push((AxisDist { name: name.get_ref().to_string(), dist }, v));
    }
    Ok(list)
}

/// A `sobol` or `morris` block: factors with distributions, their groups, the sample's size
/// (`n` base points, a power of two, with `second_order`; or `r` trajectories on `levels`
/// levels) and its seed.
fn sensitivity_design(
    reg: &mut Registry<'_, '_>,
    d: &Node<'_>,
    t: &DeTable<'_>,
    b: usize,
    kind: &str,
    master_seed: u64,
) -> Result<Design, SpecError> {
    let cx = reg.cx;
    let f = |k: &str| format!("design.{b}.{k}");
    let seed = match raw::get(t, "seed") {
        None => block_seed(master_seed, b),
        Some((_, s)) => raw::int_in(cx, s, &f("seed"), 0..=i64::MAX)? as u64,
    };
    let (entries, anode) = required_axes(cx, d, t, b, kind)?;
    if kind == "sobol" && entries.len() > MAX_SOBOL_FACTORS {
        return Err(cx.at(
            anode,
            &f("axes"),
            format!(
                "{} factors: a `sobol` design takes at most {MAX_SOBOL_FACTORS} (its Sobol' sequence has 2 dimensions per factor); screen them with a `morris` design first",
                entries.len()
            ),
        ));
    }
    let axes = dist_axes(reg, d, t, b, kind)?;
    if kind == "morris"
        && let Some((a, node)) = axes.iter().find(|(a, _)| !a.dist.is_bounded())
    {
        return Err(cx.at(
            node,
            &f(&format!("axes.{}", a.name)),
            "a `morris` design needs bounded distributions (its grid runs from the 0 to the 1 quantile of each factor): `normal` is unbounded; use `truncnormal = [mean, sd, lo, hi]`",
        ));
    }
    let axes: Vec<AxisDist> = axes.into_iter().map(|(a, _)| a).collect();
    let groups = factor_groups(cx, t, b, &axes)?;
    let design = if kind == "sobol" {
        let nf = f("n");
        let (_, n) = raw::get(t, "n").ok_or_else(|| {
            cx.at(d, &nf, "a `sobol` design needs `n`, the number of base points (a power of two)")
        })?;
        let nv = raw::int_in(cx, n, &nf, 2..=1 << 32)? as u64;
        if !nv.is_power_of_two() {
            return Err(cx.at(
                n,
                &nf,
                format!(
                    "n = {nv} base points: give a power of two ({} or {}): the Sobol' sequence is balanced on 2^m points",
                    nv.next_power_of_two() / 2,
                    nv.next_power_of_two()
                ),
            ));
        }
        let second_order = match raw::get(t, "second_order") {
            Some((_, v)) => raw::boolean(cx, v, &f("second_order"))?,
            None => false,
        };
        Design::Sobol { n: nv, seed, second_order, axes, groups }
    } else {
        let rf = f("r");
        let (_, r) = raw::get(t, "r").ok_or_else(|| {
            cx.at(d, &rf, "a `morris` design needs `r`, the number of trajectories")
        })?;
        let r = raw::int_in(cx, r, &rf, 2..=MAX_CASES as i64)? as u64;
        let levels = match raw::get(t, "levels") {
            None => 4,
            Some((_, v)) => {
                let l = raw::int_in(cx, v, &f("levels"), 2..=1024)? as u32;
                if l % 2 == 1 {
                    return Err(cx.at(
                        v,
                        &f("levels"),
                        format!("levels = {l}: give an even number (the step p / (2 (p - 1)) lands on the grid only then)"),
                    ));
                }
                l
            }
        };
        Design::Morris { r, levels, seed, axes, groups }
    };
    design.check().map_err(|e| cx.at(d, &format!("design.{b}"), e))?;
    Ok(design)
}

/// The factor groups of a sensitivity block: `groups.NAME = [axis, ...]` puts axes into one
/// factor; every other axis is a factor of its own, named by the axis. Factors are ordered by
/// their first axis in the block.
fn factor_groups(
    cx: &Cx<'_>,
    t: &DeTable<'_>,
    b: usize,
    axes: &[AxisDist],
) -> Result<Vec<FactorGroup>, SpecError> {
    let gf = format!("design.{b}.groups");
    let mut named: Vec<(String, Vec<String>)> = Vec::new();
    if let Some((_, g)) = raw::get(t, "groups") {
        let gt = raw::table(cx, g, &gf, "a table of groups: groups.NAME = [axis, ...]")?;
        let names: Vec<&str> = axes.iter().map(|a| a.name.as_str()).collect();
        for (name, members) in gt.iter() {
            let field = format!("{gf}.{}", name.get_ref());
            let n = name.get_ref().to_string();
            if names.contains(&n.as_str()) {
                return Err(cx.at(
                    members,
                    &field,
                    format!("group `{n}` has the name of an axis of this block: name it otherwise (factors are named by group or axis)"),
                ));
            }
            let list = raw::strings(cx, members, &field)?;
            if list.is_empty() {
                return Err(cx.at(members, &field, "empty group: give at least one axis"));
            }
            for a in &list {
                if !names.contains(&a.as_str()) {
                    return Err(cx.at(
                        members,
                        &field,
                        format!(
                            "`{a}` is not an axis of this block; its axes are {}",
                            names.join(", ")
                        ),
                    ));
                }
                if let Some((other, _)) = named.iter().find(|(_, m)| m.contains(a)) {
                    return Err(cx.at(
                        members,
                        &field,
                        format!(
                            "axis `{a}` is already in group `{other}`: an axis belongs to one group"
                        ),
                    ));
                }
                if list.iter().filter(|x| *x == a).count() > 1 {
                    return Err(cx.at(members, &field, format!("axis `{a}` is listed twice")));
                }
            }
            named.push((n, list));
        }
    }
    let mut groups: Vec<FactorGroup> = Vec::new();
    for a in axes {
        match named.iter().find(|(_, m)| m.contains(&a.name)) {
            Some((g, _)) if groups.iter().any(|x| &x.name == g) => {}
            Some((g, m)) => {
                // Members in axis order, so that the canonical form does not depend on how the
                // spec lists them.
                let members = axes.iter().filter(|x| m.contains(&x.name)).map(|x| x.name.clone());
                groups.push(FactorGroup { name: g.clone(), axes: members.collect() });
            }
            None => groups.push(FactorGroup { name: a.name.clone(), axes: vec![a.name.clone()] }),
        }
    }
    Ok(groups)
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::time::Instant;

    use crate::design::{Design, Study};
    use crate::spec::Sweep;
    use crate::value::Value;

    const HEAD: &str = "master_seed = 3\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n";

    fn parse(text: &str) -> Result<Sweep, String> {
        Sweep::parse(text, "t.toml", Path::new("."), "t").map_err(|e| e.to_string())
    }

    fn err(body: &str) -> String {
        match parse(&format!("{HEAD}{body}")) {
            Ok(_) => format!("accepted:\n{body}"),
            Err(e) => e,
        }
    }

    const SOBOL: &str = "[[design]]\nkind = \"sobol\"\nn = 8\nseed = 4\naxes.defect_size = { uniform = [0.0, 0.8] }\naxes.gap_m = { truncnormal = [5e-5, 1e-5, 3e-5, 7e-5] }\naxes.coast_gap_m = { uniform = [3e-5, 7e-5] }\naxes.defect_tooth = { int = [1, 30] }\ngroups.gaps = [\"coast_gap_m\", \"gap_m\"]\n";

    #[test]
    fn a_sobol_spec_expands_to_n_times_k_plus_2_cases_of_its_groups() {
        let s = parse(&format!("{HEAD}{SOBOL}")).unwrap();
        let Design::Sobol { groups, .. } = &s.spec.designs[0] else { panic!("sobol") };
        let names: Vec<(&str, Vec<&str>)> = groups
            .iter()
            .map(|g| (g.name.as_str(), g.axes.iter().map(String::as_str).collect()))
            .collect();
        // Factors in the order of their first axis; a group's axes in block order.
        assert_eq!(
            names,
            [
                ("defect_size", vec!["defect_size"]),
                ("gaps", vec!["gap_m", "coast_gap_m"]),
                ("defect_tooth", vec!["defect_tooth"])
            ]
        );
        assert_eq!(s.plan.len(), 8 * (3 + 2));
        let Some(Ok(Study::Sobol(sample))) = s.spec.designs[0].study() else { panic!() };
        assert_eq!(sample.layout.rows_per_point(), 5);
        // Row 2 of a block is AB of the group `gaps`: A's values but both gaps from B.
        let (a, ab, b) = (s.plan.case(0), s.plan.case(2), s.plan.case(4));
        assert_eq!(ab.values[0], a.values[0]);
        assert_eq!(ab.values[3], a.values[3]);
        assert_eq!((&ab.values[1], &ab.values[2]), (&b.values[1], &b.values[2]));
        let c = s.case_plan(3).unwrap();
        let gap = c.config.meshes[0].gap_m;
        assert!((3e-5..=7e-5).contains(&gap) && matches!(c.params.values[3], Some(Value::Int(_))));
        let back = Sweep::from_canonical_json(&s.canonical_json).unwrap();
        assert_eq!(back.hash, s.hash);
        assert_eq!(back.case_plan(17).unwrap().id, s.case_plan(17).unwrap().id);
        let so =
            parse(&format!("{HEAD}{}", SOBOL.replace("seed = 4", "second_order = true"))).unwrap();
        assert_eq!(so.plan.len(), 8 * (2 * 3 + 2));
    }

    #[test]
    fn a_morris_spec_expands_to_r_trajectories_of_k_plus_1_points() {
        let s = parse(&format!(
            "{HEAD}[[design]]\nkind = \"morris\"\nr = 6\nlevels = 6\naxes.defect_size = {{ uniform = [0.0, 0.5] }}\naxes.gap_m = {{ truncnormal = [5e-5, 1e-5, 3e-5, 7e-5] }}\naxes.restitution = {{ choice = [0.5, 0.7, 0.9] }}\n"
        ))
        .unwrap();
        assert_eq!(s.plan.len(), 6 * 4);
        let sizes: std::collections::BTreeSet<String> =
            (0..24).map(|i| s.plan.case(i).values[0].as_ref().unwrap().to_string()).collect();
        // Six levels of [0, 0.5]: 0, 0.1, ..., 0.5.
        assert!(
            sizes.len() <= 6
                && sizes.iter().all(|v| {
                    let x: f64 = v.parse().unwrap();
                    ((x * 10.0) - (x * 10.0).round()).abs() < 1e-9
                }),
            "{sizes:?}"
        );
    }

    #[test]
    fn bad_sensitivity_designs_name_the_field_and_what_is_allowed() {
        for (body, want) in [
            (SOBOL.replace("n = 8", "n = 100"), "`design.0.n`: n = 100 base points: give a power of two (64 or 128)"),
            (SOBOL.replace("n = 8\n", ""), "a `sobol` design needs `n`"),
            (SOBOL.replace("[\"coast_gap_m\", \"gap_m\"]", "[\"gap_m\", \"load\"]"), "`load` is not an axis of this block; its axes are defect_size, gap_m, coast_gap_m, defect_tooth"),
            (format!("{SOBOL}groups.more = [\"gap_m\"]\n"), "axis `gap_m` is already in group `gaps`"),
            (SOBOL.replace("groups.gaps", "groups.gap_m"), "group `gap_m` has the name of an axis"),
            (SOBOL.replace("[\"coast_gap_m\", \"gap_m\"]", "[]"), "empty group"),
            (SOBOL.replace("int = [1, 30]", "int = [30, 1]"), "int = [30, 1]: needs lo <= hi"),
            (SOBOL.replace("[5e-5, 1e-5, 3e-5, 7e-5]", "[5e-5, 1e-5, 7e-5, 3e-5]"), "needs [mean, sd, lo, hi], finite, sd > 0 and lo < hi"),
            (SOBOL.replace("[5e-5, 1e-5, 3e-5, 7e-5]", "[0.0, 5e-7, 3e-5, 7e-5]"), "more than 37 sd from the mean"),
            (SOBOL.replace("[5e-5, 1e-5, 3e-5, 7e-5]", "[5e-5, 1e-5, 3e-5]"), "`truncnormal` takes four numbers [mean, sd, lo, hi], got 3"),
            (format!("{SOBOL}allow_duplicates = true\n"), "`allow_duplicates` does not apply to a `sobol` design"),
            (format!("{SOBOL}[[design]]\nkind = \"grid\"\naxes.load_torque = [1.0, 2.0]\n"), "a `sobol` design is the spec's only [[design]] block"),
            ("[[design]]\nkind = \"morris\"\nr = 4\naxes.gap_m = { normal = [5e-5, 1e-5] }\n".into(), "`design.0.axes.gap_m`: a `morris` design needs bounded distributions"),
            ("[[design]]\nkind = \"morris\"\nr = 4\nlevels = 5\naxes.gap_m = { uniform = [3e-5, 6e-5] }\n".into(), "levels = 5: give an even number"),
            ("[[design]]\nkind = \"morris\"\nr = 1\naxes.gap_m = { uniform = [3e-5, 6e-5] }\n".into(), "`design.0.r`: 1 is out of range: must be a whole number in 2..="),
            ("[[design]]\nkind = \"morris\"\naxes.gap_m = { uniform = [3e-5, 6e-5] }\n".into(), "a `morris` design needs `r`"),
        ] {
            let e = err(&body);
            assert!(e.contains(want), "`{want}` not in: {e}");
        }
        let e = parse(&format!("repeats = 2\n{HEAD}{SOBOL}")).map(|_| ()).unwrap_err();
        assert!(e.contains("`repeats`: repeats = 2 with a `sobol` design"), "{e}");
        let many: String = (0..129)
            .map(|i| format!("axes.\"gears.0.teeth.{i}.x\" = {{ uniform = [0.0, 1.0] }}\n"))
            .collect();
        let e = err(&format!("[[design]]\nkind = \"sobol\"\nn = 8\n{many}"));
        assert!(
            e.contains("`design.0.axes`: 129 factors: a `sobol` design takes at most 128"),
            "{e}"
        );
    }

    /// A spec over the limit is refused from the counts it writes, before any value is made:
    /// 1e14 cases of a grid, a trajectory or two random blocks answer at once.
    #[test]
    fn more_than_1e8_cases_are_refused_before_anything_is_made() {
        let r = "{ range = [0, 9999999] }";
        let l = "{ linspace = [0.0, 0.9, 10000000] }";
        for body in [
            format!(
                "[[design]]\nkind = \"grid\"\naxes.defect_tooth = {r}\naxes.defect_size = {l}\n"
            ),
            format!(
                "[[design]]\nkind = \"trajectory\"\nunits = {r}\nunit_path = \"load.random.seed\"\naxes.defect_size = {l}\n"
            ),
            "[[design]]\nkind = \"random\"\nn = 10000000\naxes.defect_size = { uniform = [0.0, 0.5] }\n[[design]]\nkind = \"lhs\"\nn = 10000000\naxes.gap_m = { uniform = [3e-5, 6e-5] }\n"
                .to_string(),
        ] {
            let t0 = Instant::now();
            let e = err(&body);
            assert!(e.contains("`design`: the spec expands to more than 100000000 cases"), "{e}");
            assert!(t0.elapsed().as_secs_f64() < 0.5, "{:?}", t0.elapsed());
        }
    }
}
