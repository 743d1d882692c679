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

/// Lanczos steps at most for systems of fewer than [`SMALL`] unknowns. A skipped shift
/// saves a factorisation that would fail at its first non-positive pivot; on a small
/// system that costs less than a few products with K (measured on the 95-cell tyssue
/// sheet, 453 unknowns: two failed factorisations 0.03 ms in all, the driver's own share
/// of the solve, mostly this bound, 23 %; docs/PERFORMANCE.md, session 10). Any number of
/// steps gives a valid bound, so the iterates do not depend on it.
const SMALL_STEPS: usize = 8;
const SMALL: usize = 1000;

/// The step budget for a system of `n` unknowns.
fn max_steps(n: usize) -> usize {
    if n < SMALL {
        SMALL_STEPS.min(n)
    } else {
        STEPS.min(n)
    }
}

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
/// the smallest Ritz value of at most [`max_steps`] Lanczos steps, stopped early once it has
/// settled. `a` is symmetric with both triangles stored, `weights` is D's diagonal
/// (positive). The recurrence starts from `carried`, the Ritz vector the last bound of the
/// solve left there (successive tangents are alike, so it is close to the wanted mode and
/// the value settles in fewer steps), mixed with a fixed vector that has components on
/// every mode; an empty `carried` starts from the fixed vector alone. The Ritz vector of
/// this bound is left in `carried`. Any start gives a valid bound.
pub(crate) fn smallest_ritz_value(
    a: SparseColMatRef<'_, usize, f64>,
    weights: &[f64],
    carried: &mut Vec<f64>,
) -> f64 {
    let n = a.ncols();
    let scale: Vec<f64> = weights.iter().map(|w| 1.0 / w.sqrt()).collect();
    let mut q = start_vector(n, carried);
    let mut q_prev = vec![0.0; n];
    let mut w = vec![0.0; n];
    let mut scaled = vec![0.0; n];
    let steps = max_steps(n);
    let (mut alphas, mut betas) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(steps);
    let mut beta_prev = 0.0;
    let mut last_look = f64::INFINITY;
    for step in 0..steps {
        scaled_product(a, &scale, &q, &mut scaled, &mut w);
        for (wi, &p) in w.iter_mut().zip(&q_prev) {
            *wi -= beta_prev * p;
        }
        let alpha = crate::newton::dot(&q, &w);
        for (wi, &qi) in w.iter_mut().zip(&q) {
            *wi -= alpha * qi;
        }
        alphas.push(alpha);
        basis.push(q.clone());
        let beta = crate::newton::norm2(&w);
        // An invariant subspace (β = 0 up to round-off) holds exact eigenvalues already.
        let invariant = beta.partial_cmp(&(1e-12 * alpha.abs().max(beta_prev)))
            != Some(std::cmp::Ordering::Greater);
        if step + 1 == steps || invariant {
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
    let theta = smallest_tridiagonal_eigenvalue(&alphas, &betas);
    *carried = ritz_vector(&basis, &alphas, &betas, theta);
    theta
}

/// Weight of the fixed vector in a carried start: enough that no mode is missing from it.
const FIXED_SHARE: f64 = 0.1;

/// The unit start vector: the fixed one (entries of one sign and varying size), plus
/// `carried` where it is a finite vector of the right length.
fn start_vector(n: usize, carried: &[f64]) -> Vec<f64> {
    let mut q: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64 * 0.7).sin()).collect();
    let norm = crate::newton::norm2(&q);
    q.iter_mut().for_each(|x| *x /= norm);
    let carried_norm = crate::newton::norm2(carried);
    if carried.len() == n && carried_norm.is_finite() && carried_norm > 0.0 {
        for (qi, &c) in q.iter_mut().zip(carried) {
            *qi = FIXED_SHARE * *qi + c / carried_norm;
        }
        let norm = crate::newton::norm2(&q);
        q.iter_mut().for_each(|x| *x /= norm);
    }
    q
}

/// The Ritz vector of the Ritz value `theta`: the Lanczos basis combined with the
/// tridiagonal's eigenvector (two inverse iterations with T − σI, σ just below `theta`,
/// the smallest eigenvalue, so that T − σI is positive definite and its LDLᵀ needs no
/// pivoting). Empty where that fails (a vector that is not finite).
fn ritz_vector(basis: &[Vec<f64>], alphas: &[f64], betas: &[f64], theta: f64) -> Vec<f64> {
    let k = alphas.len();
    let sigma = theta - 1e-6 * theta.abs().max(1.0);
    let mut s = vec![1.0; k];
    for _ in 0..2 {
        // Thomas algorithm on (T − σI) x = s.
        let (mut d, mut y) = (vec![0.0; k], vec![0.0; k]);
        for i in 0..k {
            let (l, prev) = if i > 0 {
                (betas[i - 1] / d[i - 1], y[i - 1])
            } else {
                (0.0, 0.0)
            };
            d[i] = alphas[i] - sigma - if i > 0 { l * betas[i - 1] } else { 0.0 };
            y[i] = s[i] - l * prev;
        }
        for i in (0..k).rev() {
            let next = if i + 1 < k { betas[i] * s[i + 1] } else { 0.0 };
            s[i] = (y[i] - next) / d[i];
        }
        let norm = crate::newton::norm2(&s);
        s.iter_mut().for_each(|x| *x /= norm);
    }
    if !s.iter().all(|v| v.is_finite()) {
        return Vec::new();
    }
    let mut v = vec![0.0; basis.first().map_or(0, Vec::len)];
    for (q, &c) in basis.iter().zip(&s) {
        for (vi, &qi) in v.iter_mut().zip(q) {
            *vi += c * qi;
        }
    }
    v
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

    /// The bound from a carried start is as valid as from the fixed one (never below
    /// λ_min), and the vector left behind is the Ritz vector of the value returned: on
    /// 2·tridiag(−1, 2, −1) − 3I of size 40 (λ_min = 4 − 4cos(π/41) − 3 < 0), D = 1.
    #[test]
    fn a_carried_start_gives_a_valid_bound_and_leaves_its_ritz_vector() {
        let n = 40;
        let mut triplets = Vec::new();
        for i in 0..n {
            triplets.push(faer::sparse::Triplet::new(i, i, 1.0));
            if i + 1 < n {
                triplets.push(faer::sparse::Triplet::new(i, i + 1, -2.0));
                triplets.push(faer::sparse::Triplet::new(i + 1, i, -2.0));
            }
        }
        let a = faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .unwrap();
        let lambda_min = 4.0 - 4.0 * (std::f64::consts::PI / (n as f64 + 1.0)).cos() - 3.0;
        let weights = vec![1.0; n];
        let mut carried = Vec::new();
        for call in 0..3 {
            let theta = smallest_ritz_value(a.as_ref(), &weights, &mut carried);
            assert!(
                theta >= lambda_min - 1e-12,
                "call {call}: {theta} < {lambda_min}"
            );
            assert_eq!(carried.len(), n, "call {call}");
            let mut av = vec![0.0; n];
            scaled_product(a.as_ref(), &weights, &carried, &mut vec![0.0; n], &mut av);
            let quotient =
                crate::newton::dot(&carried, &av) / crate::newton::dot(&carried, &carried);
            assert!(
                (quotient - theta).abs() <= 1e-8 * theta.abs().max(1.0),
                "call {call}: {quotient} vs {theta}"
            );
        }
    }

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
