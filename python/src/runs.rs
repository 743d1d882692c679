//! Whole runs from Python: the wound protocol on a worker thread while the calling thread
//! waits without the GIL and turns Ctrl-C into a cancelled run.

use crate::convert::{rows_f64, rows_i64, run_err, serde_to_py, SimulationError};
use epimech::app::folder::Existing;
use epimech::app::resume::resume_dir;
use epimech::app::run::run_to_dir_with;
use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::{Snapshot, StepRecord};
use epimech::protocol::{self, Observer, Summary};
use numpy::IntoPyArray;
use pyo3::exceptions::PyFileNotFoundError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3::IntoPyObjectExt;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

/// Runs `work` on a new thread; the caller's thread releases the GIL while it waits and
/// checks for signals every 50 ms and once `work` is done. On Ctrl-C (or any pending Python signal that raises)
/// it sets `cancel`, waits for `work` to wind down and returns the signal's exception.
/// A panic in `work` becomes a `SimulationError` rather than unwinding into Python.
pub fn detached<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (outcome, interrupt) = detached_keep(py, cancel, work);
    match interrupt {
        Some(e) => Err(e),
        None => outcome,
    }
}

/// [`detached`] that keeps what `work` returned after an interrupt (a run stopped at
/// its next step has a partial result worth handing back), with the signal's exception.
pub fn detached_keep<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> (PyResult<T>, Option<PyErr>) {
    std::thread::scope(|s| {
        // The worker says when it is done (or, by dropping the sender, that it panicked),
        // so that short work returns at once rather than at the next 50 ms tick.
        let (done, mut finished) = mpsc::channel::<()>();
        let handle = s.spawn(move || {
            let out = work();
            let _ = done.send(());
            out
        });
        let mut interrupt = None;
        loop {
            // The receiver moves in and out: it is `Send` but not `Sync`.
            let waited;
            (waited, finished) = py.allow_threads(move || {
                (finished.recv_timeout(Duration::from_millis(50)), finished)
            });
            if interrupt.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::Relaxed);
                    interrupt = Some(e);
                }
            }
            if !matches!(waited, Err(RecvTimeoutError::Timeout)) {
                break;
            }
        }
        let outcome = handle.join().map_err(|p| {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_default();
            SimulationError::new_err(format!("the simulation panicked (a bug): {msg}"))
        });
        (outcome, interrupt)
    })
}

/// Errors unless a configured input file exists, naming the key: the mesh reader's own
/// error would not say which setting pointed at the file.
pub fn check_input_files(c: &Config) -> PyResult<()> {
    if let Some(p) = &c.tissue.centres_file {
        if !Path::new(p).is_file() {
            return Err(PyFileNotFoundError::new_err((
                2,
                format!("tissue.centres_file = {p:?}: no such file"),
                p.clone(),
            )));
        }
    }
    Ok(())
}

/// Keeps every record, and snapshots after ablation: the first, every `every`-th and the
/// last step.
pub struct Keep {
    pub records: Vec<StepRecord>,
    pub snapshots: Vec<Snapshot>,
    every: usize,
    post_steps: usize,
    /// Whether the newest entry of `snapshots` is off the schedule (kept as the last).
    tail_off_schedule: bool,
}

impl Keep {
    pub fn new(every: usize) -> Self {
        Keep {
            records: Vec::new(),
            snapshots: Vec::new(),
            every,
            post_steps: 0,
            tail_off_schedule: false,
        }
    }
}

impl Observer for Keep {
    fn record(&mut self, r: &StepRecord, tissue: &Tissue) -> Result<(), String> {
        self.records.push(r.clone());
        if r.phase == "precondition" || self.every == 0 {
            return Ok(());
        }
        let on_schedule = self.post_steps % self.every == 0;
        self.post_steps += 1;
        if self.tail_off_schedule {
            self.snapshots.pop();
        }
        self.snapshots.push(tissue.snapshot(r.time_s, &r.phase));
        self.tail_off_schedule = !on_schedule;
        Ok(())
    }
}

/// What a run gives back to Python.
pub struct Outcome {
    pub summary: Summary,
    pub warnings: Vec<String>,
    pub keep: Keep,
}

/// Runs `config`, into `out` with every output file when given (an earlier run there is
/// refused, or replaced with `force`), else in memory only. After Ctrl-C the partial run
/// comes back with the interrupt's exception, for the caller to raise.
pub fn run(
    py: Python<'_>,
    config: &Config,
    out: Option<&Path>,
    force: bool,
    snapshot_every: usize,
) -> PyResult<(Outcome, Option<PyErr>)> {
    check_input_files(config)?;
    let cancel = AtomicBool::new(false);
    let existing = if force {
        Existing::Replace
    } else {
        Existing::Refuse
    };
    let (result, interrupt) = detached_keep(py, &cancel, || {
        let mut keep = Keep::new(snapshot_every);
        let r = match out {
            Some(dir) => run_to_dir_with(config, dir, &cancel, None, existing, &mut keep),
            None => protocol::run(config, &mut keep, &cancel).map(|s| (s, Vec::new())),
        };
        r.map(|(summary, warnings)| Outcome {
            summary,
            warnings,
            keep,
        })
    });
    match (result?.map_err(run_err), interrupt) {
        (Ok(o), i) => Ok((o, i)),
        (Err(_), Some(i)) => Err(i),
        (Err(e), None) => Err(e),
    }
}

