//! The wound protocol of a configuration: the model's [`Protocol`] over the tissue the
//! configuration describes.
//!
//! The protocol itself (its phases, its steps, its summary) is the model's
//! (`epimech_model::protocol`); its parameter types are the configuration's `[protocol]`,
//! `[wound]`, `[solver]` and `[effects]` sections. What is here reads a [`Config`]: the
//! initial tissue (lattice or centres file, checked against the size limits), the trial
//! of the wound on it, and the errors a configuration adds.

pub use crate::model::protocol::{
    NonFinite, Observer, Phase, Protocol, ProtocolError, ProtocolSetup, ProtocolStep, RecordLog,
    Summary, WOUND_REGION_RINGS,
};

use crate::config::{Config, TissueShape};
use crate::elements::Vector2;
use crate::mesh::{self, Triangulation};
use crate::model::{ModelError, OuterBoundary, Params, Tissue};
use crate::newton::NewtonOptions;
use std::sync::atomic::{AtomicBool, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RunError {
    #[error("configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("tissue: {0}")]
    Mesh(#[from] crate::mesh::MeshError),
    /// The tissue could not be built.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// An output of the program (its folder, a file) could not be written.
    #[error("output: {0}")]
    Observer(String),
    /// The model's protocol stopped with an error (as the model says it: a step that
    /// failed, an observer that could not take a row, no finite equilibrium).
    #[error(transparent)]
    Protocol(ProtocolError),
    /// `run --resume` refused: the message names the file and the reason.
    #[error("cannot resume: {0}")]
    Resume(String),
}

impl RunError {
    /// The protocol's error as a run of `config` reports it: a wound the preconditioned
    /// tissue refuses is an error of the configuration's `[wound]`.
    pub fn of_protocol(e: ProtocolError, config: &Config) -> Self {
        match e {
            ProtocolError::PreconditionedWound(e) => {
                RunError::Config(crate::config::ConfigError::invalid_wound(
                    &config.wound,
                    "preconditioned",
                    e.to_string(),
                ))
            }
            e => e.into(),
        }
    }
}

impl From<ProtocolError> for RunError {
    /// The protocol's error as it is; a wound refused after preconditioning, which only
    /// [`RunError::of_protocol`] can name as a configuration error, as a model error.
    fn from(e: ProtocolError) -> Self {
        match e {
            ProtocolError::PreconditionedWound(e) => RunError::Model(e),
            e => RunError::Protocol(e),
        }
    }
}

impl RunError {
    /// The model's error inside, if it is one: of the tissue's build or of the protocol.
    pub fn model_error(&self) -> Option<&ModelError> {
        match self {
            RunError::Model(e) | RunError::Protocol(ProtocolError::Model(e)) => Some(e),
            _ => None,
        }
    }
}

/// The sections of a configuration that the protocol reads.
pub fn setup(c: &Config) -> ProtocolSetup {
    ProtocolSetup {
        schedule: c.protocol.clone(),
        wound: c.wound.clone(),
        solver: c.solver.clone(),
    }
}

/// Runs the protocol of `config`, passing every step to `observer`. Stops early (with
/// `completed = false` and the reason) when `cancel` is set or a step cannot converge even
/// after Δt cuts; everything computed until then has been passed on.
pub fn run(
    config: &Config,
    observer: &mut dyn Observer,
    cancel: &AtomicBool,
) -> Result<Summary, RunError> {
    let Some(mut p) = protocol_of(config, cancel)? else {
        return Ok(interrupted_before_start());
    };
    p.run(observer, cancel)
        .map_err(|e| RunError::of_protocol(e, config))?;
    Ok(p.summary)
}

/// The protocol of `config` over its initial tissue, the wound tried on it, or `None`
/// once `cancel` is set while the tissue is built.
pub fn protocol_of(config: &Config, cancel: &AtomicBool) -> Result<Option<Protocol>, RunError> {
    Ok(build_checked(config, cancel)?.map(|tissue| Protocol::new(setup(config), tissue)))
}

/// The summary of a run interrupted before its first step.
pub fn interrupted_before_start() -> Summary {
    Summary {
        stop_reason: "interrupted".into(),
        ..Summary::default()
    }
}

/// The initial tissue with the wound tried on it, or `None` once `cancel` is set: building
/// a large tissue takes long too, so Ctrl-C is polled between the stages and, within the
/// trial ablation's tissue and the run's, once per cell.
fn build_checked(config: &Config, cancel: &AtomicBool) -> Result<Option<Tissue>, RunError> {
    let interrupted = || cancel.load(Ordering::Relaxed);
    let stages = || {
        let (centres, tri) = initial_mesh_interruptible(config, cancel)?;
        check_wound_interruptible(config, &centres, &tri, cancel)?;
        if interrupted() {
            return Err(ModelError::Interrupted.into());
        }
        Ok(Tissue::new_interruptible(
            params(config),
            centres,
            tri,
            &interrupted,
        )?)
    };
    match stages() {
        Ok(t) => Ok(Some(t)),
        Err(RunError::Model(ModelError::Interrupted)) => Ok(None),
        Err(e) => Err(e),
    }
}

/// Model parameters from a configuration (the model's [`Params::from_sections`]).
pub fn params(c: &Config) -> Params {
    Params::from_sections(
        c.material.clone(),
        c.remodel.clone(),
        c.purse_string.clone(),
        c.boundary.clone(),
        c.effects.clone(),
        c.tissue.cell_size,
        c.tissue.boundary_arc_vertices,
    )
}

/// Newton options from a configuration (those a [`Protocol`] of it uses).
pub fn newton_options(c: &Config) -> NewtonOptions {
    c.solver.newton_options(&c.material, c.tissue.cell_size)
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
            TissueShape::Round => mesh::round_disc(t.rings, t.cell_size, t.jitter, t.seed)?,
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
    if p.boundary.outer == OuterBoundary::FarField {
        p.boundary.outer = OuterBoundary::Clamped;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A protocol's error reads as it did when `RunError` copied its variants: `model: …`,
    /// `output: …`, the non-finite quantity as it is, a wound refused after
    /// preconditioning as a model error.
    #[test]
    fn protocol_errors_keep_their_messages() {
        let step = || ModelError::Step {
            time: 12.5,
            dt: 5.0,
            cuts: 3,
            reason: "no convergence".into(),
        };
        let wound = || ModelError::Wound {
            cx: 0.0,
            cy: 1.0,
            radius: 2.0,
            what: "holds no cell".into(),
        };
        let non_finite = NonFinite {
            quantity: "energy_elastic",
            value: f64::NAN,
            time_s: 3.0,
            phase: "recoil",
        };
        let cases = [
            (ProtocolError::Model(step()), format!("model: {}", step())),
            (
                ProtocolError::Observer("out/x.csv: disk full".into()),
                "output: out/x.csv: disk full".to_owned(),
            ),
            (
                ProtocolError::NonFinite(non_finite.clone()),
                non_finite.to_string(),
            ),
            (
                ProtocolError::PreconditionedWound(wound()),
                format!("model: {}", wound()),
            ),
        ];
        for (e, text) in cases {
            assert_eq!(RunError::from(e).to_string(), text);
        }
        let e = RunError::from(ProtocolError::Model(step()));
        assert!(matches!(e.model_error(), Some(ModelError::Step { .. })));
    }
}
