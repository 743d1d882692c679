//! `Session`: the tissue of a configuration, stepped by the caller.
//!
//! It offers the protocol's pieces (preconditioning, ablation, steps, remodelling, the
//! purse string) one at a time, so that a notebook can change a parameter between steps
//! or drive its own protocol. They are the pieces of the CLI's run: the session holds an
//! `epimech_model::protocol::Protocol`, whose `precondition`, `ablate`, `elastic_response` and
//! `scheduled_step` (`Session.advance`) `Protocol::run` drives too; the tests
//! `stepping_session_reproduces_the_protocol` and `advancing_session_is_the_run` check it.

use crate::convert::{config_from, rows_f64, run_err, serde_to_py};
use crate::runs::{check_input_files, detached, snapshot_to_py};
use epimech::elements::{polygon_area, Vector2};
use epimech::model::protocol::Normalisation;
use epimech::model::{ModelError, PurseStringParams, Tissue};
use epimech::output::{BarKind, Snapshot, StepRecord};
use epimech::protocol::{self, Observer, Protocol, RunError};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use pyo3::IntoPyObjectExt;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// An observer that keeps nothing: a session's state is read from it, not from rows.
struct Discard;

impl Observer for Discard {
    fn record(&mut self, _: &StepRecord, _: &Tissue) -> Result<(), String> {
        Ok(())
    }
}

fn model_err(e: ModelError) -> PyErr {
    run_err(RunError::Model(e))
}

fn finite_nonneg(name: &str, v: f64) -> PyResult<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} = {v} must be finite and ≥ 0"
        )))
    }
}

/// Refuses an ε_w the purse string cannot take, by the `[purse_string]` section's own
/// range check (it names `purse_string.eps_w` and the value).
pub(crate) fn check_eps_w(purse: &PurseStringParams, eps: f64) -> Result<(), String> {
    let with = PurseStringParams {
        eps_w: eps,
        ..purse.clone()
    };
    with.validate().map_err(|e| e.to_string())
}

#[pyclass(module = "epimech._epimech")]
#[derive(Clone)]
pub struct Session {
    /// The configuration the session was built from.
    pub(crate) config: epimech::config::Config,
    /// The protocol's parameters, the tissue and the solver, as the CLI's run holds them.
    pub(crate) protocol: Protocol,
    /// Time after ablation [s] (before ablation: since the end of preconditioning).
    pub(crate) time: f64,
    /// Wound area just after ablation, A(t_ab).
    pub(crate) wound_area_at_ablation: Option<f64>,
    /// Whether `precondition()` has run: the protocol's pieces act on a homeostatic tissue.
    pub(crate) preconditioned: bool,
    /// Stable id of each current cell: its index in the tissue as built (see `tables`).
    pub(crate) cell_ids: Vec<usize>,
}

impl Session {
    fn step_inner(&mut self, dt: f64) -> Result<epimech::model::StepReport, RunError> {
        let r = self.protocol.step(self.time, dt)?;
        self.time += dt;
        Ok(r)
    }

    fn tissue(&self) -> &Tissue {
        &self.protocol.tissue
    }

    /// Refuses `what` on a tissue that was not preconditioned: its bars are still at
    /// their built rest lengths, so a wound in it would not be the protocol's.
    fn require_preconditioned(&self, what: &str) -> PyResult<()> {
        if self.preconditioned {
            Ok(())
        } else {
            Err(PyRuntimeError::new_err(format!(
                "{what}: call precondition() first (the protocol wounds a tissue relaxed to \
                 its homeostatic state)"
            )))
        }
    }

    /// Ids of the cells left by an ablation: the survivors keep their positions and their
    /// order (the model renumbers them in order), so they are matched in one pass.
    fn surviving_ids(&self, before: &[Vector2<f64>]) -> Vec<usize> {
        let mut after = self.tissue().centres.iter().peekable();
        let mut ids = Vec::with_capacity(self.tissue().centres.len());
        for (p, &id) in before.iter().zip(&self.cell_ids) {
            if after.peek() == Some(&p) {
                after.next();
                ids.push(id);
            }
        }
        ids
    }

    /// The area A(t) is reported against, as the CLI's records divide by it
    /// (`protocol.normalisation`): A(t_ab), or the ablated cells' own area just before
    /// the cut. None before ablation.
    fn wound_area_reference(&self) -> Option<f64> {
        let opened = self.wound_area_at_ablation?;
        Some(match self.protocol.setup.schedule.normalisation {
            Normalisation::Opened => opened,
            Normalisation::AblatedCells => self.protocol.summary.ablated_cells_area,
        })
    }

