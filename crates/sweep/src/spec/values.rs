//! Axis values as a spec writes them: lists, `linspace`, `logspace`, `range` (read into
//! [`Values`], whose count is known before a value is made), and the distributions of
//! `random`, `lhs`, `sobol` and `morris` designs. Every error names the field (and the item of
//! a list), the value and what is allowed; NaN, infinities and counts that overflow are errors.

use toml::de::DeValue;

use super::raw::{self, Cx, Node};
use crate::design::Dist;
use crate::error::SpecError;
use crate::value::Value;

/// Most values one generator may give.
pub const MAX_AXIS_VALUES: u64 = 10_000_000;

/// A scalar node as an axis value (numbers, strings, booleans; NaN and infinities rejected).
pub(crate) fn scalar(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<Value, SpecError> {
    match node.get_ref() {
        DeValue::String(s) => Ok(Value::Str(s.to_string())),
        DeValue::Integer(_) => Ok(Value::Int(raw::int(cx, node, field)?)),
        DeValue::Float(_) => Ok(Value::Float(raw::number(cx, node, field)?)),
        DeValue::Boolean(b) => Ok(Value::Bool(*b)),
        other => Err(cx.at(
            node,
            field,
            format!("expected a number, string or boolean, got {}", raw::kind(other)),
        )),
    }
}

/// The one `{ generator = [...] }` entry of a table node, naming a stray second key.
fn one_entry<'a, 'i>(
    cx: &Cx<'_>,
    node: &'a Node<'i>,
    field: &str,
    allowed: &str,
) -> Result<(&'a str, &'a Node<'i>), SpecError> {
    let t = raw::table(cx, node, field, allowed)?;
    let mut it = t.iter();
    let Some((k, v)) = it.next() else {
        return Err(cx.at(node, field, format!("empty table: give one of {allowed}")));
    };
    if let Some((k2, _)) = it.next() {
        return Err(cx.err(
            Some(k2.span()),
            format!("{field}.{}", k2.get_ref()),
            format!(
                "unexpected key `{}` beside `{}`: the table takes exactly one of {allowed}",
                k2.get_ref(),
                k.get_ref()
            ),
        ));
    }
    Ok((k.get_ref().as_ref(), v))
}

/// Numbers of a generator's array, each finite.
fn numbers(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<Vec<f64>, SpecError> {
    raw::array(cx, node, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| raw::number(cx, x, &format!("{field}.{i}")))
        .collect()
}

/// Axis values as a spec writes them, read and checked but not expanded: a list's items, or a
/// generator's parameters and count. What a block's row count is computed from before any
/// value is made.
pub(crate) enum Values<'a, 'i> {
    /// A list's items.
    List(&'a [Node<'i>]),
    /// `count` values from `start` to `stop`, evenly or geometrically spaced.
    Spaced { start: f64, stop: f64, count: usize, log: bool },
    /// `start`, `start + step`, ...: `count` integers.
    IntRange { start: i64, step: i64, count: usize },
    /// `start`, `start + step`, ...: `count` floats.
    FloatRange { start: f64, step: f64, count: usize },
}

impl Values<'_, '_> {
    /// Number of values.
    pub(crate) fn len(&self) -> usize {
        match self {
            Values::List(items) => items.len(),
            Values::Spaced { count, .. }
            | Values::IntRange { count, .. }
            | Values::FloatRange { count, .. } => *count,
        }
    }

    /// The values (`field` names the axis in errors of a list's items).
    pub(crate) fn expand(&self, cx: &Cx<'_>, field: &str) -> Result<Vec<Value>, SpecError> {
        Ok(match *self {
            Values::List(items) => {
                return items
                    .iter()
                    .enumerate()
                    .map(|(i, x)| scalar(cx, x, &format!("{field}.{i}")))
                    .collect();
            }
            Values::Spaced { start, stop, count, log } => {
                let g = if log { crate::design::logspace } else { crate::design::linspace };
                g(start, stop, count).into_iter().map(Value::Float).collect()
            }
            Values::IntRange { start, step, count } => {
                (0..count as i64).map(|i| Value::Int(start + i * step)).collect()
            }
            Values::FloatRange { start, step, count } => {
                (0..count as i64).map(|i| Value::Float(start + i as f64 * step)).collect()
            }
        })
    }
}

/// Axis values from a list or generator table (`field` names the axis).
pub(crate) fn axis_values(
    cx: &Cx<'_>,
    node: &Node<'_>,
    field: &str,
) -> Result<Vec<Value>, SpecError> {
    read_values(cx, node, field)?.expand(cx, field)
}

/// A list or generator table, read and checked but not expanded.
pub(crate) fn read_values<'a, 'i>(
    cx: &Cx<'_>,
    node: &'a Node<'i>,
    field: &str,
) -> Result<Values<'a, 'i>, SpecError> {
    const GENERATORS: &str = "`linspace`, `logspace`, `range`";
    if let DeValue::Array(items) = node.get_ref() {
        return Ok(Values::List(items));
    }
    if !matches!(node.get_ref(), DeValue::Table(_)) {
        return Err(cx.at(
            node,
            field,
            format!(
                "expected a list of values, or a table with one of {GENERATORS}, got {}",
                raw::kind(node.get_ref())
            ),
        ));
    }
    let (k, a) = one_entry(cx, node, field, GENERATORS)?;
    let f = format!("{field}.{k}");
    match k {
        "linspace" | "logspace" => spaced(cx, a, &f, k == "logspace"),
        "range" => range(cx, a, &f),
        other => Err(cx.at(
            node,
            field,
            format!("unknown generator `{other}`; use a list, {GENERATORS}"),
        )),
    }
}

fn spaced<'a, 'i>(
    cx: &Cx<'_>,
    a: &Node<'_>,
    f: &str,
    log: bool,
) -> Result<Values<'a, 'i>, SpecError> {
    let k = if log { "logspace" } else { "linspace" };
    let p = numbers(cx, a, f)?;
    if p.len() != 3 || p[2] < 0.0 || p[2].fract() != 0.0 {
        return Err(cx.at(a, f, format!("`{k}` = [start, stop, count] with a whole count >= 0")));
    }
    if p[2] > MAX_AXIS_VALUES as f64 {
        return Err(cx.at(a, f, format!("count {} is more than {MAX_AXIS_VALUES}", p[2])));
    }
    if log && (p[0] <= 0.0 || p[1] <= 0.0) {
        return Err(cx.at(
            a,
            f,
            "`logspace`: start and stop must be > 0 (they are values, not exponents)",
        ));
    }
    Ok(Values::Spaced { start: p[0], stop: p[1], count: p[2] as usize, log })
}

fn range<'a, 'i>(cx: &Cx<'_>, a: &Node<'_>, f: &str) -> Result<Values<'a, 'i>, SpecError> {
    let arr = raw::array(cx, a, f)?;
    if !(2..=3).contains(&arr.len()) {
        return Err(cx.at(a, f, "`range` = [start, end] or [start, end, step] (end inclusive)"));
    }
    let never =
        |step: &dyn std::fmt::Display, s: &dyn std::fmt::Display, e: &dyn std::fmt::Display| {
            cx.at(
                a,
                f,
                format!(
                    "step {step} never reaches {e} from {s}: give a step of the sign of end - start"
                ),
            )
        };
    if arr.iter().all(|x| x.get_ref().is_integer()) {
        let p: Vec<i64> = arr
            .iter()
            .enumerate()
            .map(|(i, x)| raw::int(cx, x, &format!("{f}.{i}")))
            .collect::<Result<_, _>>()?;
        let step = p.get(2).copied().unwrap_or(1);
        // i128: `end - start` of two i64 may not fit an i64.
        let diff = i128::from(p[1]) - i128::from(p[0]);
        if step == 0 || diff.signum() * i128::from(step.signum()) < 0 {
            return Err(never(&step, &p[0], &p[1]));
        }
        let n = diff / i128::from(step) + 1;
        if n > i128::from(MAX_AXIS_VALUES) {
            return Err(cx.at(
                a,
                f,
                format!("`range` gives {n} values, more than {MAX_AXIS_VALUES}"),
            ));
        }
        return Ok(Values::IntRange { start: p[0], step, count: n as usize });
    }
    let p = numbers(cx, a, f)?;
    let step = p.get(2).copied().unwrap_or(1.0);
    if step == 0.0 || (p[1] - p[0]) * step < 0.0 {
        return Err(never(&step, &p[0], &p[1]));
    }
    let n = ((p[1] - p[0]) / step + 1e-9).floor() + 1.0;
    if !(n <= MAX_AXIS_VALUES as f64) {
        return Err(cx.at(
            a,
            f,
            format!("`range` gives {n:e} values, more than {MAX_AXIS_VALUES}"),
        ));
    }
    Ok(Values::FloatRange { start: p[0], step, count: n as usize })
}

/// A distribution from a table such as `{ uniform = [0.1, 0.9] }`.
pub(crate) fn dist(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<Dist, SpecError> {
    const ALLOWED: &str = "`uniform`, `loguniform`, `normal`, `truncnormal`, `int`, `choice`";
    if !matches!(node.get_ref(), DeValue::Table(_)) {
        return Err(cx.at(
            node,
            field,
            format!(
                "expected a table with one distribution: {ALLOWED}, e.g. {{ uniform = [0.1, 0.9] }}"
            ),
        ));
    }
    let (k, a) = one_entry(cx, node, field, ALLOWED)?;
    let f = format!("{field}.{k}");
    let numbers_of = |n: usize, what: &str| -> Result<Vec<f64>, SpecError> {
        let p = numbers(cx, a, &f)?;
        if p.len() != n {
            return Err(cx.at(a, &f, format!("`{k}` takes {what}, got {} numbers", p.len())));
        }
        Ok(p)
    };
    let pair = || numbers_of(2, "two numbers").map(|p| [p[0], p[1]]);
    let d = match k {
        "uniform" => Dist::Uniform(pair()?),
        "loguniform" => Dist::Loguniform(pair()?),
        "normal" => Dist::Normal(pair()?),
        "truncnormal" => {
            let p = numbers_of(4, "four numbers [mean, sd, lo, hi]")?;
            Dist::Truncnormal([p[0], p[1], p[2], p[3]])
        }
        "int" => {
            let arr = raw::array(cx, a, &f)?;
            let p: Vec<i64> = arr
                .iter()
                .enumerate()
                .map(|(i, x)| raw::int(cx, x, &format!("{f}.{i}")))
                .collect::<Result<_, _>>()?;
            if p.len() != 2 {
                return Err(cx.at(a, &f, "`int` takes two integers [lo, hi], both inclusive"));
            }
            Dist::Int([p[0], p[1]])
        }
        "choice" => Dist::Choice(
            raw::array(cx, a, &f)?
                .iter()
                .enumerate()
                .map(|(i, x)| scalar(cx, x, &format!("{f}.{i}")))
                .collect::<Result<_, _>>()?,
        ),
        other => {
            return Err(cx.at(
                node,
                field,
                format!("unknown distribution `{other}`; use {ALLOWED}"),
            ));
        }
    };
    d.check().map_err(|e| cx.at(a, &f, e))?;
    Ok(d)
}
