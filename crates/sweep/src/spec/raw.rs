//! The raw layer of a spec: the TOML document as parsed, with a source span on every key and
//! value ([`toml::de::DeTable`]), and typed getters whose errors name the dotted field, its
//! `file:line:col`, the value and what is allowed. Nothing here knows what a sweep means; the
//! table modules (`base`, `features`, ...) ask for the keys they own.

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::error::SpecError;

/// A spanned TOML value.
pub(crate) type Node<'i> = Spanned<DeValue<'i>>;

/// Where errors point: the file name and its text (for line and column).
pub(crate) struct Cx<'a> {
    /// The file, as named in messages.
    pub file: String,
    /// Its text.
    pub text: &'a str,
}

impl Cx<'_> {
    /// An error at `span` (or without a position).
    pub fn err(
        &self,
        span: Option<Range<usize>>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> SpecError {
        let (line, col) = span.map_or((0, 0), |s| line_col(self.text, s.start));
        SpecError {
            file: self.file.clone(),
            line,
            col,
            field: field.into(),
            message: message.into(),
        }
    }

    /// An error at a node.
    pub fn at(&self, node: &Node<'_>, field: &str, message: impl Into<String>) -> SpecError {
        self.err(Some(node.span()), field, message)
    }

    /// The 1-based line of a span.
    pub fn line(&self, span: &Range<usize>) -> usize {
        line_col(self.text, span.start).0
    }
}

/// 1-based line and column of byte `offset`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// `prefix.key`, or `key` at the top level.
pub(crate) fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") }
}

/// What kind of TOML value a node is, for messages.
pub(crate) fn kind(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// The text of a node as written (for messages), at most 60 characters.
pub(crate) fn shown(cx: &Cx<'_>, node: &Node<'_>) -> String {
    let s = cx.text.get(node.span()).unwrap_or("").trim();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(57).collect::<String>())
    } else {
        s.into()
    }
}

/// A table node's entries, or an error naming `field` and what it should be.
pub(crate) fn table<'a, 'i>(
    cx: &Cx<'_>,
    node: &'a Node<'i>,
    field: &str,
    what: &str,
) -> Result<&'a DeTable<'i>, SpecError> {
    match node.get_ref() {
        DeValue::Table(t) => Ok(t),
        other => Err(cx.at(node, field, format!("expected {what}, got {}", kind(other)))),
    }
}

/// Rejects keys of `t` that are not in `allowed`, naming the key and the allowed ones.
pub(crate) fn check_keys(
    cx: &Cx<'_>,
    t: &DeTable<'_>,
    prefix: &str,
    allowed: &[&str],
) -> Result<(), SpecError> {
    for (k, _) in t.iter() {
        if !allowed.contains(&k.get_ref().as_ref()) {
            let list: Vec<String> = allowed.iter().map(|a| format!("`{a}`")).collect();
            return Err(cx.err(
                Some(k.span()),
                join(prefix, k.get_ref()),
                format!("unknown field `{}`, expected one of {}", k.get_ref(), list.join(", ")),
            ));
        }
    }
    Ok(())
}

/// The value of `key` in `t`, with the key's span.
pub(crate) fn get<'a, 'i>(
    t: &'a DeTable<'i>,
    key: &str,
) -> Option<(&'a Spanned<std::borrow::Cow<'i, str>>, &'a Node<'i>)> {
    t.iter().find(|(k, _)| k.get_ref() == key)
}

/// A TOML integer as i64; an integer too large for 64 bits names the range.
pub(crate) fn int(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<i64, SpecError> {
    match node.get_ref() {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix()).map_err(|_| {
            cx.at(
                node,
                field,
                format!(
                    "{} is out of range: TOML integers are 64-bit, in {}..={}",
                    shown(cx, node),
                    i64::MIN,
                    i64::MAX
                ),
            )
        }),
        other => Err(cx.at(
            node,
            field,
            format!("expected a whole number, got {} ({})", kind(other), shown(cx, node)),
        )),
    }
}

/// An integer in `range`, with a message saying the range.
pub(crate) fn int_in(
    cx: &Cx<'_>,
    node: &Node<'_>,
    field: &str,
    range: std::ops::RangeInclusive<i64>,
) -> Result<i64, SpecError> {
    let v = int(cx, node, field).map_err(|e| SpecError {
        message: format!(
            "{}; allowed: a whole number in {}..={}",
            e.message,
            range.start(),
            range.end()
        ),
        ..e
    })?;
    if !range.contains(&v) {
        return Err(cx.at(
            node,
            field,
            format!(
                "{v} is out of range: must be a whole number in {}..={}",
                range.start(),
                range.end()
            ),
        ));
    }
    Ok(v)
}

