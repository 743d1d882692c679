//! The wound protocol in time (Fig 4): precondition, ablate, recoil, purse string, closure.
//!
//! Time is measured from ablation, except during preconditioning, whose rows carry the
//! time since preconditioning began: its length is known only once it ends, and the rows
//! are written as they are computed so that a stopped run keeps them. The purse string
//! switches on at t_c = recoil duration, and the run ends at closure or at `t_end`.
//!
//! One [`Protocol`] serves every host: the `epimech` program's run drives it through
//! [`Protocol::run`], the Python `Session` piece by piece, so that the two cannot drift
//! apart. It reads its own parameter types ([`ProtocolSetup`]), into which the run
//! configuration's sections deserialise.

mod params;
mod record;
mod run;
mod stall;
mod steps;

pub use params::{
    EdgeCytoplasm, EffectsParams, Normalisation, ProtocolParams, ProtocolSetup, SolverParams,
    TangentOrdering, WoundParams,
};
pub use record::StepRecord;
pub use run::Progress;
pub use stall::StallWatch;
pub use steps::{Protocol, ProtocolStep, WOUND_REGION_RINGS};

use crate::{ModelError, Tissue};
use thiserror::Error;

/// Why the protocol stopped with an error.
#[derive(Debug, Error)]
pub enum ProtocolError {
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The observer could not take a row (e.g. a file could not be written).
    #[error("output: {0}")]
    Observer(String),
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
    /// The configured wound, which the initial tissue took, refused by the
    /// preconditioned one (preconditioning moved a centre across the circle): an error
    /// of the wound's parameters, not a failure of the model.
    #[error("the preconditioned tissue cannot take the wound: {0}")]
    PreconditionedWound(ModelError),
}

/// An energy, residual or area that is not a number: the parameters have no finite
/// equilibrium, and every later row would be meaningless.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{quantity} = {value} at t = {time_s} s ({phase}): not finite")]
pub struct NonFinite {
    pub quantity: &'static str,
    pub value: f64,
    pub time_s: f64,
    pub phase: &'static str,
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

/// An observer that keeps every record in memory, in order (`.0`).
#[derive(Default)]
pub struct RecordLog(pub Vec<StepRecord>);

impl Observer for RecordLog {
    fn record(&mut self, r: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.0.push(r.clone());
        Ok(())
    }
}

/// How and why a run ended, with the figures a user asks for first.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// The wound's area at the purse string's onset, recorded only for a shrinking purse
    /// string measured against it (`purse_string.shrink_reference = "onset"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wound_area_at_onset: Option<f64>,
    /// The ablated cells' own area just before the cut (`protocol.normalisation`).
    #[serde(default)]
    pub ablated_cells_area: f64,
    /// The area the reported A(t) is divided by: A(t_ab) or the ablated cells' area.
    #[serde(default)]
    pub wound_area_reference: f64,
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
    /// Instantaneous responses that were followed and remeshed along their way
    /// (`solver.remeshes_along`, docs/MODEL.md §4): 0 in a run that never needed it.
    pub remeshes_along: usize,
    pub max_area_change: f64,
}
