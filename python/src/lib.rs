//! `epimech._epimech`: the Rust side of the `epimech` Python package
//! (`python/epimech/__init__.py` is its documented face).
//!
//! Every entry point validates its arguments before any work, returns errors as Python
//! exceptions (never a panic across the boundary: long work runs on a worker thread whose
//! panic is caught, see [`runs::detached`]) and releases the GIL while it computes.

mod convert;
mod runs;
mod session;
mod state;
mod tables;

use convert::{config_err, config_from, data_err, serde_to_py, to_toml, SimulationError};
use epimech::app::sweep::{merge_sweep, run_sweep_spec, Shard, SweepOptions};
use epimech::config::{Config, SweepSpec};
use epimech::data::Series;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3::IntoPyObjectExt;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

type Assignments<'py> = Vec<(String, Bound<'py, PyAny>)>;

/// The default configuration (paper Table 1 and our numerical choices) as a nested dict.
#[pyfunction]
fn default_config(py: Python<'_>) -> PyResult<PyObject> {
    serde_to_py(py, &Config::default())
}

/// The default configuration as commented TOML (what `epimech config` prints).
#[pyfunction]
fn default_toml() -> String {
    epimech::config::default_toml()
}

/// Every settable dotted key, sorted.
#[pyfunction]
fn config_keys() -> Vec<String> {
    Config::keys()
}

/// `key=value` as the CLI's `--set` reads it (the value in TOML syntax, else a bare
/// string): (key, Python value).
#[pyfunction]
fn parse_assignment(py: Python<'_>, text: &str) -> PyResult<(String, PyObject)> {
    let (key, value) = epimech::config::parse_assignment(text).map_err(config_err)?;
    Ok((key, convert::to_py(py, &value)?))
}

/// The configuration of `file` (TOML; default: the embedded one) with `assignments`
/// (dotted key, value) applied, validated, as a nested dict. Raises ValueError naming the
/// key and value, TypeError for a value of the wrong kind, FileNotFoundError for `file`.
#[pyfunction]
#[pyo3(signature = (file=None, assignments=Vec::new()))]
fn resolve_config(
    py: Python<'_>,
    file: Option<PathBuf>,
    assignments: Assignments<'_>,
) -> PyResult<PyObject> {
    let c = config_from(file.as_deref(), &assignments)?;
    serde_to_py(py, &c)
}

/// The resolved configuration as commented TOML, to save and run with the CLI.
#[pyfunction]
#[pyo3(signature = (file=None, assignments=Vec::new()))]
fn config_to_toml(file: Option<PathBuf>, assignments: Assignments<'_>) -> PyResult<String> {
    Ok(config_from(file.as_deref(), &assignments)?.to_commented_toml())
}

/// Runs the wound protocol. Returns a dict: timeseries (columns), summary, snapshots
/// (every `snapshot_every` steps after ablation, and the last), warnings, and
/// `interrupt`: the KeyboardInterrupt that stopped the run, or None.
#[pyfunction]
#[pyo3(signature = (file=None, assignments=Vec::new(), out=None, snapshot_every=30, force=false))]
fn run(
    py: Python<'_>,
    file: Option<PathBuf>,
    assignments: Assignments<'_>,
    out: Option<PathBuf>,
    snapshot_every: usize,
    force: bool,
) -> PyResult<PyObject> {
    let config = config_from(file.as_deref(), &assignments)?;
    let (o, interrupt) = runs::run(py, &config, out.as_deref(), force, snapshot_every)?;
    run_dict(py, &o, &config, interrupt)
}

/// Goes on with the stopped run in `out` from its checkpoint (`epimech run --resume`).
/// Returns `run`'s dict: the timeseries of the whole run, the snapshots (every
/// `snapshot_every` steps) of the part after the checkpoint.
#[pyfunction]
#[pyo3(signature = (out, snapshot_every=30))]
fn resume(py: Python<'_>, out: PathBuf, snapshot_every: usize) -> PyResult<PyObject> {
    let (o, config, interrupt) = runs::resume(py, &out, snapshot_every)?;
    run_dict(py, &o, &config, interrupt)
}

