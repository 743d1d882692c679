//! The wound protocol in time (Fig 4): precondition, ablate, recoil, purse string, closure.
//!
//! Time is measured from ablation, except during preconditioning, whose rows carry the
//! time since preconditioning began: its length is known only once it ends, and the rows
//! are written as they are computed so that a stopped run keeps them. The purse string
//! switches on at t_c = recoil duration, and the run ends at closure or at `t_end`.

mod run;
mod stall;
mod steps;

pub use run::run;
pub use steps::{Protocol, ProtocolStep};

use crate::config::{Config, TissueShape};
use crate::elements::Vector2;
use crate::mesh::{self, Triangulation};
use crate::model::{ModelError, OuterBoundary, Params, Tissue};
use crate::newton::NewtonOptions;
use crate::output::StepRecord;
use std::sync::atomic::{AtomicBool, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RunError {
    #[error("configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("tissue: {0}")]
    Mesh(#[from] crate::mesh::MeshError),
    #[error("model: {0}")]
    Model(#[from] ModelError),
    #[error("output: {0}")]
    Observer(String),
    /// An energy, residual or area that is not a number: the configuration has no finite
    /// equilibrium, and every later row would be meaningless.
    #[error("{quantity} = {value} at t = {time_s} s ({phase}): not finite")]
    NonFinite {
        quantity: &'static str,
        value: f64,
        time_s: f64,
        phase: &'static str,
    },
}

/// The phases of Fig 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Precondition,
    Recoil,
    Closure,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Precondition => "precondition",
            Phase::Recoil => "recoil",
            Phase::Closure => "closure",
        }
    }
}

/// Receives every step as it is computed, so that nothing is lost if the run stops.
pub trait Observer {
    fn record(&mut self, record: &StepRecord, tissue: &Tissue) -> Result<(), String>;
}

/// An observer that keeps the records in memory.
#[derive(Default)]
pub struct Collect(pub Vec<StepRecord>);

impl Observer for Collect {
    fn record(&mut self, r: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.0.push(r.clone());
        Ok(())
    }
}

/// How and why a run ended, with the figures a user asks for first.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    pub stop_reason: String,
    pub completed: bool,
    pub closed: bool,
    pub closure_criterion: Option<String>,
    pub closure_time_s: Option<f64>,
    pub precondition_time_s: f64,
    pub precondition_strain_deviation: f64,
    pub precondition_converged: bool,
    pub ablated_cells: usize,
    pub cells: usize,
    pub wound_area_at_ablation: f64,
    pub peak_recoil: f64,
    pub peak_recoil_time_s: f64,
    pub energy_elastic_before_ablation: f64,
    pub energy_elastic_at_peak_recoil: f64,
    pub energy_elastic_final: f64,
    pub peak_energy_elastic: f64,
    /// The wound region: bars within `wound_region_radius` of the wound's centre (the
    /// wound radius plus `output.energy_region_rings` cell sizes), before ablation, at
    /// peak recoil and at the end (docs/REPRODUCTION.md, the Conclusions' energy claim).
    pub wound_region_radius: f64,
    pub energy_elastic_region_before_ablation: f64,
    pub energy_elastic_region_at_peak_recoil: f64,
    pub energy_elastic_region_final: f64,
    pub n_remodel: usize,
    pub steps: usize,
    pub newton_iterations: usize,
    pub max_area_change: f64,
}

/// Model parameters from a configuration.
pub fn params(c: &Config) -> Params {
    Params {
        material: c.material.clone(),
        remodel: c.remodel.clone(),
        purse_string: c.purse_string.clone(),
        arc_density: c.tissue.boundary_arc_vertices / c.tissue.cell_size,
        outer: c.boundary.outer,
        far_field_load: c.boundary.far_field_load,
        far_field_rim: c.boundary.far_field_rim,
        drag: c.effects.drag,
        fluidisation: c.effects.fluidisation,
        fluidisation_length: c.effects.fluidisation_length * c.tissue.cell_size,
        cell_size: c.tissue.cell_size,
    }
}

/// Newton options from a configuration; the absolute tolerance is scaled by the largest
/// stiffness so that it means the same for any choice of units of force.
pub fn newton_options(c: &Config) -> NewtonOptions {
    let s = &c.solver;
    NewtonOptions {
        rel_tol: s.rel_tol,
        abs_tol: s.abs_tol * c.material.k_v.max(c.material.k_d),
        increment_tol: s.increment_tol * c.tissue.cell_size,
        max_iterations: s.max_iterations,
        line_search_steps: s.line_search_steps,
        globalisation: s.globalisation,
        element_bound: s.element_bound,
        shift_warm_start: s.shift_warm_start,
        shift_growth: s.shift_growth,
        ..NewtonOptions::default()
    }
}

/// The initial tissue of a configuration: cell centres, Delaunay triangulation with the
/// hull's slivers trimmed, boundary cells dressed.
pub fn build_tissue(c: &Config) -> Result<Tissue, RunError> {
    build_tissue_interruptible(c, &AtomicBool::new(false))
}

