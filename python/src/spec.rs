//! Sweeps from Python: `gearsim.Spec` (a spec read and validated by [`Sweep::load`] or
//! [`Sweep::parse`], every case checked before anything runs), [`run_sweep`] (the dataset
//! `gearsim sweep SPEC --out DIR` writes: [`sweep::run`] with the same options) and
//! [`dry_run`] ([`sweep::dry_run`]).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use sweep::runner::CaseReport;
use sweep::{Progress, RunOptions, RunSummary, Shard, Sweep, SweepError};

use crate::background::{self, Messages};
use crate::config::Config;
use crate::errors::{argument_error, spec_error, sweep_error};

/// A sweep spec, read and validated: every case builds a valid model (a spec of over 100 000
/// cases: a spread sample), so a run of it does not stop on a bad value.
///
/// `Spec.load(path)` reads a spec file (model paths relative to its folder), `Spec.parse(text)`
/// spec text (model paths relative to `dir`). The format is docs/sweeps.md.
#[pyclass(module = "gearsim", name = "Spec", frozen)]
pub struct Spec {
    /// The loaded sweep.
    pub inner: Sweep,
}

#[pymethods]
impl Spec {
    /// Reads and validates a spec file, as `gearsim sweep PATH` does.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Sweep::load(&path).map(|inner| Self { inner }).map_err(|e| spec_error(py, &e))
    }

    /// Parses and validates spec text. `file` names it in errors, `dir` is where relative
    /// model paths start, `name` names a spec without a `name` key.
    #[staticmethod]
    #[pyo3(signature = (text, *, file="<spec>", dir=None, name="sweep"))]
    fn parse(
        py: Python<'_>,
        text: &str,
        file: &str,
        dir: Option<PathBuf>,
        name: &str,
    ) -> PyResult<Self> {
        let dir = dir.unwrap_or_else(|| PathBuf::from("."));
        Sweep::parse(text, file, &dir, name)
            .map(|inner| Self { inner })
            .map_err(|e| spec_error(py, &e))
    }

    /// The spec's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.spec.name
    }

    /// The spec hash (SHA-256 hex of its canonical JSON without the description).
    #[getter]
    fn hash(&self) -> &str {
        &self.inner.hash
    }

    /// Number of cases.
    #[getter]
    fn cases(&self) -> u64 {
        self.inner.plan.len()
    }

    /// The axes, in column order.
    #[getter]
    fn axes(&self) -> Vec<String> {
        self.inner.spec.axes.iter().map(|a| a.name.clone()).collect()
    }

    /// The feature columns `(name, unit)` every case row has.
    #[getter]
    fn feature_columns(&self) -> Vec<(String, String)> {
        self.inner.schema.feature_columns.clone()
    }

    /// The canonical spec JSON, as stored in the dataset (`_spec.json`, `gearsim.spec`).
    #[getter]
    fn canonical_json(&self) -> &str {
        &self.inner.canonical_json
    }

    /// The warnings `gearsim sweep` prints `(code, message)`, less those `[run]
    /// allow_warnings` and `allow` silence.
    #[pyo3(signature = (allow=Vec::new()))]
    fn warnings(&self, allow: Vec<String>) -> Vec<(String, String)> {
        self.inner.shown_warnings(&allow).map(|w| (w.code.clone(), w.message.clone())).collect()
    }

    /// Case `index` as a sweep worker runs it: its id, its `axis=value` description, and
    /// its resolved model (`config`), sensor chain and feature settings (`sensor`, `features`,
    /// dicts for `gearsim.simulate`).
    fn case<'py>(&self, py: Python<'py>, index: u64) -> PyResult<Bound<'py, PyDict>> {
        let total = self.inner.plan.len();
        if index >= total {
            return Err(argument_error(
                py,
                "index",
                format!("{index}: the spec has {total} cases"),
            ));
        }
        let c = self.inner.case_plan(index).map_err(|e| argument_error(py, "index", e))?;
        let d = PyDict::new(py);
        d.set_item("index", index)?;
        d.set_item("id", &c.id)?;
        d.set_item("description", self.inner.describe(&c.params))?;
        d.set_item("seed", c.params.seed)?;
        d.set_item("config", Config { inner: c.config })?;
        d.set_item("sensor", crate::convert::serde_to_py(py, &c.sensor)?)?;
        d.set_item("features", crate::convert::serde_to_py(py, &c.features)?)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Spec(name={:?}, cases={}, axes=[{}], hash={})",
            self.inner.spec.name,
            self.inner.plan.len(),
            self.axes().join(", "),
            &self.inner.hash[..12]
        )
    }
}

/// A progress event of a running sweep.
enum Event {
    /// The run starts: cases to run now, of the shard's.
    Start { todo: u64, selected: u64 },
    /// A case finished.
    Case(CaseReport),
}

/// The runner's progress, sent to the waiting Python thread.
struct Forward(Messages<Event, Result<RunSummary, Box<SweepError>>>);

