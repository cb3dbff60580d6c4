//! `rigidswarm._rigidswarm`: the native half of the Python package. Each function calls
//! the same library code as the `swarm` command that does the same thing, so that the
//! numbers, the files and the refusals are the same; the Python half (`rigidswarm/`)
//! turns what it returns into numpy arrays.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

/// A message as `swarm` prints it after `swarm: error: ` (the error and its causes).
fn message(error: impl Into<anyhow::Error>) -> String {
    format!("{:#}", error.into())
}

fn value_error(error: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(message(error))
}

/// `swarm rigidity` on one framework: its JSON report.
#[pyfunction(name = "rigidity")]
#[pyo3(signature = (positions, edges=None, weights=None, params=None))]
fn framework_rigidity(
    py: Python<'_>,
    positions: Vec<[f64; 3]>,
    edges: Option<Vec<[usize; 2]>>,
    weights: Option<Vec<f64>>,
    params: Option<&str>,
) -> PyResult<String> {
    let params = params
        .map(|text| {
            serde_json::from_str(text)
                .map_err(|e| PyValueError::new_err(format!("invalid framework: params: {e}")))
        })
        .transpose()?;
    let input = ::rigidity::analysis::FrameworkInput {
        positions,
        edges,
        weights,
        params,
    };
    let report = py
        .detach(|| ::rigidity::analysis::analyse(&input))
        .map_err(|e| PyValueError::new_err(format!("invalid framework: {e}")))?;
    serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// `set` as `--set` assignments: a dict `{"controller.law": "barrier", "seed": 3}` or a
/// list of `"KEY=VALUE"` strings. A dict's values are written as TOML: bools as `true` /
/// `false`, numbers as Python prints them, strings as they are (as on the command line).
fn assignments(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else {
        return Ok(Vec::new());
    };
    if let Ok(dict) = set.cast::<PyDict>() {
        let mut out = Vec::with_capacity(dict.len());
        for (key, value) in dict.iter() {
            let key: String = key
                .extract()
                .map_err(|_| PyValueError::new_err(format!("set: key {key}: expected a string")))?;
            let text = if let Ok(b) = value.extract::<bool>() {
                b.to_string()
            } else if value.extract::<f64>().is_ok() || value.extract::<String>().is_ok() {
                value.str()?.to_string()
            } else {
                return Err(PyValueError::new_err(format!(
                    "set: {key} = {value}: expected a bool, a number or a string"
                )));
            };
            out.push(format!("{key}={text}"));
        }
        return Ok(out);
    }
    set.extract::<Vec<String>>().map_err(|_| {
        PyValueError::new_err("set: expected a dict {key: value} or a list of \"KEY=VALUE\"")
    })
}

/// A validated scenario: what `swarm check` and `swarm sim` load.
#[pyclass(frozen, module = "rigidswarm")]
struct Scenario {
    inner: scenario::Scenario,
    /// The TOML it came from, its name in messages and the overrides applied, so that a
    /// copy with another seed goes through the same validation.
    text: String,
    origin: String,
    overrides: Vec<String>,
}

impl Scenario {
    fn parse(
        text: String,
        origin: String,
        set: Vec<String>,
        seed: Option<u64>,
        duration: Option<f64>,
    ) -> PyResult<Self> {
        let overrides = scenario::with_run_flags(&set, duration, seed);
        let inner =
            scenario::Scenario::from_toml_str(&text, &origin, &overrides).map_err(value_error)?;
        Ok(Self {
            inner,
            text,
            origin,
            overrides,
        })
    }
}

#[pymethods]
impl Scenario {
    /// Reads a scenario file, applies the `KEY=VALUE` overrides of `set` (as `--set`), then
    /// `seed` and `duration`, and validates it.
    #[staticmethod]
    #[pyo3(signature = (path, set=None, seed=None, duration=None))]
    fn load(
        path: PathBuf,
        set: Option<&Bound<'_, PyAny>>,
        seed: Option<u64>,
        duration: Option<f64>,
    ) -> PyResult<Self> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(&path).map_err(|cause| {
            value_error(scenario::ConfigError::Read {
                path: origin.clone(),
                cause,
            })
        })?;
        Self::parse(text, origin, assignments(set)?, seed, duration)
    }

    /// As `load`, from TOML text.
    #[staticmethod]
    #[pyo3(signature = (text, set=None, seed=None, duration=None, origin="<string>"))]
    fn from_toml(
        text: String,
        set: Option<&Bound<'_, PyAny>>,
        seed: Option<u64>,
        duration: Option<f64>,
        origin: &str,
    ) -> PyResult<Self> {
        Self::parse(text, origin.to_owned(), assignments(set)?, seed, duration)
    }

    /// The same scenario with further overrides (e.g. another seed), validated again.
    #[pyo3(signature = (set=None, seed=None, duration=None))]
    fn with_overrides(
        &self,
        set: Option<&Bound<'_, PyAny>>,
        seed: Option<u64>,
        duration: Option<f64>,
    ) -> PyResult<Self> {
        let mut all = self.overrides.clone();
        all.extend(assignments(set)?);
        Self::parse(self.text.clone(), self.origin.clone(), all, seed, duration)
    }

    /// The start checks of `swarm check` (those that need the obstacles), and what it
    /// prints: `lines` as (label, text) pairs, and the start's figures.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let scenario = &self.inner;
        let report = py
            .detach(|| sim::check_start(scenario))
            .map_err(value_error)?;
        let lines = sim::check::check_lines(scenario, &report);
        let dict = PyDict::new(py);
        dict.set_item("ok", true)?;
        dict.set_item("scenario", &scenario.name)?;
        dict.set_item("n", scenario.n())?;
        dict.set_item("special", scenario.agents.special)?;
        let operators: Vec<usize> = scenario.operators.iter().map(|o| o.agent).collect();
        dict.set_item("operators", operators)?;
        dict.set_item("estimator", scenario.estimator.mode.as_str())?;
        dict.set_item("lambda7", report.lambda7)?;
        dict.set_item("lambda8", report.lambda8)?;
        dict.set_item("lambda_max", report.lambda_max)?;
        dict.set_item("edges", report.edges)?;
        dict.set_item("gram_min", report.gram_min)?;
        dict.set_item("gram_max", report.gram_max)?;
        let warnings: Vec<&str> = lines
            .iter()
            .filter(|(label, _)| *label == "warning")
            .map(|(_, text)| text.as_str())
            .collect();
        dict.set_item("warnings", warnings)?;
        dict.set_item(
            "lines",
            lines
                .iter()
                .map(|(label, text)| (*label, text.as_str()))
                .collect::<Vec<_>>(),
        )?;
        Ok(dict)
    }

    /// The resolved scenario (defaults filled in) as TOML, as a run's `config.toml`.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The resolved scenario as nested dicts and lists (the tables of `to_toml`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        toml_to_python(py, &resolved(&self.inner))
    }

    /// One value of the resolved scenario by its dotted key, as `--set` names it (e.g.
    /// `"controller.warmup"`, `"operators.0.agent"`); KeyError when there is none.
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let mut node = resolved(&self.inner);
        for segment in key.split('.') {
            let next = match &node {
                toml::Value::Table(table) => table.get(segment).cloned(),
                toml::Value::Array(items) => segment
                    .parse::<usize>()
                    .ok()
                    .and_then(|k| items.get(k).cloned()),
                _ => None,
            };
            node = next.ok_or_else(|| {
                PyKeyError::new_err(format!("{key}: no such key in the resolved scenario"))
            })?;
        }
        toml_to_python(py, &node)
    }

    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }

    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.overrides.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, n={}, seed={}, duration={} s)",
            self.inner.name,
            self.inner.n(),
            self.inner.seed,
            self.inner.duration
        )
    }
}

