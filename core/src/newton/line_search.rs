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
    /// Solved with the convexified tangent.
    pub convex: bool,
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
        convex: false,
    })
}

/// What the line search judges a trial point against.
struct Criteria {
    /// ‖R‖₂ at u.
    r0: f64,
    /// Whether R at u is within its tolerance already (`test.tol`).
    at_floor: bool,
    /// The Armijo test's reference energy and the slope RᵀΔu at u.
    w_ref: f64,
    slope: f64,
    /// Decrease of W below which a step is judged on ‖R‖.
    w_floor: f64,
    armijo: f64,
    on_energy: bool,
    tol: f64,
}

impl Newton {
    /// Evaluates the trial point in `self.trial`, a step α = `step` along the direction,
    /// and returns its energy where it is accepted, with whether its residual was left to
    /// the next tangent (an energy-only evaluation, [`System::energy_only`]).
    fn judge_trial<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        step: f64,
        c: &Criteria,
    ) -> Option<(f64, bool)> {
        let on_w = c.on_energy && (step * c.slope).abs() > c.w_floor;
        let armijo = |wt: f64| wt.is_finite() && wt <= c.w_ref + c.armijo * step * c.slope;
        // Judged on W alone (not at the residual's floor, where R decides): no gradient
        // is needed unless the point is accepted, and then the next tangent computes it.
        if on_w && !c.at_floor {
            if let Some(w) = system.energy_only(&self.trial) {
                return w.ok().filter(|&wt| armijo(wt)).map(|wt| (wt, true));
            }
        }
        let wt = system.residual(&self.trial, &mut self.trial_r).ok()?;
        let rt = norm2(&self.trial_r);
        let decrease = if on_w {
            armijo(wt)
        } else {
            rt <= (1.0 - c.armijo * step) * c.r0
        };
        let floor = c.at_floor && norm_inf(&self.trial_r) <= c.tol;
        (rt.is_finite() && (decrease || floor)).then_some((wt, false))
    }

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
        let criteria = Criteria {
            r0,
            at_floor,
            w_ref,
            slope,
            w_floor: ENERGY_NOISE * w0.abs().max(1.0),
            armijo: options.armijo,
            on_energy: test.on_energy,
            tol: test.tol,
        };
        let mut step = 1.0;
        let mut accepted = None;
        let mut evaluations = 0;
        for _ in 0..=options.line_search_steps {
            for ((t, &ui), &d) in self.trial.iter_mut().zip(u).zip(du) {
                *t = ui + step * d;
            }
            evaluations += 1;
            accepted = self.judge_trial(system, step, &criteria);
            if accepted.is_some() {
                break;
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
                    accepted = Some((wt, false));
                }
            }
        }
        let Some((energy, deferred)) = accepted else {
            return Err(NewtonError::LineSearch {
                iteration: self.report.history.len(),
                residual: self.report.final_residual,
                report: self.report.clone(),
            });
        };
        self.last_decrement = -step * slope;
        Ok(Iteration {
            residual: if deferred {
                f64::NAN
            } else {
                norm_inf(&self.trial_r)
            },
            energy,
            increment: step * norm_inf(du),
            step,
            shift: dir.shift,
            factorization: dir.factorization,
            factorizations: dir.factorizations,
            evaluations,
            convexified: dir.convex,
        })
    }
}
