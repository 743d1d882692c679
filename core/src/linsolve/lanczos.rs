//! A lower bound on the shift τ that makes K + τD positive definite, from a few Lanczos
//! steps, so that the shift scan of [`super::solve_positive`] skips the shifts that cannot
//! succeed instead of factorising each of them.
//!
//! K + τD ≻ 0 exactly when τ > τ* = −λ_min(D^{-1/2} K D^{-1/2}). The smallest Ritz value θ
//! of any Krylov subspace is never below λ_min (Cauchy interlacing), so −θ ≤ τ*: every τ
//! below −θ leaves K + τD indefinite, its scaled smallest eigenvalue at most τ + θ < 0.
//! Round-off in the Lanczos recurrence moves θ by O(ε‖K‖), and a Cholesky factorisation
//! is backward stable to O(nε), so a shift is skipped only where τ + θ is below
//! −[`MARGIN`]·max(1, |θ|), orders of magnitude beyond both: the skipped factorisations
//! would all have failed, and the scan ends on the same τ with the same solution as the
//! full scan. (Until session 7 the margin was half of −θ: the scan then still factorised
//! the grid shifts between −θ/2 and −θ, which failed.)

use faer::sparse::SparseColMatRef;

/// Lanczos steps at most: enough for the most negative eigenvalue of the scaled tangents
/// of the tyssue sheets to within a few per cent (docs/PERFORMANCE.md), and a
/// matrix–vector product each, against a factorisation per skipped shift.
const STEPS: usize = 24;

/// Steps between two looks at the smallest Ritz value, and the relative change between
/// two looks below which it has settled and the recurrence stops: the scan needs the bound
/// to within its grid's factor, not to many digits, and a step costs about 1/27 of a
/// factorisation at 6657 unknowns and 1/12 at 1739 (perf profiles of the tyssue sheets),
/// so the full 24 steps cost two factorisations there. Any number of steps gives a valid
/// bound. Measured on the tyssue
/// sheets (Lanczos steps of the example's two relaxations, factorisations of one; 95 / 396 /
/// 1589 cells): 2 % every 4 steps 520 / 25, 656 / 25, 1776 / 76;
/// 10 % every 2 (kept) 372 / 25, 544 / 25, 1400 / 76; 25 % every 2 280 / 25, 460 / 26,
/// 1152 / 77; at most 12 steps 288 / 25, 400 / 27, 1008 / 84 (docs/PERFORMANCE.md).
const CHECK_EVERY: usize = 2;
const SETTLED: f64 = 0.1;

/// Bisections of the tridiagonal's smallest eigenvalue.
const BISECTIONS: usize = 60;

/// Relative margin of a shift below the bound before it counts as proven too small.
const MARGIN: f64 = 1e-6;

/// Whether a shift τ is proven to leave the matrix indefinite by the bound `needed` = −θ.
pub(super) fn proven_too_small(tau: f64, needed: f64) -> bool {
    tau < needed - MARGIN * needed.abs().max(1.0)
}

/// An upper estimate of λ_min(D^{-1/2} A D^{-1/2}), never below it in exact arithmetic:
/// the smallest Ritz value of at most [`STEPS`] Lanczos steps from a fixed start vector,
/// stopped early once it has settled. `a` is symmetric with both triangles stored,
/// `weights` is D's diagonal (positive).
pub(crate) fn smallest_ritz_value(a: SparseColMatRef<'_, usize, f64>, weights: &[f64]) -> f64 {
    let n = a.ncols();
    let scale: Vec<f64> = weights.iter().map(|w| 1.0 / w.sqrt()).collect();
    let mut q: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64 * 0.7).sin()).collect();
    let norm = crate::newton::norm2(&q);
    q.iter_mut().for_each(|x| *x /= norm);
    let mut q_prev = vec![0.0; n];
    let mut w = vec![0.0; n];
    let mut scaled = vec![0.0; n];
    let (mut alphas, mut betas) = (Vec::with_capacity(STEPS), Vec::with_capacity(STEPS));
    let mut beta_prev = 0.0;
    let mut last_look = f64::INFINITY;
    for step in 0..STEPS.min(n) {
        scaled_product(a, &scale, &q, &mut scaled, &mut w);
        for (wi, &p) in w.iter_mut().zip(&q_prev) {
            *wi -= beta_prev * p;
        }
        let alpha = crate::newton::dot(&q, &w);
        for (wi, &qi) in w.iter_mut().zip(&q) {
            *wi -= alpha * qi;
        }
        alphas.push(alpha);
        let beta = crate::newton::norm2(&w);
        // An invariant subspace (β = 0 up to round-off) holds exact eigenvalues already.
        let invariant = beta.partial_cmp(&(1e-12 * alpha.abs().max(beta_prev)))
            != Some(std::cmp::Ordering::Greater);
        if step + 1 == STEPS.min(n) || invariant {
            break;
        }
        if (step + 1) % CHECK_EVERY == 0 {
            let theta = smallest_tridiagonal_eigenvalue(&alphas, &betas);
            if last_look - theta <= SETTLED * theta.abs() {
                break;
            }
            last_look = theta;
        }
        betas.push(beta);
        std::mem::swap(&mut q_prev, &mut q);
        for (qi, &wi) in q.iter_mut().zip(&w) {
            *qi = wi / beta;
        }
        beta_prev = beta;
    }
    smallest_tridiagonal_eigenvalue(&alphas, &betas)
}

