//! The `trust-region` globalisation: the step solves (K + λD)Δu = −R (D = |diag K|, as in
//! [`LinearSolve::solve_shifted`]), which minimises the quadratic model of W within a
//! region ‖Δu‖_D ≤ Δ(λ) (Moré 1978, the Levenberg–Marquardt form of a trust region). The
//! shift λ is kept from one iteration to the next and set by the ratio ρ of the actual to
//! the predicted decrease of W (Nielsen's update), so it grows where the model is poor and
//! decays to 0 near a minimum, where the steps become plain Newton steps.

use super::ENERGY_NOISE;
use super::{dot, norm2, norm_inf, Iteration, Newton, NewtonError, NewtonOptions, System, Test};
use crate::linsolve::{first_shift, Factorization, LinearSolve};
use faer::sparse::SparseColMatRef;

/// Shift below which the next step is a plain Newton step (λ snaps to 0): a relative shift
/// of this size changes the step by less than the tolerances can see.
const SHIFT_ZERO: f64 = 1e-6;

/// The trust region's state between iterations.
#[derive(Clone, Debug)]
pub(super) struct Region {
    /// λ, relative to the diagonal.
    shift: f64,
    /// ν: the factor λ grows by at the next rejection.
    growth: f64,
}

impl Default for Region {
    fn default() -> Self {
        Self {
            shift: 0.0,
            growth: 2.0,
        }
    }
}

impl Region {
    /// A rejected step (or a shifted tangent that is still not positive definite): a
    /// larger shift, i.e. a smaller region.
    fn reject(
        &mut self,
        k: SparseColMatRef<'_, usize, f64>,
    ) -> Result<(), crate::linsolve::LinearError> {
        let start = first_shift(k)?;
        self.shift = (self.shift * self.growth).max(start);
        self.growth *= 2.0;
        Ok(())
    }

    /// An accepted step with ratio ρ: a smaller shift the better the model predicted W.
    fn accept(&mut self, rho: f64) {
        let factor = (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
        self.shift *= factor;
        if self.shift < SHIFT_ZERO {
            self.shift = 0.0;
        }
        self.growth = 2.0;
    }
}

/// y = K x for K with both triangles stored.
fn multiply(k: SparseColMatRef<'_, usize, f64>, x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    for (j, &xj) in x.iter().enumerate() {
        for (&i, &v) in k.row_idx_of_col_raw(j).iter().zip(k.val_of_col(j)) {
            y[i] += v * xj;
        }
    }
}

impl Newton {
    /// Whether the trial in `self.trial` (with residual `self.trial_r` and energy `trial`)
    /// is accepted, with its ratio ρ and energy: on ρ ≥ `armijo` where the decrease is
    /// above W's round-off, on ‖R‖ (as the line search) where it is not.
    #[allow(clippy::too_many_arguments)]
    fn judge(
        &self,
        trial: Result<f64, super::SystemError>,
        predicted: f64,
        w_floor: f64,
        r0: f64,
        at_floor: bool,
        options: &NewtonOptions,
        test: &Test,
    ) -> (bool, f64, f64) {
        let w0 = self.report.energy;
        match trial {
            Ok(wt) if wt.is_finite() && norm2(&self.trial_r).is_finite() => {
                if predicted > w_floor {
                    let rho = (w0 - wt) / predicted;
                    (rho >= options.armijo, rho, wt)
                } else {
                    let rt = norm2(&self.trial_r);
                    let ok = rt <= (1.0 - options.armijo) * r0
                        || (at_floor && norm_inf(&self.trial_r) <= test.tol);
                    (ok, if ok { 1.0 } else { 0.0 }, wt)
                }
            }
            _ => (false, 0.0, f64::NAN),
        }
    }

    /// Tries shifted steps until one is accepted, leaving it in `self.trial`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn trust_region_step<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        k: SparseColMatRef<'_, usize, f64>,
        pattern: u64,
        options: &NewtonOptions,
        linear: &mut L,
        test: &Test,
    ) -> Result<Iteration, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        let w0 = self.report.energy;
        let w_floor = ENERGY_NOISE * w0.abs().max(1.0);
        let r0 = norm2(&self.r);
        let at_floor = self.report.final_residual <= test.tol;
        let mut du = vec![0.0; u.len()];
        let mut kdu = vec![0.0; u.len()];
        let (mut factorizations, mut evaluations) = (0, 0);
        for _ in 0..=options.line_search_steps.max(60) {
            for (d, &r) in du.iter_mut().zip(&self.r) {
                *d = -r;
            }
            factorizations += 1;
            let shift = self.region.shift;
            // A singular tangent is shifted like an indefinite one.
            let positive = match linear.solve_shifted(pattern, k, shift, &mut du) {
                Err(crate::linsolve::LinearError::Singular(_)) => false,
                other => other.map_err(|e| self.linear_error(e))?,
            };
            if !positive {
                self.region.reject(k).map_err(|e| self.linear_error(e))?;
                continue;
            }
            // The decrease the quadratic model W + RᵀΔu + ½ΔuᵀKΔu predicts (positive,
            // since K + λD is positive definite and λ ≥ 0).
            multiply(k, &du, &mut kdu);
            let slope = dot(&self.r, &du);
            let predicted = -(slope + 0.5 * dot(&du, &kdu));
            for ((t, &ui), &d) in self.trial.iter_mut().zip(u).zip(&du) {
                *t = ui + d;
            }
            evaluations += 1;
            let trial = system.residual(&self.trial, &mut self.trial_r);
            let (accepted, rho, energy) =
                self.judge(trial, predicted, w_floor, r0, at_floor, options, test);
            if !accepted {
                self.region.reject(k).map_err(|e| self.linear_error(e))?;
                continue;
            }
            self.region.accept(rho);
            self.last_decrement = -slope;
            return Ok(Iteration {
                residual: norm_inf(&self.trial_r),
                energy,
                increment: norm_inf(&du),
                step: 1.0,
                shift,
                factorization: if shift == 0.0 {
                    Factorization::Cholesky
                } else {
                    Factorization::ShiftedCholesky
                },
                factorizations,
                evaluations,
                convexified: false,
            });
        }
        Err(NewtonError::LineSearch {
            iteration: self.iteration(),
            residual: self.report.final_residual,
            report: self.report.clone(),
        })
    }
}