fn resolved(scenario: &scenario::Scenario) -> toml::Value {
    toml::Value::try_from(scenario).expect("a scenario always serializes")
}

fn toml_to_python<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(x) => x.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(toml_to_python(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(table) => {
            let dict = PyDict::new(py);
            for (key, item) in table {
                dict.set_item(key, toml_to_python(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// Runs `work` on its own thread with the interpreter released, looking at Python's
/// signals every 50 ms: on Ctrl-C (or any signal handler that raises) `stop` is raised,
/// the work ends as it does on `swarm`'s Ctrl-C (files written), and the exception is
/// handed back.
fn run_interruptible<T: Send + 'static>(
    py: Python<'_>,
    stop: Arc<AtomicBool>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let handle = std::thread::spawn(work);
    let mut interrupted = None;
    loop {
        let finished = py.detach(|| {
            for _ in 0..10 {
                if handle.is_finished() {
                    return true;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            false
        });
        if finished {
            break;
        }
        if interrupted.is_none()
            && let Err(e) = py.check_signals()
        {
            stop.store(true, Ordering::Relaxed);
            interrupted = Some(e);
        }
    }
    let result = handle
        .join()
        .map_err(|_| PyRuntimeError::new_err("the run panicked"))?;
    match interrupted {
        Some(e) => Err(e),
        None => Ok(result),
    }
}

/// `swarm sim`: runs the scenario in this process into `out` (claimed as `swarm sim`
/// claims it; `force` replaces an earlier run), with the plots and report page when
/// `report`. Returns the summary as JSON.
#[pyfunction]
#[pyo3(signature = (scenario, out, force=false, report=true))]
fn simulate(
    py: Python<'_>,
    scenario: &Scenario,
    out: PathBuf,
    force: bool,
    report: bool,
) -> PyResult<String> {
    let checked = scenario.inner.clone();
    py.detach(|| sim::check_start(&checked))
        .map_err(value_error)?;
    rundir::claim_run_dir(&out, force).map_err(value_error)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let dir = out.clone();
    let result = run_interruptible(py, stop, move || {
        let run = sim::run(&checked, &sim::RunOptions::quiet(&dir, &flag));
        if run.is_ok() && report {
            // As `swarm sim`: a page that cannot be drawn does not fail the run.
            let _ = report::report(&dir);
        }
        run
    })?;
    let summary = result.map_err(|e| PyRuntimeError::new_err(message(e)))?;
    serde_json::to_string(&summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The f64 values as little-endian bytes, for `numpy.frombuffer`.
fn f64_bytes<'py>(py: Python<'py>, values: impl Iterator<Item = f64>) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

fn table<'py>(py: Python<'py>, table: &report::Table) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("header", &table.header)?;
    dict.set_item("rows", table.rows())?;
    // Column after column: numpy reads it as [columns, rows].
    dict.set_item(
        "columns",
        f64_bytes(py, table.columns.iter().flatten().copied()),
    )?;
    Ok(dict)
}

/// `swarm report`'s reading of a run directory (the same checks, the same refusals),
/// without drawing: every table as bytes, the summary as JSON (the run's own, or
/// recomputed from the CSVs for a run killed before it wrote one).
#[pyfunction]
fn load_run<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let loaded = py.detach(|| -> Result<_, report::ReportError> {
        let data = report::RunData::load(&path)?;
        let summary = match &data.live_summary {
            Some(summary) => summary.clone(),
            None => report::recompute_summary(&data)?,
        };
        Ok((data, summary))
    });
    let (data, summary) = loaded.map_err(value_error)?;
    let dict = PyDict::new(py);
    dict.set_item("path", &path)?;
    dict.set_item("n", data.n())?;
    dict.set_item("name", &data.scenario.name)?;
    dict.set_item("config", data.scenario.to_toml())?;
    dict.set_item(
        "summary",
        serde_json::to_string(&summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
    )?;
    dict.set_item("completed", data.live_summary.is_some())?;
    dict.set_item("rigidity", table(py, &data.rigidity)?)?;
    dict.set_item("truth", table(py, &data.truth)?)?;
    dict.set_item("agents", table(py, &data.agents)?)?;
    let weights = PyDict::new(py);
    let w = &data.weights;
    weights.set_item("t", f64_bytes(py, w.time.iter().copied()))?;
    weights.set_item("u", f64_bytes(py, w.pair.iter().map(|p| p.0 as f64)))?;
    weights.set_item("v", f64_bytes(py, w.pair.iter().map(|p| p.1 as f64)))?;
    weights.set_item("w", f64_bytes(py, w.weight.iter().copied()))?;
    dict.set_item("weights", weights)?;
    let events = PyList::empty(py);
    for event in &data.events {
        events.append((
            event.time,
            event.kind.name(),
            event.kind.subject(),
            event.detail.as_str(),
        ))?;
    }
    dict.set_item("events", events)?;
    Ok(dict)
}

/// One run of a batch.
struct BatchRow {
    status: sim::batch::RunStatus,
    summary: Option<String>,
    error: Option<String>,
    dir: PathBuf,
}

fn batch_one(scenario: &scenario::Scenario, dir: &Path, stop: &AtomicBool) -> BatchRow {
    let row = |status, summary, error| BatchRow {
        status,
        summary,
        error,
        dir: dir.to_owned(),
    };
    if let Err(e) = sim::check_start(scenario) {
        return row(sim::batch::RunStatus::Error, None, Some(message(e)));
    }
    match sim::batch::run_one(scenario, dir, stop) {
        Ok((status, summary)) => row(status, serde_json::to_string(&summary).ok(), None),
        Err(e) => row(sim::batch::RunStatus::Error, None, Some(e)),
    }
}

/// `swarm batch`'s machinery: every scenario run in this process, `jobs` at a time, each
/// into `out/<k>-<name>-s<seed>`. Returns (status, summary JSON, error, run directory)
/// per scenario, in order; Ctrl-C stops the runs in flight and starts no more.
#[pyfunction]
#[pyo3(signature = (scenarios, out, jobs=None))]
#[allow(clippy::type_complexity)]
fn batch(
    py: Python<'_>,
    scenarios: Vec<PyRef<'_, Scenario>>,
    out: PathBuf,
    jobs: Option<usize>,
) -> PyResult<Vec<(String, Option<String>, Option<String>, PathBuf)>> {
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(PyValueError::new_err("jobs=0: at least one run at a time"));
    }
    let scenarios: Vec<scenario::Scenario> = scenarios.iter().map(|s| s.inner.clone()).collect();
    std::fs::create_dir_all(&out)
        .map_err(|e| PyValueError::new_err(format!("{}: cannot create: {e}", out.display())))?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let rows = run_interruptible(py, stop, move || {
        let dirs: Vec<PathBuf> = scenarios
            .iter()
            .enumerate()
            .map(|(k, s)| out.join(format!("{k:04}-{}-s{}", s.name, s.seed)))
            .collect();
        let rows = sim::batch::run_parallel(
            scenarios.len(),
            jobs,
            &flag,
            |k| batch_one(&scenarios[k], &dirs[k], &flag),
            |_| Ok::<(), ()>(()),
        )
        .unwrap_or_default();
        rows.into_iter()
            .zip(dirs)
            .map(|(row, dir)| {
                row.unwrap_or(BatchRow {
                    status: sim::batch::RunStatus::NotStarted,
                    summary: None,
                    error: None,
                    dir,
                })
            })
            .collect::<Vec<_>>()
    })?;
    Ok(rows
        .into_iter()
        .map(|r| (r.status.to_string(), r.summary, r.error, r.dir))
        .collect())
}

#[pymodule]
fn _rigidswarm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(framework_rigidity, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(load_run, m)?)?;
    m.add_function(wrap_pyfunction!(batch, m)?)?;
    m.add_class::<Scenario>()?;
    Ok(())
}