/// y = S A S x with S = diag(`scale`), A symmetric with both triangles stored (column j of
/// A is row j); `sx` is scratch for S x.
fn scaled_product(
    a: SparseColMatRef<'_, usize, f64>,
    scale: &[f64],
    x: &[f64],
    sx: &mut [f64],
    y: &mut [f64],
) {
    for ((t, &xi), &si) in sx.iter_mut().zip(x).zip(scale) {
        *t = si * xi;
    }
    let (cp, ri, v) = (a.col_ptr(), a.row_idx(), a.val());
    for (j, yj) in y.iter_mut().enumerate() {
        let (rows, vals) = (&ri[cp[j]..cp[j + 1]], &v[cp[j]..cp[j + 1]]);
        let sum: f64 = rows.iter().zip(vals).map(|(&i, &aij)| aij * sx[i]).sum();
        *yj = scale[j] * sum;
    }
}

/// An upper end of a bracket of the smallest eigenvalue of the symmetric tridiagonal
/// matrix with diagonal `alphas` and off-diagonal `betas`, by bisection on the Sturm count.
fn smallest_tridiagonal_eigenvalue(alphas: &[f64], betas: &[f64]) -> f64 {
    // Gershgorin: every eigenvalue lies in [lo, hi].
    let radius = |i: usize| {
        let left = if i > 0 { betas[i - 1].abs() } else { 0.0 };
        left + betas.get(i).map_or(0.0, |b| b.abs())
    };
    let lo = (0..alphas.len())
        .map(|i| alphas[i] - radius(i))
        .fold(f64::INFINITY, f64::min);
    let hi = (0..alphas.len())
        .map(|i| alphas[i] + radius(i))
        .fold(f64::NEG_INFINITY, f64::max);
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if eigenvalues_below(alphas, betas, mid) >= 1 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// How many eigenvalues of the tridiagonal matrix lie below `x` (Sturm sequence: the
/// negative pivots of the LDLᵀ factorisation of T − xI).
fn eigenvalues_below(alphas: &[f64], betas: &[f64], x: f64) -> usize {
    let mut count = 0;
    let mut d = 1.0;
    for (i, &a) in alphas.iter().enumerate() {
        let b2 = if i > 0 {
            betas[i - 1] * betas[i - 1]
        } else {
            0.0
        };
        d = a - x - if i > 0 { b2 / d } else { 0.0 };
        if d == 0.0 {
            // A zero pivot: perturb it, as LAPACK's dstebz does.
            d = -f64::EPSILON * (a.abs() + x.abs()).max(f64::MIN_POSITIVE);
        }
        if d < 0.0 {
            count += 1;
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sturm_count_of_a_known_tridiagonal() {
        // T = tridiag(−1, 2, −1) of size 3: eigenvalues 2 − √2, 2, 2 + √2.
        let (a, b) = ([2.0, 2.0, 2.0], [-1.0, -1.0]);
        assert_eq!(eigenvalues_below(&a, &b, 0.5), 0);
        assert_eq!(eigenvalues_below(&a, &b, 1.0), 1);
        assert_eq!(eigenvalues_below(&a, &b, 3.0), 2);
        let smallest = smallest_tridiagonal_eigenvalue(&a, &b);
        assert!(smallest >= 2.0 - 2f64.sqrt() && smallest < 2.0 - 2f64.sqrt() + 1e-12);
    }
}
