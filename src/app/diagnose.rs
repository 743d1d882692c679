//! `epimech fit` and `epimech diagnose`: the loop with measured data (in progress).

use super::JobError;
use std::path::Path;

/// Fits the base model to `data` and reports the residual.
pub fn run_fit(data: &Path, config: Option<&Path>, out: &Path) -> Result<(), JobError> {
    let _ = (data, config, out);
    Err("fit is not implemented yet".into())
}

/// Fit, residual analysis, candidate effects and model selection, with a report.
pub fn run_diagnose(data: &Path, config: Option<&Path>, out: &Path) -> Result<(), JobError> {
    let _ = (data, config, out);
    Err("diagnose is not implemented yet".into())
}