impl Progress for Forward {
    fn start(&mut self, todo: u64, selected: u64) {
        self.0.send(Event::Start { todo, selected });
    }

    fn case_done(&mut self, report: &CaseReport) {
        self.0.send(Event::Case(report.clone()));
    }

    fn finish(&mut self) {}
}

/// An event as the dict the Python progress callback receives.
fn event_to_py<'py>(py: Python<'py>, e: Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match e {
        Event::Start { todo, selected } => {
            d.set_item("event", "start")?;
            d.set_item("todo", todo)?;
            d.set_item("selected", selected)?;
        }
        Event::Case(r) => {
            d.set_item("event", "case")?;
            d.set_item("index", r.index)?;
            d.set_item("status", r.status.as_str())?;
            d.set_item("wall_s", r.wall_s)?;
            d.set_item("error", r.error)?;
        }
    }
    Ok(d)
}

/// A shard `I/N` (default: all cases).
fn shard_of(py: Python<'_>, shard: Option<&str>) -> PyResult<Shard> {
    shard.map_or(Ok(Shard::ALL), |s| Shard::parse(s).map_err(|e| argument_error(py, "shard", e)))
}

/// Runs `spec` (its shard `shard`) into the dataset folder `out` on `threads` workers, with the
/// GIL released: what `gearsim sweep SPEC --out DIR` does with the same options. `progress`,
/// when given, is called with a dict per event (`start`, then `case` per finished case). Ctrl-C
/// stops the run cleanly (finished cases are saved; `resume=True` runs the rest) and raises
/// `KeyboardInterrupt`. Returns the run's summary.
#[pyfunction]
#[pyo3(signature = (spec, out, *, threads, shard=None, resume=false, retry_failed=false, break_lock=false, progress=None))]
pub fn run_sweep<'py>(
    py: Python<'py>,
    spec: &Bound<'py, Spec>,
    out: PathBuf,
    threads: usize,
    shard: Option<&str>,
    resume: bool,
    retry_failed: bool,
    break_lock: bool,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = RunOptions {
        out: out.clone(),
        threads,
        shard: shard_of(py, shard)?,
        resume: resume || retry_failed,
        retry_failed,
        break_lock,
    };
    let sweep = &spec.get().inner;
    let stop = AtomicBool::new(false);
    let s = background::run(
        py,
        &stop,
        |msgs| sweep::run(sweep, &opts, &mut Forward(msgs), &stop).map_err(Box::new),
        |py, e| match &progress {
            Some(f) => f.call1((event_to_py(py, e)?,)).map(|_| ()),
            None => Ok(()),
        },
    )?
    .map_err(|e| sweep_error(py, &e))?;
    let d = PyDict::new(py);
    d.set_item("out", out)?;
    d.set_item("selected", s.selected)?;
    d.set_item("skipped", s.skipped)?;
    d.set_item("ran", s.ran)?;
    d.set_item("simulations", s.simulations)?;
    d.set_item("counts", s.counts.clone())?;
    d.set_item("not_ok", s.not_ok)?;
    d.set_item("interrupted", s.interrupted)?;
    d.set_item("wall_s", s.wall_s)?;
    d.set_item("writer_s", s.writer_s)?;
    d.set_item("threads", s.threads)?;
    d.set_item("parts_written", s.parts_written)?;
    d.set_item("notes", s.notes.clone())?;
    Ok(d)
}

/// What `gearsim sweep SPEC --dry-run` prints, as a dict: the case counts, the first cases,
/// the solver's calibrated speed and the run-time estimate, the memory check. Writes nothing.
#[pyfunction]
#[pyo3(signature = (spec, *, threads, shard=None, first=10))]
pub fn dry_run<'py>(
    py: Python<'py>,
    spec: &Bound<'py, Spec>,
    threads: usize,
    shard: Option<&str>,
    first: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let shard = shard_of(py, shard)?;
    let sweep = &spec.get().inner;
    let stop = AtomicBool::new(false);
    let r = background::run(
        py,
        &stop,
        |_: Messages<(), _>| sweep::dry_run(sweep, shard, threads, first).map_err(Box::new),
        |_, ()| Ok(()),
    )?
    .map_err(|e| sweep_error(py, &e))?;
    let d = PyDict::new(py);
    d.set_item("total", r.total)?;
    d.set_item("selected", r.selected)?;
    d.set_item("simulations", r.simulations)?;
    d.set_item("first", r.first.clone())?;
    d.set_item("steps_per_s", r.steps_per_s)?;
    d.set_item("total_steps", r.total_steps)?;
    d.set_item("steps_sampled", r.steps_sampled)?;
    d.set_item("estimate_s", r.estimate_s)?;
    let largest = r.checked.map(|(n, (case, m))| (n, case, m.bytes, m.samples, m.columns));
    d.set_item("checked", largest)?;
    d.set_item("memory_limit", r.memory_limit.clone())?;
    d.set_item("memory_verdict", r.memory_verdict.as_ref().err().map(|e| e.to_string()))?;
    Ok(d)
}
