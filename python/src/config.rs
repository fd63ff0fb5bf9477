//! `gearsim.Config`: a model configuration ([`ModelConfig`]) held by Python. It reads and
//! writes the TOML and JSON the CLI reads (`gearsim simulate --config FILE`), and `set` is the
//! CLI's `--set PATH=VALUE`: the same path rules, checks and messages.

use std::path::PathBuf;

use gearsim_core::ModelConfig;
use pyo3::prelude::*;
use pyo3::types::PyType;

use crate::convert;
use crate::errors::{argument_error, config_error, config_error_in};

/// A gearbox model configuration: what `gearsim preset NAME` prints and `--config` reads.
///
/// Make one with `gearsim.preset(name)`, `Config.from_toml(text)`, `Config.from_json(text)`
/// or `Config.from_file(path)`; change it with `set(path, value)` (dotted paths, 0-based
/// indices: `defects.0.size`, `meshes.1.gap_m`); write it with `to_toml()`. Every value is
/// checked when set, and the whole model when it is validated or simulated.
#[pyclass(module = "gearsim", name = "Config", from_py_object)]
#[derive(Clone)]
pub struct Config {
    /// The configuration.
    pub inner: ModelConfig,
}

impl Config {
    /// `self` after the CLI's `--set` overrides `items` (`PATH=VALUE`).
    fn overridden(&self, py: Python<'_>, items: &[String]) -> PyResult<ModelConfig> {
        self.inner.with_overrides(items).map_err(|e| config_error(py, &e))
    }
}

#[pymethods]
impl Config {
    /// Parses a TOML model (as `gearsim preset` writes and `--config` reads).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        ModelConfig::from_toml_str(text)
            .map(|inner| Self { inner })
            .map_err(|e| config_error(py, &e))
    }

    /// Parses a JSON model (the form stored in datasets' `gearsim.base_config`).
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        ModelConfig::from_json_str(text)
            .map(|inner| Self { inner })
            .map_err(|e| config_error(py, &e))
    }

    /// Reads a model file, TOML or (by a `.json` name) JSON, as `--config` does.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(&path).map_err(|e| {
            PyErr::from(std::io::Error::new(e.kind(), format!("reading {shown}: {e}")))
        })?;
        let parsed = if path.extension().is_some_and(|e| e == "json") {
            ModelConfig::from_json_str(&text)
        } else {
            ModelConfig::from_toml_str(&text)
        };
        parsed.map(|inner| Self { inner }).map_err(|e| config_error_in(py, &e, Some(&shown)))
    }

    /// The configuration as TOML, every field written (defaults filled in).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// The configuration as JSON.
    fn to_json(&self) -> String {
        serde_json::to_string(&self.inner).expect("config serialises")
    }

    /// The configuration as nested dicts and lists (a copy: changing it changes nothing here).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::serde_to_py(py, &self.inner)
    }

    /// Builds a configuration from nested dicts and lists (as `to_dict` gives).
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let py = d.py();
        let value = convert::from_py(d, "")?;
        serde_json::from_value(value)
            .map(|inner| Self { inner })
            .map_err(|e| config_error(py, &gearsim_core::ConfigError::Parse(e.to_string())))
    }

    /// The value at a dotted path (`defects.0.size`).
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        let mut at = serde_json::to_value(&self.inner).expect("config serialises");
        for part in path.split('.') {
            let next = match &mut at {
                serde_json::Value::Object(m) => m.remove(part),
                serde_json::Value::Array(a) => {
                    part.parse::<usize>().ok().filter(|&i| i < a.len()).map(|i| a.swap_remove(i))
                }
                _ => None,
            };
            at = next.ok_or_else(|| {
                argument_error(
                    py,
                    "path",
                    format!("`{path}` names no value of the model (at `{part}`)"),
                )
            })?;
        }
        convert::to_py(py, &at)
    }

    /// Sets the value at a dotted path, as `--set PATH=VALUE` does, and returns the config
    /// (so calls chain). A path or value the model does not accept raises `ConfigError`
    /// naming the path; the config is then unchanged.
    fn set<'py>(
        mut slf: PyRefMut<'py, Self>,
        path: &str,
        value: &Bound<'py, PyAny>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let item = override_item(path, value)?;
        slf.inner = slf.overridden(value.py(), &[item])?;
        Ok(slf)
    }

    /// Sets several `(path, value)` pairs in order, as that many `--set` do (at the cost of
    /// one), and returns the config; unchanged if any is refused.
    fn update<'py>(
        mut slf: PyRefMut<'py, Self>,
        items: Vec<(String, Bound<'py, PyAny>)>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let py = slf.py();
        let items = items.iter().map(|(p, v)| override_item(p, v)).collect::<PyResult<Vec<_>>>()?;
        slf.inner = slf.overridden(py, &items)?;
        Ok(slf)
    }

    /// A copy with the CLI's overrides applied, each `"PATH=VALUE"` exactly as after `--set`.
    fn with_overrides(&self, py: Python<'_>, overrides: Vec<String>) -> PyResult<Self> {
        Ok(Self { inner: self.overridden(py, &overrides)? })
    }

    /// Validates the model as a run would: raises `ConfigError`, or returns its warnings
    /// (`warning [code]: `field`: message`), the ones `gearsim simulate` prints.
    fn validate(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let (_, warnings) =
            gearsim_core::validate(&self.inner).map_err(|e| config_error(py, &e))?;
        Ok(warnings.iter().map(|w| w.to_string()).collect())
    }

    /// A copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.extract::<Config>().is_ok_and(|o| o.inner == self.inner)
    }

    /// Pickles as its JSON (for multiprocessing).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let cls = py.get_type::<Config>();
        Ok((cls.getattr("from_json")?, (self.to_json(),)))
    }

    fn __repr__(&self) -> String {
        let gears: Vec<&str> = self.inner.gears.iter().map(|g| g.name.as_str()).collect();
        format!(
            "Config(gears=[{}], defects={}, t_end_s={}, dt_s={})",
            gears.join(", "),
            self.inner.defects.len(),
            self.inner.sim.t_end_s,
            self.inner.sim.dt_s
        )
    }
}

/// `value` at `path` as the CLI's `--set` item `PATH=VALUE`, the value written as JSON (which
/// `--set` reads back exactly: floats print and parse to the same bits).
fn override_item(path: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    Ok(format!("{path}={}", convert::from_py(value, path)?))
}

/// A built-in model by name (`paper`, `rig`, `phm2009`; `gearsim.PRESETS` lists them).
#[pyfunction]
pub fn preset(py: Python<'_>, name: &str) -> PyResult<Config> {
    gearsim_core::presets::by_name(name).map(|inner| Config { inner }).ok_or_else(|| {
        argument_error(
            py,
            "name",
            format!(
                "unknown preset `{name}`; presets are: {}",
                gearsim_core::presets::PRESETS.join(", ")
            ),
        )
    })
}
