//! A step along negative curvature, for the energy globalisations near a saddle.
//!
//! Shifted Newton directions are descent directions, but from a symmetric start they stay
//! in the symmetric subspace, and there a saddle is a minimum: the iteration converges
//! towards it linearly until the energy decrease per step falls below the round-off of W,
//! and then the line search fails, or the solve ends on a point whose tangent is not
//! positive definite (the Δt = 0 opening of a one-cell wound, docs/ROBUSTNESS.md, class
//! L-ff). The unstable mode is the tangent's most negative eigenvector, and the shifted
//! factorisation that the direction needed already isolates it: inverse iteration with
//! K + τD converges to the generalised eigenvector of K v = λ D v with the smallest λ,
//! which is negative exactly where τ was needed. Along ±v the energy falls as ½ λ α²,
//! well above round-off.

use super::{dot, norm2, norm_inf, Iteration, Newton, NewtonError, NewtonOptions, System};
use crate::linsolve::{
    diagonal, shift_weight, solve_positive, Factorization, LinearError, LinearSolve, ShiftScan,
};
use faer::sparse::SparseColMatRef;

/// Inverse iterations for the unstable mode: the ratio of the two smallest eigenvalues of
/// K + τD is small where τ was just enough, so a few suffice.
const INVERSE_ITERATIONS: usize = 8;

/// Backtracking halvings of the step along the mode.
const CURVATURE_HALVINGS: usize = 40;

impl Newton {
    /// From `u`: if the tangent there is not positive definite, a step along its most
    /// negative mode that lowers W by at least half the quadratic model's prediction, left
    /// in `self.trial`; None where K is positive definite, the mode's curvature is not
    /// negative, or no step lowers W measurably.
    pub(super) fn negative_curvature_step<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        options: &NewtonOptions,
        linear: &mut L,
    ) -> Result<Option<Iteration>, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        let iteration = self.iteration();
        let pattern = system.pattern_id();
        let mut r = vec![0.0; u.len()];
        let (w0, k) = system
            .tangent(u, &mut r)
            .map_err(|source| NewtonError::Evaluation {
                iteration,
                source,
                report: self.report.clone(),
            })?;
        let linear_err = |source, report: &super::NewtonReport| NewtonError::Linear {
            iteration,
            source,
            report: report.clone(),
        };
        let mut scratch: Vec<f64> = r.iter().map(|v| -v).collect();
        let p = solve_positive(
            linear,
            pattern,
            k,
            &mut scratch,
            &ShiftScan::fresh(options.shift_growth),
            &mut self.ritz,
        )
        .map_err(|e| linear_err(e, &self.report))?;
        if p.shift == 0.0 {
            return Ok(None);
        }
        let Some((mode, curvature)) =
            unstable_mode(linear, pattern, k, p.shift).map_err(|e| linear_err(e, &self.report))?
        else {
            return Ok(None);
        };
        let factorizations = p.factorizations + INVERSE_ITERATIONS;
        self.search_along_mode(
            system,
            u,
            (w0, &r),
            &mode,
            curvature,
            factorizations,
            p.shift,
        )
    }

    /// Backtracks along ±`mode` (‖mode‖∞ = 1, the sign that does not climb R) from a whole
    /// unit, accepting the first step whose energy is below W(u) plus half the model's
    /// ½ c α² + α Rᵀv.
    #[allow(clippy::too_many_arguments)]
    fn search_along_mode<S: System + ?Sized>(
        &mut self,
        system: &mut S,
        u: &[f64],
        (w0, r): (f64, &[f64]),
        mode: &[f64],
        curvature: f64,
        factorizations: usize,
        shift: f64,
    ) -> Result<Option<Iteration>, NewtonError> {
        let sign = if dot(r, mode) > 0.0 { -1.0 } else { 1.0 };
        let slope = sign * dot(r, mode);
        let noise = super::ENERGY_NOISE * w0.abs().max(1.0);
        let mut alpha = 1.0;
        for evaluations in 1..=CURVATURE_HALVINGS {
            let predicted = alpha * slope + 0.5 * curvature * alpha * alpha;
            if predicted.abs() <= noise {
                break;
            }
            for ((t, &ui), &v) in self.trial.iter_mut().zip(u).zip(mode) {
                *t = ui + alpha * sign * v;
            }
            if let Ok(w) = system.residual(&self.trial, &mut self.trial_r) {
                if w.is_finite() && norm2(&self.trial_r).is_finite() && w <= w0 + 0.5 * predicted {
                    self.last_decrement = -predicted;
                    return Ok(Some(Iteration {
                        residual: norm_inf(&self.trial_r),
                        energy: w,
                        increment: alpha,
                        step: alpha,
                        shift,
                        factorization: Factorization::ShiftedCholesky,
                        factorizations,
                        evaluations,
                        convexified: false,
                    }));
                }
            }
            alpha *= 0.5;
        }
        Ok(None)
    }
}

/// The generalised eigenvector of K v = λ D v with the smallest λ, by inverse iteration
/// with K + τD (positive definite), scaled to ‖v‖∞ = 1, and its curvature vᵀKv; None
/// where that curvature is not negative.
fn unstable_mode<L: LinearSolve + ?Sized>(
    linear: &mut L,
    pattern: u64,
    k: SparseColMatRef<'_, usize, f64>,
    tau: f64,
) -> Result<Option<(Vec<f64>, f64)>, LinearError> {
    let (d, scale) = diagonal(k)?;
    let d: Vec<f64> = d.iter().map(|&v| shift_weight(v, scale)).collect();
    // A fixed start with components along every mode: the residual itself lies in the
    // symmetric subspace the iteration was trapped in. Determinism needs no random seed.
    let mut v: Vec<f64> = (0..d.len())
        .map(|i| 1.0 + ((i as f64) * 0.618_033_988_749_895).fract())
        .collect();
    for _ in 0..INVERSE_ITERATIONS {
        let mut rhs: Vec<f64> = v.iter().zip(&d).map(|(a, b)| a * b).collect();
        if !linear.solve_shifted(pattern, k, tau, &mut rhs)? {
            return Err(LinearError::Singular(
                "the shifted tangent stopped being positive definite".into(),
            ));
        }
        let n = norm_inf(&rhs);
        v = rhs.iter().map(|x| x / n).collect();
    }
    let curvature = dot(&v, &multiply(k, &v));
    Ok((curvature < 0.0).then_some((v, curvature)))
}

/// K v for K with both triangles stored.
fn multiply(k: SparseColMatRef<'_, usize, f64>, v: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for (j, &vj) in v.iter().enumerate() {
        let col = k.col_range(j);
        for (&i, &a) in k.row_idx()[col.clone()].iter().zip(&k.val()[col]) {
            out[i] += a * vj;
        }
    }
    out
}