/// A run's outcome as the dict `run` and `resume` return.
fn run_dict(
    py: Python<'_>,
    o: &runs::Outcome,
    config: &epimech::config::Config,
    interrupt: Option<PyErr>,
) -> PyResult<PyObject> {
    let d = PyDict::new(py);
    d.set_item("timeseries", runs::timeseries_to_py(py, &o.keep.records)?)?;
    d.set_item("summary", runs::summary_to_py(py, &o.summary)?)?;
    let snaps = o
        .keep
        .snapshots
        .iter()
        .map(|s| runs::snapshot_to_py(py, s))
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("snapshots", PyList::new(py, snaps)?)?;
    d.set_item("warnings", o.warnings.clone())?;
    d.set_item("config", serde_to_py(py, config)?)?;
    d.set_item("interrupt", interrupt.map(|e| e.into_value(py)))?;
    d.into_py_any(py)
}

/// A run's folder as `epimech run` writes it: (summary, config) from its `summary.toml`
/// (`[result]` and `[config]`), for `epimech.load_run`.
#[pyfunction]
fn read_summary(py: Python<'_>, dir: PathBuf) -> PyResult<(PyObject, PyObject)> {
    let path = dir.join("summary.toml");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| convert::io_err(&path, &e, format!("{}: {e}", path.display())))?;
    let root: toml::Table = toml::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    let part = |k: &str| {
        root.get(k)
            .filter(|v| v.is_table())
            .ok_or_else(|| PyValueError::new_err(format!("{}: no [{k}] table", path.display())))
    };
    let summary = convert::to_py(py, part("result")?)?;
    let d = summary.bind(py).downcast::<PyDict>()?;
    for k in ["closure_criterion", "closure_time_s"] {
        if !d.contains(k)? {
            d.set_item(k, py.None())?;
        }
    }
    // A run stored before keys moved reads as the configuration it is now (config/moved.rs).
    let mut config = part("config")?.as_table().expect("filtered above").clone();
    epimech::config::move_old_keys(&mut config)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    Ok((summary, convert::to_py(py, &toml::Value::Table(config))?))
}

/// A measured series (`time_min, area_percent[, std_percent]` CSV) as (times_s, values,
/// std or None), values relative (1.0 = 100 %); `"embedded"` is the series built in.
/// Errors name the file and line.
#[pyfunction]
fn read_series(py: Python<'_>, path: PathBuf) -> PyResult<PyObject> {
    let s = Series::from_setting(&path).map_err(data_err)?;
    let std = s.std.map(|v| v.into_pyarray(py).into_any());
    (s.times_s.into_pyarray(py), s.values.into_pyarray(py), std).into_py_any(py)
}

/// A sweep from a TOML file or from a dict of the same layout.
fn sweep_spec(spec: &Bound<'_, PyAny>) -> PyResult<SweepSpec> {
    if let Ok(p) = spec.extract::<PathBuf>() {
        return SweepSpec::from_file(&p).map_err(config_err);
    }
    let v = to_toml("sweep", spec)?;
    let s: SweepSpec = v
        .try_into()
        .map_err(|e| PyValueError::new_err(format!("sweep: {e}")))?;
    s.check().map_err(config_err)?;
    Ok(s)
}

/// Runs a sweep into `out` (members in parallel on `jobs` threads, resumable), or only
/// `shard = (I, N)` of it. Returns the path of its table.
#[pyfunction]
#[pyo3(signature = (spec, out, jobs=None, shard=None))]
fn sweep(
    py: Python<'_>,
    spec: &Bound<'_, PyAny>,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<(usize, usize)>,
) -> PyResult<PyObject> {
    let spec = sweep_spec(spec)?;
    let shard = shard
        .map(|(i, n)| Shard::parse(&format!("{i}/{n}")))
        .transpose()
        .map_err(PyValueError::new_err)?;
    if jobs == Some(0) {
        return Err(PyValueError::new_err("jobs = 0 must be ≥ 1"));
    }
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = SweepOptions {
        jobs,
        cancel: Some(cancel.clone()),
        shard,
    };
    let report = runs::detached(py, &cancel, || {
        run_sweep_spec(&spec, &out, &opts).map_err(|e| e.to_string())
    })?
    .map_err(PyOSError::new_err)?;
    let table = shard.map_or_else(|| "sweep.csv".to_owned(), |s| s.file_name());
    let d = PyDict::new(py);
    d.set_item("table", out.join(table))?;
    d.set_item("ran", report.ran)?;
    d.set_item("failed", report.failed())?;
    d.set_item("missing", 0)?;
    d.set_item("rows", report.rows.len())?;
    d.set_item("warnings", report.warnings)?;
    d.into_py_any(py)
}

