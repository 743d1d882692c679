//! The backtracking line search of the `energy` and `residual` globalisations: Armijo on W
//! along the direction of the tangent shifted until positive definite, or Armijo on ‖R‖
//! along the plain Newton direction.

use super::ENERGY_NOISE;
use super::{dot, norm2, norm_inf, Iteration, Newton, NewtonError, NewtonOptions, System, Test};
use crate::linsolve::{solve_positive, Factorization, LinearSolve, Positive, ShiftScan};
use faer::sparse::SparseColMatRef;

/// The search direction and how it was found.
#[derive(Clone)]
pub(super) struct Direction {
    pub du: Vec<f64>,
    pub factorization: Factorization,
    pub shift: f64,
    pub factorizations: usize,
}

/// −K⁻¹R, with K shifted until positive definite when the step is judged on W.
pub(super) fn direction<L: LinearSolve + ?Sized>(
    linear: &mut L,
    pattern: u64,
    k: SparseColMatRef<'_, usize, f64>,
    r: &[f64],
    test: &Test,
    scan: &ShiftScan,
    ritz: &mut Vec<f64>,
) -> Result<Direction, crate::linsolve::LinearError> {
    let mut du: Vec<f64> = r.iter().map(|v| -v).collect();
    let p = if test.on_energy {
        solve_positive(linear, pattern, k, &mut du, scan, ritz)?
    } else {
        let factorization = linear.solve(pattern, k, &mut du)?;
        Positive {
            factorization,
            shift: 0.0,
            factorizations: 1 + usize::from(factorization == Factorization::Lu),
        }
    };
    Ok(Direction {
        du,
        factorization: p.factorization,
        shift: p.shift,
        factorizations: p.factorizations,
    })
}

impl Newton {
    /// Backtracks along `dir` until W (or ‖R‖) decreases enough, leaving the accepted
    /// point in `self.trial`.
    pub(super) fn line_search_step<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        dir: Direction,
        options: &NewtonOptions,
        test: &Test,
    ) -> Result<Iteration, NewtonError> {
        let du = &dir.du;
        let r0 = norm2(&self.r);
        // Once the residual test is met and only the increment test is pending, R sits at
        // its round-off floor and cannot be expected to decrease: accept any step that
        // keeps it within tolerance instead of failing the line search.
        let at_floor = self.report.final_residual <= test.tol;
        let w0 = self.report.energy;
        let w_ref = self.reference_energy(options);
        let slope = dot(&self.r, du);
        let w_floor = ENERGY_NOISE * w0.abs().max(1.0);
        let mut step = 1.0;
        let mut accepted = None;
        let mut evaluations = 0;
        for _ in 0..=options.line_search_steps {
            for ((t, &ui), &d) in self.trial.iter_mut().zip(u).zip(du) {
                *t = ui + step * d;
            }
            evaluations += 1;
            if let Ok(wt) = system.residual(&self.trial, &mut self.trial_r) {
                let rt = norm2(&self.trial_r);
                let residual_decrease = rt <= (1.0 - options.armijo * step) * r0;
                let decrease = if test.on_energy && (step * slope).abs() > w_floor {
                    wt.is_finite() && wt <= w_ref + options.armijo * step * slope
                } else {
                    residual_decrease
                };
                if rt.is_finite() && (decrease || (at_floor && norm_inf(&self.trial_r) <= test.tol))
                {
                    accepted = Some(wt);
                    break;
                }
            }
            step *= 0.5;
        }
        if accepted.is_none() && self.nonmonotone_left > 0 {
            step = 1.0;
            for ((t, &ui), &d) in self.trial.iter_mut().zip(u).zip(du) {
                *t = ui + d;
            }
            evaluations += 1;
            if let Ok(wt) = system.residual(&self.trial, &mut self.trial_r) {
                if norm2(&self.trial_r).is_finite() {
                    self.nonmonotone_left -= 1;
                    accepted = Some(wt);
                }
            }
        }
        let Some(energy) = accepted else {
            return Err(NewtonError::LineSearch {
                iteration: self.report.history.len(),
                residual: self.report.final_residual,
                report: self.report.clone(),
            });
        };
        self.last_decrement = -step * slope;
        Ok(Iteration {
            residual: norm_inf(&self.trial_r),
            energy,
            increment: step * norm_inf(du),
            step,
            shift: dir.shift,
            factorization: dir.factorization,
            factorizations: dir.factorizations,
            evaluations,
        })
    }
}