/// Goes on with the stopped run in `dir` from its checkpoint (`run --resume`), with the
/// configuration it stored: the outcome's records are the whole run's, its snapshots
/// those after the checkpoint. After Ctrl-C as [`run`].
pub fn resume(
    py: Python<'_>,
    dir: &Path,
    snapshot_every: usize,
) -> PyResult<(Outcome, Config, Option<PyErr>)> {
    let cancel = AtomicBool::new(false);
    let (result, interrupt) = detached_keep(py, &cancel, || {
        let mut keep = Keep::new(snapshot_every);
        resume_dir(dir, &cancel, None, &mut keep).map(|r| {
            keep.records = r.records;
            let o = Outcome {
                summary: r.summary,
                warnings: r.warnings,
                keep,
            };
            (o, r.config)
        })
    });
    match (result?.map_err(run_err), interrupt) {
        (Ok((o, c)), i) => Ok((o, c, i)),
        (Err(_), Some(i)) => Err(i),
        (Err(e), None) => Err(e),
    }
}

/// The time series as columns of numpy arrays (`phase` as a list of str).
pub fn timeseries_to_py(py: Python<'_>, records: &[StepRecord]) -> PyResult<PyObject> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&StepRecord) -> f64| -> PyResult<PyObject> {
        records
            .iter()
            .map(f)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
            .into_py_any(py)
    };
    let icol = |f: &dyn Fn(&StepRecord) -> usize| -> PyResult<PyObject> {
        records
            .iter()
            .map(|r| f(r) as i64)
            .collect::<Vec<i64>>()
            .into_pyarray(py)
            .into_py_any(py)
    };
    d.set_item("time_s", col(&|r| r.time_s)?)?;
    d.set_item(
        "phase",
        PyList::new(py, records.iter().map(|r| r.phase.as_str()))?,
    )?;
    d.set_item("wound_area", col(&|r| r.wound_area)?)?;
    d.set_item("wound_area_rel", col(&|r| r.wound_area_rel)?)?;
    d.set_item("energy_total", col(&|r| r.energy_total)?)?;
    d.set_item("energy_elastic", col(&|r| r.energy_elastic)?)?;
    d.set_item("energy_area", col(&|r| r.energy_area)?)?;
    d.set_item("n_remodel", icol(&|r| r.n_remodel)?)?;
    d.set_item("newton_iterations", icol(&|r| r.newton_iterations)?)?;
    d.set_item("residual_norm", col(&|r| r.residual_norm)?)?;
    d.set_item("dt_s", col(&|r| r.dt_s)?)?;
    d.set_item("max_area_change", col(&|r| r.max_area_change)?)?;
    d.into_py_any(py)
}

/// A snapshot as a dict of arrays: `centres` (n, 2), `triangles` (m, 3), `cells` (list of
/// (k, 2) polygons), `cell_area_ratio` (n,), `bar_endpoints` (b, 2, 2), `bar_kind` (b,)
/// with 0 = nodal, 1 = vertex, 2 = wound edge, `bar_tension`, `bar_strain` (b,), `wound`
/// ((w, 2) or None), `time_s`, `phase`.
pub fn snapshot_to_py(py: Python<'_>, s: &Snapshot) -> PyResult<PyObject> {
    let d = PyDict::new(py);
    d.set_item("time_s", s.time_s)?;
    d.set_item("phase", &s.phase)?;
    d.set_item("centres", rows_f64(py, &s.centres)?)?;
    d.set_item("triangles", rows_i64(py, &s.triangles)?)?;
    let cells = s
        .cells
        .iter()
        .map(|c| rows_f64(py, c))
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("cells", PyList::new(py, cells)?)?;
    d.set_item(
        "cell_area_ratio",
        s.cell_area_ratio.clone().into_pyarray(py),
    )?;
    let ends: Vec<[f64; 4]> = s
        .bars
        .iter()
        .map(|b| [b.a[0], b.a[1], b.b[0], b.b[1]])
        .collect();
    let ends = numpy::ndarray::Array3::from_shape_vec(
        (ends.len(), 2, 2),
        ends.into_iter().flatten().collect(),
    )
    .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    d.set_item("bar_endpoints", ends.into_pyarray(py))?;
    let kinds: Vec<i64> = s.bars.iter().map(|b| b.kind.code() as i64).collect();
    d.set_item("bar_kind", kinds.into_pyarray(py))?;
    let t: Vec<f64> = s.bars.iter().map(|b| b.tension).collect();
    d.set_item("bar_tension", t.into_pyarray(py))?;
    let e: Vec<f64> = s.bars.iter().map(|b| b.strain).collect();
    d.set_item("bar_strain", e.into_pyarray(py))?;
    match &s.wound {
        Some(w) => d.set_item("wound", rows_f64(py, w)?)?,
        None => d.set_item("wound", py.None())?,
    }
    d.into_py_any(py)
}

/// A summary as a dict; the optional fields are None rather than absent.
pub fn summary_to_py(py: Python<'_>, s: &Summary) -> PyResult<PyObject> {
    let d = serde_to_py(py, s)?;
    let dict = d.bind(py).downcast::<PyDict>()?;
    for k in ["closure_criterion", "closure_time_s"] {
        if !dict.contains(k)? {
            dict.set_item(k, py.None())?;
        }
    }
    Ok(d)
}
