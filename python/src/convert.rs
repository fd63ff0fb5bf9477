//! JSON values across the boundary: what the libraries serialise (a config, the power ledger,
//! the solver counters) becomes Python dicts, lists and scalars, and what a Python caller
//! passes as a value or a settings table becomes JSON for serde.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::Value;

/// `v` as a Python object: objects are dicts (in their serialised order), arrays lists.
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(k, to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// Any serialisable value as a Python object.
pub fn serde_to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(v)
        .map_err(|e| PyTypeError::new_err(format!("cannot convert to Python: {e}")))?;
    to_py(py, &json)
}

/// A Python value as JSON: `None`, bools, ints, floats, strings, lists and tuples, and dicts
/// with string keys; numpy scalars convert through `__index__` / `__float__`. A NaN or
/// infinite float has no JSON form: it is an error naming `at`, the dotted path it sits at.
pub fn from_py(obj: &Bound<'_, PyAny>, at: &str) -> PyResult<Value> {
    let join = |k: &dyn std::fmt::Display| {
        if at.is_empty() { k.to_string() } else { format!("{at}.{k}") }
    };
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
        return Ok(Value::from(obj.extract::<i64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(map) = obj.cast::<PyDict>() {
        let mut out = serde_json::Map::new();
        for (k, item) in map.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("`{at}`: keys of a table must be strings, not {k}"))
            })?;
            let value = from_py(&item, &join(&key))?;
            out.insert(key, value);
        }
        return Ok(Value::Object(out));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(from_py(&item?, &join(&i))?);
        }
        return Ok(Value::Array(out));
    }
    // numpy's integer scalars are not `int`s but have `__index__`; its bool is not a `bool`.
    let type_name = obj.get_type().name()?.to_string();
    if type_name == "bool_" || type_name == "bool" {
        return Ok(Value::Bool(obj.is_truthy()?));
    }
    if obj.hasattr("__index__")? {
        return Ok(Value::from(obj.extract::<i64>()?));
    }
    if obj.is_instance_of::<PyFloat>() || obj.hasattr("__float__")? {
        let x: f64 = obj.extract()?;
        return serde_json::Number::from_f64(x).map(Value::Number).ok_or_else(|| {
            crate::errors::config_error(
                obj.py(),
                &gearsim_core::ConfigError::range(
                    at,
                    x,
                    "a finite number (NaN and infinities are not allowed)",
                ),
            )
        });
    }
    Err(PyTypeError::new_err(format!(
        "`{at}`: a {type_name} cannot be a configuration value (use a number, bool, string, list or dict)"
    )))
}