/// Joins shards' folders into `out`; returns the table's path and the missing count.
#[pyfunction]
fn merge(
    py: Python<'_>,
    spec: &Bound<'_, PyAny>,
    dirs: Vec<PathBuf>,
    out: PathBuf,
) -> PyResult<PyObject> {
    let spec = sweep_spec(spec)?;
    let (report, missing) = py
        .allow_threads(|| merge_sweep(&spec, &dirs, &out).map_err(|e| e.to_string()))
        .map_err(PyOSError::new_err)?;
    let d = PyDict::new(py);
    d.set_item("table", out.join("sweep.csv"))?;
    d.set_item("missing", missing)?;
    d.set_item("ran", 0)?;
    // A missing member is a failed row of the table, but not a run that failed.
    d.set_item("failed", report.failed() - missing)?;
    d.set_item("rows", report.rows.len())?;
    d.set_item("warnings", report.warnings)?;
    d.into_py_any(py)
}

/// The data loop of `epimech diagnose` on `data`: fit, residual analysis, candidate
/// effects; writes `out/report.md` and pictures. Returns a dict: report (path), verdict
/// figures, simulations, wall_s.
#[pyfunction]
#[pyo3(signature = (data, file=None, assignments=Vec::new(), out=PathBuf::from("out/diagnose")))]
fn diagnose(
    py: Python<'_>,
    data: PathBuf,
    file: Option<PathBuf>,
    assignments: Assignments<'_>,
    out: PathBuf,
) -> PyResult<PyObject> {
    use epimech::fit::selection::LoopOptions;
    let series = Series::from_setting(&data).map_err(data_err)?;
    let config = config_from(file.as_deref(), &assignments)?;
    // The loop's simulations stop on this flag; Ctrl-C sets it (see `runs::detached`).
    let cancel = &epimech::fit::INTERRUPT;
    cancel.store(false, std::sync::atomic::Ordering::Relaxed);
    let d = runs::detached(py, cancel, || {
        // Progress lines on stderr, as `epimech diagnose` prints them (a loop takes
        // minutes).
        let d = epimech::fit::selection::diagnose_with(
            &series,
            &config,
            &LoopOptions::shipped(),
            &epimech::fit::SimCache::reporting(),
        );
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return Err("interrupted: no report written".to_owned());
        }
        std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
        epimech::app::diagnose::write_diagnosis(&d, &config, &out).map_err(|e| e.to_string())?;
        Ok::<_, String>(d)
    })?
    .map_err(PyOSError::new_err)?;
    let r = PyDict::new(py);
    r.set_item("report", out.join("report.md"))?;
    r.set_item("simulations", d.simulations)?;
    r.set_item("wall_s", d.wall_seconds)?;
    r.set_item("base_chi2", d.base.fit.chi2())?;
    r.set_item("base_bic", d.base.bic)?;
    let c = PyList::empty(py);
    for m in &d.candidates {
        let e = PyDict::new(py);
        e.set_item("name", &m.name)?;
        e.set_item("chi2", m.fit.chi2())?;
        e.set_item("bic", m.bic)?;
        e.set_item("structured", m.stats.structured())?;
        c.append(e)?;
    }
    r.set_item("candidates", c)?;
    r.set_item("chosen", d.chosen().map(|m| m.name.clone()))?;
    r.into_py_any(py)
}

#[pymodule]
fn _epimech(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<session::Session>()?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add_function(wrap_pyfunction!(default_toml, m)?)?;
    m.add_function(wrap_pyfunction!(config_keys, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(config_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(read_series, m)?)?;
    m.add_function(wrap_pyfunction!(read_summary, m)?)?;
    m.add_function(wrap_pyfunction!(parse_assignment, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose, m)?)?;
    Ok(())
}