/// [`build_tissue`] that stops soon after `cancel` is set, with
/// `RunError::Model(ModelError::Interrupted)`: between the stages and once per cell
/// while the tissue is dressed (the Delaunay triangulation and the hull trimming, each a
/// fraction of a second at 10⁵ cells, are not polled within).
pub fn build_tissue_interruptible(c: &Config, cancel: &AtomicBool) -> Result<Tissue, RunError> {
    let (centres, tri) = initial_mesh_interruptible(c, cancel)?;
    let interrupted = || cancel.load(Ordering::Relaxed);
    Ok(Tissue::new_interruptible(
        params(c),
        centres,
        tri,
        &interrupted,
    )?)
}

/// The cell centres and their trimmed triangulation; with a centres file, its size is
/// checked before the tissue is dressed with boundary vertices (the allocation that a
/// point far away would make impossible).
pub fn initial_mesh(c: &Config) -> Result<(Vec<Vector2<f64>>, Triangulation), RunError> {
    initial_mesh_interruptible(c, &AtomicBool::new(false))
}

/// [`initial_mesh`] that stops with `RunError::Model(ModelError::Interrupted)` between
/// its stages (centres, triangulation, hull trimming) once `cancel` is set.
pub fn initial_mesh_interruptible(
    c: &Config,
    cancel: &AtomicBool,
) -> Result<(Vec<Vector2<f64>>, Triangulation), RunError> {
    let stop = || -> Result<(), RunError> {
        match cancel.load(Ordering::Relaxed) {
            true => Err(ModelError::Interrupted.into()),
            false => Ok(()),
        }
    };
    c.validate()?;
    let t = &c.tissue;
    let centres: Vec<Vector2<f64>> = match &t.centres_file {
        Some(path) => mesh::read_centres_csv(path)?,
        None => match t.shape {
            TissueShape::Disc => mesh::hex_disc(t.rings, t.cell_size, t.jitter, t.seed)?,
            TissueShape::Rectangle => {
                mesh::hex_rectangle(t.nx, t.ny, t.cell_size, t.jitter, t.seed)?
            }
        },
    };
    if t.centres_file.is_some() {
        crate::config::SizeEstimate::new(centres.len() as f64, 0.0, 0.0).check(c)?;
    }
    stop()?;
    let mut tri = Triangulation::delaunay(&centres)?;
    stop()?;
    tri.trim_hull(&centres, 4.0)?;
    stop()?;
    if t.centres_file.is_some() {
        let outline: f64 = tri
            .boundary_loops()?
            .iter()
            .flat_map(|l| (0..l.len()).map(|k| (l[k], l[(k + 1) % l.len()])))
            .map(|(a, b)| (centres[a] - centres[b]).norm())
            .sum();
        let arc_density = t.boundary_arc_vertices / t.cell_size;
        crate::config::SizeEstimate::new(centres.len() as f64, outline, arc_density).check(c)?;
    }
    Ok((centres, tri))
}

/// Refuses a wound that the actual tissue cannot take before preconditioning: the same
/// ablation (the surgery, which is where such wounds fail) on a throw-away copy of the
/// initial tissue. Preconditioning moves centres little, so the cells inside the circle
/// are the same; a convergence failure later is the run's, not the wound's. The copy's
/// outer edge is clamped where the run's is a far field: the surgery is the same (a far
/// field holds the edge as a clamp until ablation), and the far field's moduli and
/// supports, which are no part of the surgery and cost as much as it, are not made.
pub fn check_wound(
    c: &Config,
    centres: &[Vector2<f64>],
    tri: &Triangulation,
) -> Result<(), RunError> {
    check_wound_interruptible(c, centres, tri, &AtomicBool::new(false))
}

/// [`check_wound`] that stops soon after `cancel` is set, with
/// `RunError::Model(ModelError::Interrupted)` (the trial tissue is built as
/// [`build_tissue_interruptible`] builds it).
pub fn check_wound_interruptible(
    c: &Config,
    centres: &[Vector2<f64>],
    tri: &Triangulation,
    cancel: &AtomicBool,
) -> Result<(), RunError> {
    let w = &c.wound;
    let refuse = |e: &dyn std::fmt::Display| {
        RunError::Config(crate::config::ConfigError::invalid_wound(
            w,
            "initial",
            e.to_string(),
        ))
    };
    let interrupted = || cancel.load(Ordering::Relaxed);
    let mut p = params(c);
    if p.outer == OuterBoundary::FarField {
        p.outer = OuterBoundary::Clamped;
    }
    let mut trial = Tissue::new_interruptible(p, centres.to_vec(), tri.clone(), &interrupted)?;
    if interrupted() {
        return Err(ModelError::Interrupted.into());
    }
    let centre = Vector2::new(w.centre[0], w.centre[1]);
    match trial.ablate_interruptible(centre, w.radius, &interrupted) {
        Err(ModelError::Interrupted) => Err(ModelError::Interrupted.into()),
        Err(e) => Err(refuse(&e)),
        Ok(_) => Ok(()),
    }
}
