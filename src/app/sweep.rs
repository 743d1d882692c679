//! `epimech sweep`: parameter sweeps over any configuration key (in progress).

use super::JobError;
use std::path::Path;

/// Runs the sweep described by `spec` into `out`, on `jobs` threads (all cores if None).
pub fn run_sweep(spec: &Path, out: &Path, jobs: Option<usize>) -> Result<(), JobError> {
    let _ = (spec, out, jobs);
    Err("sweep is not implemented yet".into())
}
