//! Cases in process: `simulate` (one case, what `gearsim simulate` runs) and `simulate_many`
//! (a list of cases on a rayon pool). Both call [`gearsim_core::case::run_case_with`] with the
//! CLI's defaults (every signal, the power ledger, the sensor chain and features given), so
//! their numbers are the CLI's to the bit. The signals leave Rust as [`Column`]s, which numpy
//! reads in place.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use gearsim_core::ModelConfig;
use gearsim_core::acquisition::SensorChain;
use gearsim_core::case::{self, CaseError, CaseOutput, PostProcessor};
use gearsim_core::features::{FeatureError, FeatureSettings};
use gearsim_core::signals::{SignalBuffer, Summary, glob_match};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

use crate::config::Config;
use crate::errors::{argument_error, case_error, feature_error, settings_error};
use crate::{background, convert};

/// One signal's samples (float64), owned here and lent to numpy without a copy:
/// `numpy.asarray(column)` is a writable view whose `.base` keeps the column alive.
#[pyclass(module = "gearsim._native", frozen)]
pub struct Column {
    /// The samples; never resized, so the buffer stays where `ptr` says.
    data: Vec<f64>,
    /// Address of the first sample, taken from a unique borrow (numpy may write).
    ptr: usize,
}

impl Column {
    /// A column that owns `data`.
    pub fn new(mut data: Vec<f64>) -> Self {
        let ptr = data.as_mut_ptr() as usize;
        Self { data, ptr }
    }
}

#[pymethods]
impl Column {
    /// numpy's array interface (version 3): shape, little- or big-endian float64, the address.
    #[getter]
    fn __array_interface__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("version", 3)?;
        d.set_item("shape", (self.data.len(),))?;
        d.set_item("typestr", if cfg!(target_endian = "little") { "<f8" } else { ">f8" })?;
        d.set_item("data", (self.ptr, false))?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.data.len()
    }
}

/// Settings of type `T` given as TOML text (read as the CLI reads its `--sensor` and
/// `--features` files, by `from_toml`) or as a dict (its JSON form: `None` is an absent
/// option, which TOML cannot say). `table` names them in errors.
fn settings<T: serde::de::DeserializeOwned>(
    obj: &Bound<'_, PyAny>,
    table: &str,
    from_toml: impl FnOnce(&str) -> PyResult<T>,
) -> PyResult<T> {
    match obj.extract::<String>() {
        Ok(text) => from_toml(&text),
        Err(_) => serde_json::from_value(convert::from_py(obj, "")?)
            .map_err(|e| settings_error(obj.py(), table, e)),
    }
}

/// The post-processing settings of `sensor` (`[sensor]`, default: the solver output as it
/// is) and `features` (`[features]`, default: the built-in settings), and their
/// post-processor (which checks them).
fn post_processor(
    py: Python<'_>,
    sensor: Option<&Bound<'_, PyAny>>,
    features: Option<&Bound<'_, PyAny>>,
) -> PyResult<(SensorChain, FeatureSettings, PostProcessor)> {
    let chain = match sensor {
        None => SensorChain::default(),
        Some(s) => settings(s, "sensor", |text| {
            toml::from_str::<SensorChain>(text).map_err(|e| settings_error(py, "sensor", e))
        })?,
    };
    let settings = match features {
        None => FeatureSettings::default(),
        Some(f) => {
            let s: FeatureSettings = settings(f, "features", |text| {
                FeatureSettings::from_toml_str(text).map_err(|e| feature_error(py, &e))
            })?;
            s.validate().map_err(|e| feature_error(py, &e))?;
            s
        }
    };
    let post =
        PostProcessor::new(chain.clone(), settings.clone()).map_err(|e| feature_error(py, &e))?;
    Ok((chain, settings, post))
}

/// Checks that every pattern of `signals` matches a signal of `names`.
fn check_patterns(py: Python<'_>, patterns: &[String], names: &[&str]) -> PyResult<()> {
    for p in patterns {
        if !names.iter().any(|n| glob_match(p, n)) {
            return Err(argument_error(
                py,
                "signals",
                format!("`{p}` matches no signal of this model; signals are: {}", names.join(", ")),
            ));
        }
    }
    Ok(())
}

/// A signal buffer as a dict: names, units, `t_s` and one [`Column`] per signal (only those
/// matching `keep`, when given).
fn buffer_to_py<'py>(
    py: Python<'py>,
    buf: SignalBuffer,
    keep: Option<&[String]>,
) -> PyResult<Bound<'py, PyDict>> {
    let SignalBuffer { signals, t_s, columns } = buf;
    let (names, units, cols) = (PyList::empty(py), PyList::empty(py), PyList::empty(py));
    for (s, c) in signals.iter().zip(columns) {
        if keep.is_none_or(|k| k.iter().any(|p| glob_match(p, &s.name))) {
            names.append(&s.name)?;
            units.append(s.unit)?;
            cols.append(Column::new(c))?;
        }
    }
    let d = PyDict::new(py);
    d.set_item("names", names)?;
    d.set_item("units", units)?;
    d.set_item("t_s", Column::new(t_s))?;
    d.set_item("columns", cols)?;
    Ok(d)
}