/// A finite number (an integer is fine); NaN and infinities are named as such.
pub(crate) fn number(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<f64, SpecError> {
    match node.get_ref() {
        DeValue::Integer(_) => Ok(int(cx, node, field)? as f64),
        DeValue::Float(f) => {
            let x: f64 = f
                .as_str()
                .parse()
                .map_err(|_| cx.at(node, field, format!("`{}` is not a number", f.as_str())))?;
            if x.is_finite() { Ok(x) } else { Err(cx.at(node, field, non_finite(x))) }
        }
        other => Err(cx.at(
            node,
            field,
            format!("expected a number, got {} ({})", kind(other), shown(cx, node)),
        )),
    }
}

/// The message for a NaN or infinite value.
pub(crate) fn non_finite(x: f64) -> String {
    format!(
        "{x} is not allowed: give a finite number (NaN and infinities are rejected everywhere in a spec)"
    )
}

/// A string.
pub(crate) fn string<'a>(
    cx: &Cx<'_>,
    node: &'a Node<'_>,
    field: &str,
) -> Result<&'a str, SpecError> {
    node.get_ref().as_str().ok_or_else(|| {
        cx.at(
            node,
            field,
            format!("expected a string, got {} ({})", kind(node.get_ref()), shown(cx, node)),
        )
    })
}

/// A boolean.
pub(crate) fn boolean(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<bool, SpecError> {
    node.get_ref().as_bool().ok_or_else(|| {
        cx.at(
            node,
            field,
            format!("expected true or false, got {} ({})", kind(node.get_ref()), shown(cx, node)),
        )
    })
}

/// An array of nodes.
pub(crate) fn array<'a, 'i>(
    cx: &Cx<'_>,
    node: &'a Node<'i>,
    field: &str,
) -> Result<&'a [Node<'i>], SpecError> {
    match node.get_ref() {
        DeValue::Array(a) => Ok(a),
        other => Err(cx.at(
            node,
            field,
            format!("expected an array, got {} ({})", kind(other), shown(cx, node)),
        )),
    }
}

/// An array of strings.
pub(crate) fn strings(cx: &Cx<'_>, node: &Node<'_>, field: &str) -> Result<Vec<String>, SpecError> {
    array(cx, node, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| string(cx, x, &format!("{field}.{i}")).map(str::to_string))
        .collect()
}

/// A node as JSON (for config overrides and foreign serde types). NaN, infinities, integers
/// beyond 64 bits and dates are errors naming the field, wherever they sit in the value.
pub(crate) fn to_json(
    cx: &Cx<'_>,
    node: &Node<'_>,
    field: &str,
) -> Result<serde_json::Value, SpecError> {
    use serde_json::Value as J;
    Ok(match node.get_ref() {
        DeValue::String(s) => J::String(s.to_string()),
        DeValue::Integer(_) => J::from(int(cx, node, field)?),
        DeValue::Float(_) => {
            let x = number(cx, node, field)?;
            J::Number(serde_json::Number::from_f64(x).expect("finite"))
        }
        DeValue::Boolean(b) => J::Bool(*b),
        DeValue::Datetime(_) => {
            return Err(cx.at(
                node,
                field,
                "dates are not allowed here: give a number, string or boolean",
            ));
        }
        DeValue::Array(a) => J::Array(
            a.iter()
                .enumerate()
                .map(|(i, x)| to_json(cx, x, &format!("{field}.{i}")))
                .collect::<Result<_, _>>()?,
        ),
        DeValue::Table(t) => J::Object(
            t.iter()
                .map(|(k, v)| {
                    Ok((k.get_ref().to_string(), to_json(cx, v, &join(field, k.get_ref()))?))
                })
                .collect::<Result<_, SpecError>>()?,
        ),
    })
}

/// Deserialises a node into a serde type (the spec's foreign tables, e.g. `[features]`), with
/// the error at the offending key or value, named `prefix.key`.
pub(crate) fn deserialize<T: serde::de::DeserializeOwned>(
    cx: &Cx<'_>,
    node: &Node<'_>,
    prefix: &str,
) -> Result<T, SpecError> {
    // NaN and infinities first: serde would take them as numbers and say nothing of the field.
    to_json(cx, node, prefix)?;
    T::deserialize(toml::de::ValueDeserializer::from(node.clone())).map_err(|e| {
        let span = e.span().unwrap_or(node.span());
        cx.err(Some(span.clone()), key_at(cx, span.start, prefix), e.message().trim().to_string())
    })
}

/// The dotted name of the key written at or just before byte `offset` (the key of a `key =
/// value` line), under `prefix`.
fn key_at(cx: &Cx<'_>, offset: usize, prefix: &str) -> String {
    let line_start = cx.text[..offset.min(cx.text.len())].rfind('\n').map_or(0, |i| i + 1);
    let line = &cx.text[line_start..];
    let line = line.split('\n').next().unwrap_or("");
    match line.split_once('=') {
        Some((k, _)) if !k.trim().starts_with('[') && !k.trim().is_empty() => {
            join(prefix, k.trim().trim_matches('"'))
        }
        _ => prefix.to_string(),
    }
}
