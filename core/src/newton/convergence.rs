//! When a solve is done: the round-off tests of a settled iteration, and the check that a
//! point reached by shifted steps is a minimum.

use super::{
    Iteration, NewtonError, NewtonOptions, NewtonReport, FLAT_DECREMENT, NULL_SPACE_SHIFT,
};
use crate::linsolve::{LinearError, LinearSolve};
use faer::sparse::SparseColMatRef;

/// Whether the iteration has settled, given that ‖R‖ is within `tol`: no step yet, or the
/// last increment within its tolerance, or one of the two round-off tests below.
pub(super) fn settled(
    h: &[Iteration],
    tol: f64,
    options: &NewtonOptions,
    on_energy: bool,
    last_decrement: f64,
    energy: f64,
) -> bool {
    let small_step = h
        .last()
        .is_none_or(|h| h.increment <= options.increment_tol);
    // An ill-conditioned tangent can keep the increments just above their tolerance while
    // R already sits at round-off: three iterates in a row inside the residual tolerance,
    // with increments below √(increment_tol), count as converged too. A singular tangent's
    // null-space drift stays far above that.
    let at_floor_run = h.len() >= 3
        && h[h.len() - 3..]
            .iter()
            .all(|h| h.residual <= tol && h.increment <= options.increment_tol.sqrt());
    // In an energy minimisation the predicted decrease is the natural test: once it is
    // below the round-off of W, no step can lower W measurably, whatever the conditioning
    // of the tangent does to the size of the increment.
    let flat = on_energy && last_decrement <= FLAT_DECREMENT * energy.abs().max(1.0);
    h.is_empty() || small_step || at_floor_run || flat
}

/// At a converged point reached by shifted steps, an error unless K is positive definite:
/// singular (numerically, or positive definite with a tiny shift: a null space) or
/// indefinite (a saddle).
pub(super) fn check_minimum<L: LinearSolve + ?Sized>(
    linear: &mut L,
    pattern: u64,
    k: SparseColMatRef<'_, usize, f64>,
    r: &[f64],
    iteration: usize,
    report: &NewtonReport,
) -> Result<(), NewtonError> {
    let linear_err = |source| NewtonError::Linear {
        iteration,
        source,
        report: report.clone(),
    };
    let mut scratch: Vec<f64> = r.iter().map(|v| -v).collect();
    let singular = |what: &str| {
        linear_err(LinearError::Singular(format!(
            "{what} at the converged point: a null space, such as rigid-body modes not removed"
        )))
    };
    match linear.solve_shifted(pattern, k, 0.0, &mut scratch) {
        Ok(true) => return Ok(()),
        Err(LinearError::Singular(e)) => return Err(singular(&e)),
        Err(e) => return Err(linear_err(e)),
        Ok(false) => {}
    }
    if linear
        .solve_shifted(pattern, k, NULL_SPACE_SHIFT, &mut scratch)
        .map_err(linear_err)?
    {
        return Err(singular("positive semi-definite"));
    }
    Err(NewtonError::NotAMinimum {
        report: report.clone(),
    })
}