    fn snap(&self) -> Snapshot {
        let phase = match (
            self.wound_area_at_ablation,
            self.tissue().purse_contractility,
        ) {
            (None, _) => "precondition",
            (Some(_), None) => "recoil",
            (Some(_), Some(_)) => "closure",
        };
        self.tissue().snapshot(self.time, phase)
    }
}

fn report_dict(py: Python<'_>, r: &epimech::model::StepReport) -> PyResult<PyObject> {
    let d = PyDict::new(py);
    d.set_item("newton_iterations", r.newton_iterations)?;
    d.set_item("residual", r.residual)?;
    d.set_item("substeps", r.substeps)?;
    d.set_item("cuts", r.cuts)?;
    d.into_py_any(py)
}

#[pymethods]
impl Session {
    /// Builds the tissue of the configuration (`file`, then `assignments` of dotted key
    /// and value), validated first.
    #[new]
    #[pyo3(signature = (file=None, assignments=Vec::new()))]
    fn new(
        py: Python<'_>,
        file: Option<PathBuf>,
        assignments: Vec<(String, Bound<'_, PyAny>)>,
    ) -> PyResult<Self> {
        let config = config_from(file.as_deref(), &assignments)?;
        check_input_files(&config)?;
        // On a worker thread that polls `cancel` once per cell, so that Ctrl-C while a
        // large tissue is built raises KeyboardInterrupt at once, not when it is done.
        let cancel = AtomicBool::new(false);
        let tissue = detached(py, &cancel, || {
            protocol::build_tissue_interruptible(&config, &cancel)
        })?
        .map_err(run_err)?;
        let tissue_cells = tissue.system.n_cells;
        Ok(Session {
            protocol: Protocol::new(protocol::setup(&config), tissue),
            config,
            time: 0.0,
            wound_area_at_ablation: None,
            preconditioned: false,
            cell_ids: (0..tissue_cells).collect(),
        })
    }

    /// Relaxes the intact tissue to its homeostatic state as the protocol does: steps of
    /// `protocol.precondition_dt` until every strain is within
    /// `protocol.precondition_strain_tol` of its contractility, then at least one
    /// relaxation time 1/γ_V at `protocol.recoil_dt`, until they are within it again (the
    /// CLI run's loop, at most `protocol.precondition_max`). Returns a dict: time_s,
    /// steps, converged, strain_deviation. Time is then counted from the end, so ablation
    /// is at t = 0.
    fn precondition(&mut self, py: Python<'_>) -> PyResult<PyObject> {
        if self.wound_area_at_ablation.is_some() {
            return Err(PyRuntimeError::new_err(
                "precondition() must come before ablate()",
            ));
        }
        // The protocol's own loop, on a worker thread so that Ctrl-C stops it at the next
        // step (KeyboardInterrupt; the tissue is then partly relaxed and not marked
        // preconditioned).
        let steps_before = self.protocol.summary.steps;
        let cancel = AtomicBool::new(false);
        let mut t = 0.0;
        self.time = 0.0;
        let protocol = &mut self.protocol;
        detached(py, &cancel, || {
            protocol.precondition(&mut Discard, &cancel, &mut t)
        })?
        .map_err(run_err)?;
        let s = &self.protocol.summary;
        let steps = s.steps - steps_before;
        let dev = if steps > 0 {
            s.precondition_strain_deviation
        } else {
            f64::NAN
        };
        let converged = s.precondition_converged;
        self.time = 0.0;
        self.preconditioned = true;
        let d = PyDict::new(py);
        d.set_item("time_s", t)?;
        d.set_item("steps", steps)?;
        d.set_item("converged", converged)?;
        d.set_item("strain_deviation", dev)?;
        d.into_py_any(py)
    }

    /// Ablates the cells whose centres lie in the circle (default: `wound.centre`,
    /// `wound.radius`) and solves the instantaneous elastic response (Δt = 0); the wound
    /// area then is A(t_ab). Returns the number of cells removed.
    #[pyo3(signature = (centre=None, radius=None))]
    fn ablate(
        &mut self,
        py: Python<'_>,
        centre: Option<(f64, f64)>,
        radius: Option<f64>,
    ) -> PyResult<usize> {
        if self.wound_area_at_ablation.is_some() {
            return Err(PyRuntimeError::new_err("the tissue is already ablated"));
        }
        let w = &self.protocol.setup.wound;
        let (cx, cy) = centre.unwrap_or((w.centre[0], w.centre[1]));
        let r = radius.unwrap_or(w.radius);
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "centre = ({cx}, {cy}) must be finite"
            )));
        }
        if !(r.is_finite() && r > 0.0) {
            return Err(PyValueError::new_err(format!(
                "radius = {r} must be finite and > 0"
            )));
        }
        self.require_preconditioned("ablate()")?;
        self.time = 0.0;
        let b = &self.tissue().system;
        let before = b.x[..b.n_cells].to_vec();
        let n = py
            .allow_threads(|| self.protocol.ablate(Vector2::new(cx, cy), r))
            .map_err(model_err)?;
        self.cell_ids = self.surviving_ids(&before);
        // The cells are gone even if the elastic response fails to converge: the session
        // counts as ablated either way, so that its state and `ablated` agree.
        let response = py.allow_threads(|| self.protocol.elastic_response());
        self.wound_area_at_ablation = Some(self.tissue().wound_area());
        response.map_err(run_err)?;
        Ok(n)
    }

    /// Advances by `dt` seconds (Newton solve, then the rest lengths; Δt is cut up to
    /// `protocol.max_dt_cuts` times if needed). With `remodel`, the connectivity follows
    /// (GDT flips and wound-edge intercalation) as in the protocol's closure phase.
    /// Returns a dict: newton_iterations, residual, substeps, cuts (and closed, changes
    /// with `remodel`). Raises SimulationError if the step cannot be taken.
    #[pyo3(signature = (dt, remodel=false))]
    fn step(&mut self, py: Python<'_>, dt: f64, remodel: bool) -> PyResult<PyObject> {
        finite_nonneg("dt", dt)?;
        self.require_preconditioned("step()")?;
        py.check_signals()?;
        let (r, rem) = py
            .allow_threads(|| {
                let r = self.step_inner(dt)?;
                let rem = if remodel {
                    Some(self.protocol.tissue.remodel()?)
                } else {
                    None
                };
                Ok::<_, RunError>((r, rem))
            })
            .map_err(run_err)?;
        let d = report_dict(py, &r)?;
        if let Some(rem) = rem {
            let dict = d.bind(py).downcast::<PyDict>()?;
            dict.set_item("closed", rem.closed)?;
            dict.set_item("changes", rem.changes())?;
        }
        Ok(d)
    }

    /// One step of the CLI run's schedule after ablation, the very step `run` takes at this
    /// time: recoil steps of `protocol.recoil_dt` up to t_c = `protocol.recoil_duration`,
    /// then closure steps of `protocol.closure_dt` with the purse string (switched on,
    /// ramped and relaxed as the `effects` section says) and the topology changes, each
    /// landing on t_c and `protocol.t_end`. Returns a dict: phase, time_s, dt_s,
    /// newton_iterations, residual, closed (why the run would count the wound as closed,
    /// or None).
    fn advance(&mut self, py: Python<'_>) -> PyResult<PyObject> {
        self.require_preconditioned("advance()")?;
        if self.wound_area_at_ablation.is_none() {
            return Err(PyRuntimeError::new_err(
                "advance(): call ablate() first (the schedule starts at the ablation)",
            ));
        }
        let t_end = self.protocol.setup.schedule.t_end;
        if self.time >= t_end - 1e-9 {
            return Err(PyRuntimeError::new_err(format!(
                "advance(): the schedule ends at protocol.t_end = {t_end:?} s (now t = {:?} s)",
                self.time
            )));
        }
        py.check_signals()?;
        let t = self.time;
        let step = py
            .allow_threads(|| self.protocol.scheduled_step(t))
            .map_err(run_err)?;
        let rec = &step.record;
        self.time = rec.time_s;
        let d = PyDict::new(py);
        d.set_item("phase", step.phase.name())?;
        d.set_item("time_s", rec.time_s)?;
        d.set_item("dt_s", rec.dt_s)?;
        d.set_item("newton_iterations", rec.newton_iterations)?;
        d.set_item("residual", rec.residual_norm)?;
        d.set_item("closed", self.protocol.closed_by(&step))?;
        d.into_py_any(py)
    }

    /// Updates the connectivity: GDT flips, then intercalation at the wound edge. Returns
    /// a dict: closed (the wound's last three cells met), changes.
    fn remodel(&mut self, py: Python<'_>) -> PyResult<PyObject> {
        let r = py
            .allow_threads(|| self.protocol.tissue.remodel())
            .map_err(model_err)?;
        let d = PyDict::new(py);
        d.set_item("closed", r.closed)?;
        d.set_item("changes", r.changes())?;
        d.into_py_any(py)
    }

    /// Switches the purse string on at ε_w (`purse_string.eps_w` or `eps`), or off with
    /// `on=False` (the wound edge then contracts like any junction, ε_V).
    #[pyo3(signature = (on=true, eps=None))]
    fn purse_string(&mut self, on: bool, eps: Option<f64>) -> PyResult<()> {
        self.require_preconditioned("purse_string()")?;
        if let Some(e) = eps {
            self.set_eps_w(e)?;
        }
        let tissue = &mut self.protocol.tissue;
        let c = on.then_some(tissue.params.purse_string.eps_w);
        tissue.set_purse_contractility(c);
        Ok(())
    }

    /// Purse-string contractility ε_w. Setting it takes effect at the next step when the
    /// purse string is on (and is used when it is switched on).
    #[getter]
    fn eps_w(&self) -> f64 {
        self.tissue().params.purse_string.eps_w
    }

    #[setter]
    fn set_eps_w(&mut self, eps: f64) -> PyResult<()> {
        check_eps_w(&self.tissue().params.purse_string, eps).map_err(PyValueError::new_err)?;
        // The tissue's ε_w is the one the protocol's purse string reads.
        let tissue = &mut self.protocol.tissue;
        tissue.params.purse_string.eps_w = eps;
        if tissue.purse_contractility.is_some() {
            tissue.set_purse_contractility(Some(eps));
        }
        Ok(())
    }

    /// Contractility now on the wound edge, or None while the purse string is off.
    #[getter]
    fn purse_contractility(&self) -> Option<f64> {
        self.tissue().purse_contractility
    }

    /// Multiplies every cell's reference area A₀ (1 = as built).
    fn set_area_scale(&mut self, scale: f64) -> PyResult<()> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(PyValueError::new_err(format!(
                "scale = {scale} must be finite and > 0"
            )));
        }
        self.protocol.tissue.set_area_scale(scale);
        Ok(())
    }

    /// Time after ablation [s] (before ablation: since the end of preconditioning).
    #[getter]
    fn time(&self) -> f64 {
        self.time
    }

    #[getter]
    fn ablated(&self) -> bool {
        self.wound_area_at_ablation.is_some()
    }

    /// Area of the wound A(t), 0 before ablation and once closed.
    #[getter]
    fn wound_area(&self) -> f64 {
        self.tissue().wound_area()
    }

    /// A(t) over the area `protocol.normalisation` names (A(t_ab) by default), as the
    /// CLI's `wound_area_rel`; NaN before ablation.
    #[getter]
    fn wound_area_rel(&self) -> f64 {
        match self.wound_area_reference() {
            Some(a) if a > 0.0 => self.tissue().wound_area() / a,
            _ => f64::NAN,
        }
    }

    #[getter]
    fn n_remodel(&self) -> usize {
        self.tissue().n_remodel
    }

    #[getter]
    fn n_cells(&self) -> usize {
        self.tissue().system.n_cells
    }

    /// (elastic W_E, area W_A) energies at the current state.
    fn energies(&self) -> PyResult<(f64, f64)> {
        self.tissue().energies().map_err(model_err)
    }

    /// Every position the solver moves, (n, 2): cell centres, then boundary vertices.
    #[getter]
    fn positions(&self, py: Python<'_>) -> PyResult<PyObject> {
        let p: Vec<[f64; 2]> = self
            .tissue()
            .positions()
            .iter()
            .map(|v| [v.x, v.y])
            .collect();
        rows_f64(py, &p)
    }

    /// Cell centres, (n_cells, 2).
    #[getter]
    fn centres(&self, py: Python<'_>) -> PyResult<PyObject> {
        let b = &self.tissue().system;
        let p: Vec<[f64; 2]> = b.x[..b.n_cells].iter().map(|v| [v.x, v.y]).collect();
        rows_f64(py, &p)
    }

    /// Cell areas, (n_cells,).
    #[getter]
    fn areas(&self, py: Python<'_>) -> PyResult<PyObject> {
        let s = self.snap();
        let a: Vec<f64> = s
            .cells
            .iter()
            .map(|c| {
                polygon_area(
                    &c.iter()
                        .map(|p| Vector2::new(p[0], p[1]))
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        a.into_pyarray(py).into_py_any(py)
    }

    /// Axial force of every bar, (n_bars,), in the order of `bar_kind` and of the
    /// snapshot's `bar_endpoints`.
    #[getter]
    fn tensions(&self, py: Python<'_>) -> PyResult<PyObject> {
        let t: Vec<f64> = self.snap().bars.iter().map(|b| b.tension).collect();
        t.into_pyarray(py).into_py_any(py)
    }

    /// Kind of every bar: 0 nodal (centre to centre), 1 vertex (junction), 2 wound edge.
    #[getter]
    fn bar_kind(&self, py: Python<'_>) -> PyResult<PyObject> {
        let k: Vec<i64> = self
            .snap()
            .bars
            .iter()
            .map(|b| i64::from(b.kind.code()))
            .collect();
        k.into_pyarray(py).into_py_any(py)
    }

    /// Mean tension of the wound-edge bars (NaN without a wound).
    #[getter]
    fn wound_edge_tension(&self) -> f64 {
        let s = self.snap();
        let t: Vec<f64> = s
            .bars
            .iter()
            .filter(|b| b.kind == BarKind::WoundEdge)
            .map(|b| b.tension)
            .collect();
        if t.is_empty() {
            f64::NAN
        } else {
            t.iter().sum::<f64>() / t.len() as f64
        }
    }

    /// Whether `precondition()` has run.
    #[getter]
    fn preconditioned(&self) -> bool {
        self.preconditioned
    }

    /// Stable id of each current cell (its index in the tissue as built), (n_cells,).
    #[getter]
    fn cell_ids(&self, py: Python<'_>) -> PyResult<PyObject> {
        let ids: Vec<i64> = self.cell_ids.iter().map(|&i| i as i64).collect();
        ids.into_pyarray(py).into_py_any(py)
    }

    /// The tissue as columns, by `which` table: "cells", "vertices", "edges" (junctions)
    /// or "bonds" (centre to centre); see `tables.rs` for the columns.
    fn table(&self, py: Python<'_>, which: &str) -> PyResult<PyObject> {
        let (t, ids) = (self.tissue(), self.cell_ids.as_slice());
        match which {
            "cells" => crate::tables::cells(py, t, ids),
            "vertices" => crate::tables::vertices(py, t, ids),
            "edges" => crate::tables::edges(py, t, ids),
            "bonds" => crate::tables::bonds(py, t, ids),
            _ => Err(PyValueError::new_err(format!(
                "table {which:?}: expected \"cells\", \"vertices\", \"edges\" or \"bonds\""
            ))),
        }
    }

    /// Everything a picture shows, as in `Run.snapshots`.
    fn snapshot(&self, py: Python<'_>) -> PyResult<PyObject> {
        snapshot_to_py(py, &self.snap())
    }

    /// An independent session in this one's state: the tissue (with its rest lengths,
    /// supports and rate factors), the protocol's counts, the time and the cell ids are
    /// cloned, so that the copy stepped as this one is gives the same state to the bit.
    /// Its linear solver starts with no cached analysis (a cache: the same factors).
    fn copy(&self, py: Python<'_>) -> Session {
        py.allow_threads(|| self.clone())
    }

    /// The session's state as bytes, for pickle (`state.rs`): the tissue's keyed state,
    /// the protocol's summary, the time, A(t_ab), the cell ids and the configuration.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = py
            .allow_threads(|| self.to_state_bytes())
            .map_err(PyValueError::new_err)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// The session whose `state()` is `payload`, to step on as that session would. A
    /// payload that is damaged, of another version, or whose tissue does not rebuild is
    /// a ValueError saying which.
    #[staticmethod]
    fn from_state(py: Python<'_>, payload: &[u8]) -> PyResult<Session> {
        // On a worker thread: a large tissue takes seconds to rebuild, and a panic there
        // (a bug) comes back as an exception.
        detached(py, &AtomicBool::new(false), || {
            Session::from_state_bytes(payload)
        })?
        .map_err(PyValueError::new_err)
    }

    /// The configuration the session was built from, as a nested dict.
    fn config(&self, py: Python<'_>) -> PyResult<PyObject> {
        // The configuration as the session now runs it: ε_w is the tissue's.
        let mut c = self.config.clone();
        c.purse_string.eps_w = self.tissue().params.purse_string.eps_w;
        serde_to_py(py, &c)
    }

    fn __repr__(&self) -> String {
        format!(
            // Debug prints a float in its shortest form (1e300, not 301 digits).
            // A(t) over the area `protocol.normalisation` names, as the CLI's progress
            // line says it.
            "Session({} cells, t = {:?} s, {}, A/{} = {:.4})",
            self.tissue().system.n_cells,
            self.time,
            if self.wound_area_at_ablation.is_some() {
                "ablated"
            } else {
                "intact"
            },
            self.protocol.setup.schedule.normalisation.symbol(),
            self.wound_area_rel()
        )
    }
}