/// A case as its worker hands it over: the output, the case's own wall time, and the summary
/// of every signal over the steady window.
struct Finished {
    out: CaseOutput,
    case_wall_s: f64,
    summaries: Vec<Summary>,
}

impl Finished {
    /// Takes the case's time from `started`, then summarises its signals: on the worker, so
    /// that `simulate_many`'s threads share that pass rather than leave it to the thread that
    /// converts the results (the case's time excludes it, as before, so the call overhead
    /// measured as wall time less `case_wall_s` still counts it).
    fn new(out: CaseOutput, started: Instant) -> Self {
        let case_wall_s = started.elapsed().as_secs_f64();
        let from = out.signals.index_at(out.model.config.sim.steady_start_s);
        let summaries = out.signals.columns.iter().map(|c| Summary::of(&c[from..])).collect();
        Self { out, case_wall_s, summaries }
    }
}

/// A finished case as the dict the Python `Case` is made of. The summary is the one
/// `gearsim simulate --json` prints (mean, RMS, minimum, maximum of every signal over the
/// steady window), the power ledger and solver counters likewise.
fn case_to_py<'py>(
    py: Python<'py>,
    Finished { out, case_wall_s, summaries }: Finished,
    post: &PostProcessor,
    keep: Option<&[String]>,
) -> PyResult<Bound<'py, PyDict>> {
    let named = out.named_features(&post.extractor);
    let CaseOutput { model, warnings, signals, record, stats, .. } = out;
    if let Some(k) = keep {
        let names: Vec<&str> = signals.signals.iter().map(|s| s.name.as_str()).collect();
        check_patterns(py, k, &names)?;
    }
    // Built directly (a serde round trip through JSON values was a third of the call's
    // overhead on a 0.1 s case); the keys are Summary's fields, as `--json` prints them.
    let summary = PyDict::new(py);
    for (s, sum) in signals.signals.iter().zip(&summaries) {
        let one = PyDict::new(py);
        one.set_item("mean", sum.mean)?;
        one.set_item("rms", sum.rms)?;
        one.set_item("min", sum.min)?;
        one.set_item("max", sum.max)?;
        summary.set_item(&s.name, one)?;
    }
    let d = PyDict::new(py);
    d.set_item("signals", buffer_to_py(py, signals, keep)?)?;
    d.set_item("record", buffer_to_py(py, record, None)?)?;
    d.set_item("feature_names", named.iter().map(|f| &f.name).collect::<Vec<_>>())?;
    d.set_item("feature_units", named.iter().map(|f| &f.unit).collect::<Vec<_>>())?;
    d.set_item("feature_values", named.iter().map(|f| f.value).collect::<Vec<_>>())?;
    d.set_item("summary", summary)?;
    let power = match &stats.power {
        Some(p) => {
            let p_py = convert::serde_to_py(py, p)?;
            p_py.set_item("efficiency", p.efficiency())?;
            p_py
        }
        None => py.None().into_bound(py),
    };
    d.set_item("power", power)?;
    d.set_item("solver", convert::serde_to_py(py, &stats.solver)?)?;
    d.set_item("steps", stats.steps)?;
    d.set_item("samples", stats.samples)?;
    d.set_item("wall_s", stats.wall_s)?;
    d.set_item("case_wall_s", case_wall_s)?;
    d.set_item("steps_per_s", stats.steps_per_s)?;
    d.set_item("steady_start_s", model.config.sim.steady_start_s)?;
    d.set_item("t_end_s", model.config.sim.t_end_s)?;
    let w: Vec<(&str, &str, &str, String)> = warnings
        .iter()
        .map(|w| (w.code, w.field.as_str(), w.message.as_str(), w.to_string()))
        .collect();
    d.set_item("warnings", w)?;
    d.set_item("config", Config { inner: model.config })?;
    Ok(d)
}

/// Runs one case as `gearsim simulate` does, with the GIL released; returns the dict of
/// `gearsim.Case`. `sensor` and `features` are the `[sensor]` and `[features]` tables (TOML
/// text or dicts), `seed` seeds the sensor noise, `signals` (patterns) the signals returned.
#[pyfunction]
#[pyo3(signature = (config, *, sensor=None, features=None, seed=0, signals=None))]
pub fn simulate<'py>(
    py: Python<'py>,
    config: PyRef<'py, Config>,
    sensor: Option<Bound<'py, PyAny>>,
    features: Option<Bound<'py, PyAny>>,
    seed: u64,
    signals: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = config.inner.clone();
    drop(config);
    let (_, _, mut post) = post_processor(py, sensor.as_ref(), features.as_ref())?;
    // One case runs on the caller's own thread (no hand-over to wait for): the solver's
    // cancel poll looks for Ctrl-C itself.
    let interrupt = background::Interrupt::default();
    let out = py.detach(|| {
        let started = Instant::now();
        let out = case::run_case_with(&cfg, &mut post, seed, &[], &|| interrupt.poll());
        out.map(|o| Finished::new(o, started))
    });
    interrupt.raised()?;
    let out = out.map_err(|e| case_error(py, &e))?;
    case_to_py(py, out, &post, signals.as_deref())
}

