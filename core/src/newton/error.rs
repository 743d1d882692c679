//! The errors of a Newton solve, each with the report so far.

use super::{NewtonReport, SystemError};
use crate::linsolve::LinearError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum NewtonError {
    #[error("evaluation failed at iteration {iteration}: {source}")]
    Evaluation {
        iteration: usize,
        source: SystemError,
        report: NewtonReport,
    },
    #[error("linear solve failed at iteration {iteration}: {source}")]
    Linear {
        iteration: usize,
        source: LinearError,
        report: NewtonReport,
    },
    #[error("line search found no decrease at iteration {iteration} (‖R‖ = {residual:.3e})")]
    LineSearch {
        iteration: usize,
        residual: f64,
        report: NewtonReport,
    },
    #[error("no convergence in {} iterations (‖R‖ = {:.3e})", report.iterations(), report.final_residual)]
    MaxIterations { report: NewtonReport },
    /// R = 0 was reached where the tangent is indefinite: a saddle of the energy.
    #[error("converged to a point where the tangent is not positive definite (a saddle; ‖R‖ = {:.3e})", report.final_residual)]
    NotAMinimum { report: NewtonReport },
    #[error("{len} unknowns given, the system has {dim}")]
    Dimension { len: usize, dim: usize },
}

impl NewtonError {
    /// The report of the solve so far (empty for a dimension error).
    pub fn report(&self) -> &NewtonReport {
        static EMPTY: NewtonReport = NewtonReport {
            initial_residual: 0.0,
            final_residual: 0.0,
            energy: 0.0,
            converged: false,
            history: Vec::new(),
        };
        match self {
            Self::Evaluation { report, .. }
            | Self::Linear { report, .. }
            | Self::LineSearch { report, .. }
            | Self::MaxIterations { report }
            | Self::NotAMinimum { report } => report,
            Self::Dimension { .. } => &EMPTY,
        }
    }
}
