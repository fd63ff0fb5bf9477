//! Axis values as a spec writes them: lists, `linspace`, `logspace`, `range`, and the
//! distributions of `random` and `lhs` designs. Every error names the field (and the item of a
//! list), the value and what is allowed; NaN, infinities and counts that overflow are errors.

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

/// Axis values from a list or generator table (`field` names the axis).
pub(crate) fn axis_values(
    cx: &Cx<'_>,
    node: &Node<'_>,
    field: &str,
) -> Result<Vec<Value>, SpecError> {
    const GENERATORS: &str = "`linspace`, `logspace`, `range`";
    if let DeValue::Array(items) = node.get_ref() {
        return items
            .iter()
            .enumerate()
            .map(|(i, x)| scalar(cx, x, &format!("{field}.{i}")))
            .collect();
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

fn spaced(cx: &Cx<'_>, a: &Node<'_>, f: &str, log: bool) -> Result<Vec<Value>, SpecError> {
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
    let g = if log { crate::design::logspace } else { crate::design::linspace };
    Ok(g(p[0], p[1], p[2] as usize).into_iter().map(Value::Float).collect())
}

fn range(cx: &Cx<'_>, a: &Node<'_>, f: &str) -> Result<Vec<Value>, SpecError> {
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
        return Ok((0..n as i64).map(|i| Value::Int(p[0] + i * step)).collect());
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
    Ok((0..n as i64).map(|i| Value::Float(p[0] + i as f64 * step)).collect())
}

/// A distribution from a table such as `{ uniform = [0.1, 0.9] }`.
pub(crate) fn dist(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<Dist, SpecError> {
    const ALLOWED: &str = "`uniform`, `loguniform`, `normal`, `int`, `choice`";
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
    let pair = || -> Result<[f64; 2], SpecError> {
        let p = numbers(cx, a, &f)?;
        if p.len() != 2 {
            return Err(cx.at(a, &f, format!("`{k}` takes two numbers, got {}", p.len())));
        }
        Ok([p[0], p[1]])
    };
    let d = match k {
        "uniform" => Dist::Uniform(pair()?),
        "loguniform" => Dist::Loguniform(pair()?),
        "normal" => Dist::Normal(pair()?),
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
