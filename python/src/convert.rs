//! Python values ↔ TOML values, configurations from Python arguments, and Rust errors as
//! Python exceptions.

use epimech::config::{Config, ConfigError};
use epimech::data::DataError;
use epimech::protocol::RunError;
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use pyo3::IntoPyObjectExt;
use std::path::{Path, PathBuf};

pyo3::create_exception!(
    epimech,
    SimulationError,
    pyo3::exceptions::PyRuntimeError,
    "A simulation that stopped: a step that would not converge even after Δt cuts, a \
     tissue that cannot be built or remodelled. `args[0]` says why."
);

/// A Python value as the TOML value of `key`; `key` names the culprit in errors.
pub fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    let wrong = |what: &str| {
        PyTypeError::new_err(format!(
            "{key}: cannot use {} ({what}) as a configuration value",
            v.repr().map_or_else(|_| "?".to_owned(), |r| r.to_string())
        ))
    };
    // bool first: Python's bool is a subclass of int.
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| wrong("an integer beyond 64 bits"));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.downcast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| wrong("a dict with a non-string key"))?;
            let sub = format!("{key}.{k}");
            t.insert(k, to_toml(&sub, &x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, x)| to_toml(&format!("{key}[{i}]"), x))
            .collect::<PyResult<_>>()
            .map(toml::Value::Array);
    }
    // numpy arrays (and anything array-like with `tolist`), e.g. `wound.centre`; numpy
    // scalars never get here (float64 is a float) or give a Python number back.
    if v.hasattr("__array__")? && v.hasattr("tolist")? {
        let plain = v.call_method0("tolist")?;
        if !plain.hasattr("__array__")? {
            return to_toml(key, &plain);
        }
    }
    // os.PathLike (pathlib.Path) for the path keys.
    if v.hasattr("__fspath__")? {
        let p: PathBuf = v.extract()?;
        return Ok(toml::Value::String(p.to_string_lossy().into_owned()));
    }
    // numpy scalars and other numbers: integers through __index__, reals through __float__.
    if v.hasattr("__index__")? {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(toml::Value::Integer(i));
        }
    }
    if v.hasattr("__float__")? {
        if let Ok(f) = v.extract::<f64>() {
            return Ok(toml::Value::Float(f));
        }
    }
    Err(wrong(&format!("of type {}", v.get_type().name()?)))
}

/// A TOML value as a plain Python object (tables as dicts, arrays as lists).
pub fn to_py(py: Python<'_>, v: &toml::Value) -> PyResult<PyObject> {
    Ok(match v {
        toml::Value::String(s) => s.into_py_any(py)?,
        toml::Value::Integer(i) => i.into_py_any(py)?,
        toml::Value::Float(f) => f.into_py_any(py)?,
        toml::Value::Boolean(b) => b.into_py_any(py)?,
        toml::Value::Datetime(d) => d.to_string().into_py_any(py)?,
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_py_any(py)?
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_py_any(py)?
        }
    })
}

/// Anything serialisable (a configuration, a summary) as a Python dict.
pub fn serde_to_py<T: serde::Serialize>(py: Python<'_>, x: &T) -> PyResult<PyObject> {
    let v = toml::Value::try_from(x).map_err(|e| PyValueError::new_err(e.to_string()))?;
    to_py(py, &v)
}

/// The configuration of `file` (or the default) with `assignments` (dotted key, Python
/// value) set on it, validated; errors name the key and the value.
pub fn config_from(
    file: Option<&Path>,
    assignments: &[(String, Bound<'_, PyAny>)],
) -> PyResult<Config> {
    let base = match file {
        Some(p) => Config::from_file(p).map_err(config_err)?,
        None => Config::default(),
    };
    let values = assignments
        .iter()
        .map(|(k, v)| Ok((k.clone(), to_toml(k, v)?)))
        .collect::<PyResult<Vec<_>>>()?;
    base.with_values(&values).map_err(config_err)
}

/// A configuration error: a missing file is `FileNotFoundError` (with the file name set),
/// anything else `ValueError` with the message naming the key and value.
pub fn config_err(e: ConfigError) -> PyErr {
    let msg = e.to_string();
    let mut cur: &ConfigError = &e;
    loop {
        match cur {
            ConfigError::File { source, .. } | ConfigError::SweepRun { source, .. } => cur = source,
            ConfigError::Io { path, source } => return io_err(path, source, msg),
            _ => return PyValueError::new_err(msg),
        }
    }
}

pub fn io_err(path: &Path, e: &std::io::Error, msg: String) -> PyErr {
    let file = path.to_string_lossy().into_owned();
    if e.kind() == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err((2, msg, file))
    } else {
        PyOSError::new_err((e.raw_os_error().unwrap_or(0), msg, file))
    }
}

pub fn data_err(e: DataError) -> PyErr {
    match &e {
        DataError::Io { path, err } => io_err(path, err, e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Errors of a run: what the configuration could not build is a `ValueError`, an output
/// that could not be written an `OSError`, a model that stopped a `SimulationError`.
pub fn run_err(e: impl Into<RunError>) -> PyErr {
    use epimech::protocol::ProtocolError;
    match e.into() {
        RunError::Config(c) => config_err(c),
        RunError::Mesh(m) => PyValueError::new_err(format!("tissue: {m}")),
        RunError::Model(m) | RunError::Protocol(ProtocolError::Model(m)) => model_err(m),
        // `RunError::from` makes this a model error; a host may hold it unconverted.
        RunError::Protocol(ProtocolError::PreconditionedWound(m)) => model_err(m),
        RunError::Observer(o) | RunError::Protocol(ProtocolError::Observer(o)) => {
            PyOSError::new_err(o)
        }
        RunError::Protocol(ProtocolError::NonFinite(e)) => SimulationError::new_err(e.to_string()),
        e @ RunError::Resume(_) => PyValueError::new_err(e.to_string()),
    }
}

/// A model error: a wound the tissue cannot take is a `ValueError`, anything else a
/// `SimulationError`.
fn model_err(m: epimech::model::ModelError) -> PyErr {
    use epimech::model::ModelError;
    match m {
        m @ ModelError::Wound { .. } => PyValueError::new_err(m.to_string()),
        // Numbers in their shortest form (`{:?}`): a Δt of 1e300 is not 301 digits.
        ModelError::Step {
            time,
            dt,
            cuts,
            reason,
        } => SimulationError::new_err(if dt == 0.0 {
            format!("the instantaneous (Δt = 0) solve at t = {time:?} s failed: {reason}")
        } else {
            format!("step at t = {time:?} s with dt = {dt:?} s failed after {cuts} cuts: {reason}")
        }),
        m => SimulationError::new_err(m.to_string()),
    }
}

/// `n × k` rows as a 2-D float array.
pub fn rows_f64<const K: usize>(py: Python<'_>, rows: &[[f64; K]]) -> PyResult<PyObject> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((rows.len(), K), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    a.into_pyarray(py).into_py_any(py)
}

/// `n × k` rows of indices as a 2-D int64 array.
pub fn rows_i64<const K: usize>(py: Python<'_>, rows: &[[usize; K]]) -> PyResult<PyObject> {
    let flat: Vec<i64> = rows.iter().flatten().map(|&i| i as i64).collect();
    let a = Array2::from_shape_vec((rows.len(), K), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    a.into_pyarray(py).into_py_any(py)
}