/// One case of [`simulate_many`] on a worker: its post-processor is the worker's, reused.
fn run_one(
    post: &mut Result<PostProcessor, FeatureError>,
    cfg: &ModelConfig,
    seed: u64,
    stop: &AtomicBool,
) -> Result<Finished, CaseError> {
    let started = Instant::now();
    let post = post.as_mut().map_err(|e| CaseError::Feature(e.clone()))?;
    let out = case::run_case_with(cfg, post, seed, &[], &|| stop.load(Ordering::Relaxed))?;
    Ok(Finished::new(out, started))
}

/// Runs `configs` on a pool of `threads` workers with the GIL released; each case is the one
/// [`simulate`] runs (the same numbers, whatever the thread count). Returns the cases' dicts
/// in order; a case that failed is its exception (with `index`) when `errors` is `"return"`,
/// else the first such exception is raised once all have run. `progress(done, total)` is
/// called after each case.
#[pyfunction]
#[pyo3(signature = (configs, *, threads=1, sensor=None, features=None, seeds=None, signals=None, errors="raise", progress=None))]
pub fn simulate_many<'py>(
    py: Python<'py>,
    configs: Vec<PyRef<'py, Config>>,
    threads: usize,
    sensor: Option<Bound<'py, PyAny>>,
    features: Option<Bound<'py, PyAny>>,
    seeds: Option<Vec<u64>>,
    signals: Option<Vec<String>>,
    errors: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if !(1..=sweep::runner::MAX_THREADS).contains(&threads) {
        let max = sweep::runner::MAX_THREADS;
        return Err(argument_error(py, "threads", format!("{threads}: must be in 1..={max}")));
    }
    if !matches!(errors, "raise" | "return") {
        return Err(argument_error(py, "errors", format!("`{errors}`: `raise` or `return`")));
    }
    let cfgs: Vec<ModelConfig> = configs.iter().map(|c| c.inner.clone()).collect();
    drop(configs);
    let seeds = seeds.unwrap_or_else(|| vec![0; cfgs.len()]);
    if seeds.len() != cfgs.len() {
        let msg = format!("{} seeds for {} configs", seeds.len(), cfgs.len());
        return Err(argument_error(py, "seeds", msg));
    }
    // Feature names depend on the model and the settings only: one post-processor names all.
    let (chain, settings, names) = post_processor(py, sensor.as_ref(), features.as_ref())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("gearsim-py-{i}"))
        .build()
        .map_err(|e| {
            crate::errors::sweep_error(
                py,
                &sweep::SweepError::ThreadPool { threads, message: e.to_string() },
            )
        })?;
    let stop = AtomicBool::new(false);
    let total = cfgs.len();
    // Each case is handed over as it finishes and made into Python objects then, while the
    // workers run on: the hand-over is no serial tail after the pool's last case.
    let mut slots: Vec<Option<Result<Bound<'py, PyAny>, CaseError>>> =
        (0..total).map(|_| None).collect();
    let mut done = 0usize;
    background::run(
        py,
        &stop,
        |msgs: background::Messages<(usize, Result<Finished, CaseError>), ()>| {
            let msgs = &msgs;
            pool.install(|| {
                cfgs.par_iter().zip(&seeds).enumerate().for_each_init(
                    || PostProcessor::new(chain.clone(), settings.clone()),
                    |post, (index, (cfg, &seed))| {
                        msgs.send((index, run_one(post, cfg, seed, &stop)));
                    },
                )
            })
        },
        // The caller's `py`: the waiting thread is attached whenever it calls this.
        |_, (index, out)| {
            slots[index] = Some(match out {
                Ok(o) => Ok(case_to_py(py, o, &names, signals.as_deref())?.into_any()),
                Err(e) => Err(e),
            });
            done += 1;
            match &progress {
                Some(f) => f.call1((done, total)).map(|_| ()),
                None => Ok(()),
            }
        },
    )?;
    let mut first_error = None;
    let mut results = Vec::with_capacity(total);
    for (index, out) in slots.into_iter().enumerate() {
        match out.expect("every case reports") {
            Ok(case) => results.push(case),
            Err(e) if matches!(e, CaseError::Sim(gearsim_core::SimError::Cancelled { .. })) => {
                return Err(case_error(py, &e));
            }
            Err(e) => {
                let err = case_error(py, &e);
                let value = err.value(py).clone().into_any();
                value.setattr("index", index)?;
                if first_error.is_none() {
                    first_error = Some(err);
                }
                results.push(value);
            }
        }
    }
    match first_error {
        Some(e) if errors == "raise" => Err(e),
        _ => Ok(results),
    }
}
