//! `epimech run --check`: everything a run needs before its closure, without its outputs.
//!
//! A wound is made in the *preconditioned* tissue, and preconditioning can move a cell
//! centre across the wound's circle, so trying the wound on the initial tissue (which
//! `protocol::run` does first, in a moment) does not show that the run can ablate. The
//! check therefore runs the protocol up to its first frame after ablation — configuration,
//! tissue, preconditioning, ablation and the instantaneous response — and stops there,
//! writing nothing. It costs the preconditioning's time.

use super::run::Progress;
use crate::config::Config;
use crate::model::Tissue;
use crate::output::StepRecord;
use crate::protocol::{self, Observer, RunError};
use std::sync::atomic::AtomicBool;
use thiserror::Error;

/// What the check found: the run can ablate and respond.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// Cells before ablation (None without preconditioning: the check then sees the
    /// tissue only after it), and after.
    pub cells: Option<usize>,
    pub cells_after_ablation: usize,
    /// Preconditioning time simulated (s).
    pub preconditioning_s: f64,
    /// The wound's area at the first frame after ablation.
    pub wound_area: f64,
}

#[derive(Debug, Error)]
pub enum CheckError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("interrupted before the wound was tried on the preconditioned tissue")]
    Interrupted,
    #[error("the run would stop before its first frame after ablation: {0}")]
    Stopped(String),
}

/// Ends the run at its first record after ablation, keeping what the check reports.
struct UntilAblation {
    progress: Option<Progress>,
    cells: Option<usize>,
    preconditioning_s: f64,
    reached: Option<Checked>,
}

/// The observer's error that ends the run once the check has what it needs.
const REACHED: &str = "the check reached the first frame after ablation";

impl Observer for UntilAblation {
    fn record(&mut self, record: &StepRecord, tissue: &Tissue) -> Result<(), String> {
        if let Some(p) = self.progress.as_mut() {
            p(record);
        }
        if record.phase == protocol::Phase::Precondition.name() {
            self.cells = Some(tissue.centres.len());
            self.preconditioning_s = record.time_s;
            return Ok(());
        }
        self.reached = Some(Checked {
            cells: self.cells,
            cells_after_ablation: tissue.centres.len(),
            preconditioning_s: self.preconditioning_s,
            wound_area: record.wound_area,
        });
        Err(REACHED.into())
    }
}

/// Runs `config` up to its first frame after ablation (see the module's comment).
/// Without preconditioning (`protocol.precondition_max = 0`) the tissue ablated is the
/// initial one.
pub fn check_run(
    config: &Config,
    cancel: &AtomicBool,
    progress: Option<Progress>,
) -> Result<Checked, CheckError> {
    let mut observer = UntilAblation {
        progress,
        cells: None,
        preconditioning_s: 0.0,
        reached: None,
    };
    let outcome = protocol::run(config, &mut observer, cancel);
    if let Some(checked) = observer.reached {
        return Ok(checked);
    }
    match outcome {
        Ok(summary) if summary.stop_reason == "interrupted" => Err(CheckError::Interrupted),
        Ok(summary) => Err(CheckError::Stopped(summary.stop_reason)),
        Err(e) => Err(e.into()),
    }
}
