//! Solving again with the factor of the last successful Cholesky factorisation
//! ([`LinearSolve::resolve`], several right-hand sides at once; [`LinearSolve::inverse_block`],
//! a block of the inverse by forward solves restricted to the elimination tree's paths, in
//! inverse.rs), and on them the solution of a matrix that differs from the factorised one by a positive
//! diagonal on a few unknowns ([`solve_diagonal_update`], by the Woodbury identity): the
//! element bound's re-solve, whose damping raises the diagonal of the unknowns of a few
//! cells (newton/element_bound.rs).

use super::cholesky::Cholesky;
use super::{check_solution, LinearError, LinearSolve};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky};
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Par};

/// The factor of a Cholesky's last matrix: its analysis, its values, the elimination order
/// (`order[k]` the unknown eliminated k-th) and the parallelism of its solves.
pub(super) type Factor<'a> = (&'a SymbolicCholesky<usize>, &'a [f64], &'a [usize], Par);
/// Backward error ‖b − A x‖∞ / (‖A‖∞‖x‖∞ + ‖b‖∞) a solution of [`DiagonalUpdate`] must
/// meet; one refinement step is taken where the first does not. A Cholesky's backward
/// error is a small multiple of the unit round-off (≈ 1e-16) times the fill's growth, so
/// this is far above the round-off of either solve and far below a change of the
/// solution that a Newton direction would notice.
const BACKWARD_ERROR: f64 = 1e-12;

/// The [`LinearSolve::resolve`] of the default solver: `rhs` holds `rhs.len() / n`
/// right-hand sides one after another; false, `rhs` unchanged, where `chol` is not of
/// `pattern` or holds no factor of its last matrix.
pub(super) fn resolve(
    chol: Option<&Cholesky>,
    pattern: u64,
    rhs: &mut [f64],
) -> Result<bool, LinearError> {
    let Some((symbolic, values, order, par)) = last_factor(chol, pattern) else {
        return Ok(false);
    };
    let llt = LltRef::new(symbolic, values);
    let n = order.len();
    if n == 0 || rhs.len() % n != 0 {
        return Err(LinearError::InvalidOption(format!(
            "resolve: {} values are not whole right-hand sides of {n} unknowns",
            rhs.len()
        )));
    }
    let k = rhs.len() / n;
    let mut permuted = vec![0.0; rhs.len()];
    for (p, b) in permuted.chunks_exact_mut(n).zip(rhs.chunks_exact(n)) {
        for (pi, &i) in p.iter_mut().zip(order) {
            *pi = b[i];
        }
    }
    let mut scratch = MemBuffer::try_new(llt.symbolic().solve_in_place_scratch::<f64>(k, par))
        .map_err(|e| LinearError::Symbolic(format!("scratch memory: {e:?}")))?;
    llt.solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut permuted, n, k),
        par,
        MemStack::new(&mut scratch),
    );
    for (b, p) in rhs.chunks_exact_mut(n).zip(permuted.chunks_exact(n)) {
        for (&pi, &i) in p.iter().zip(order) {
            b[i] = pi;
        }
    }
    Ok(true)
}

/// The factor of `chol`'s last matrix where it is of `pattern`.
fn last_factor(chol: Option<&Cholesky>, pattern: u64) -> Option<Factor<'_>> {
    chol.filter(|c| c.pattern == pattern)
        .and_then(Cholesky::last_factor)
}

/// Solves `a x = rhs` in place, `a` = F + Σ_{i∈S} d_i e_i e_iᵀ with `update` the pairs
/// (i, d_i), d_i > 0, each unknown once, F the matrix of the last successful Cholesky
/// factorisation of `linear` and `f_solution` = F⁻¹ rhs, from F's factor alone: with
/// U = [e_i]_{i∈S}, C = diag(d) and G = I + C^{½} (F⁻¹)_{SS} C^{½} (every eigenvalue ≥ 1),
///
/// x = F⁻¹(rhs − U C^{½} y),  G y = C^{½} (F⁻¹ rhs)_S
///
/// (the Woodbury identity: then C^{½} y = C x_S, so F x = rhs − U C Uᵀ x). a is positive
/// definite because F is and d > 0. The cost is the block (F⁻¹)_{SS}
/// ([`LinearSolve::inverse_block`]), a dense |S| × |S| Cholesky and one solve with F's
/// factor. Each solution is checked against `a` itself (its backward error, at most
/// [`BACKWARD_ERROR`] after at most one refinement step), so where this claims one it is
/// `a`'s to round-off. Ok(false), `rhs` unchanged, where `linear` keeps no factor, G is not
/// numerically positive definite, or the solution fails the test: the caller factorises.
pub fn solve_diagonal_update<L: LinearSolve + ?Sized>(
    linear: &mut L,
    pattern: u64,
    a: SparseColMatRef<'_, usize, f64>,
    update: &[(usize, f64)],
    f_solution: &[f64],
    rhs: &mut [f64],
) -> Result<bool, LinearError> {
    let n = rhs.len();
    if let Some(&(i, d)) = update
        .iter()
        .find(|&&(i, d)| i >= n || !(d > 0.0 && d.is_finite()))
    {
        return Err(LinearError::InvalidOption(format!(
            "diagonal update: unknown {i} raised by {d} (needs an unknown below {n} and a \
             finite raise above 0)"
        )));
    }
    let m = update.len();
    let unknowns: Vec<usize> = update.iter().map(|&(i, _)| i).collect();
    let mut g = vec![0.0; m * m];
    if !linear.inverse_block(pattern, &unknowns, &mut g)? {
        return Ok(false);
    }
    let root: Vec<f64> = update.iter().map(|&(_, d)| d.sqrt()).collect();
    for r in 0..m {
        for c in 0..m {
            g[r * m + c] *= root[r] * root[c];
        }
        g[r * m + r] += 1.0;
    }
    if !dense_cholesky(&mut g, m) {
        return Ok(false);
    }
    // x ← F⁻¹(b − U C^{½} y), G y = C^{½}(F⁻¹b)_S, from `fb` = F⁻¹b.
    let correct = |linear: &mut L, b: &[f64], fb: &[f64], x: &mut [f64]| {
        let mut y: Vec<f64> = unknowns
            .iter()
            .zip(&root)
            .map(|(&i, s)| s * fb[i])
            .collect();
        dense_solve(&g, m, &mut y);
        x.copy_from_slice(b);
        for ((&i, s), yi) in unknowns.iter().zip(&root).zip(&y) {
            x[i] -= s * yi;
        }
        linear.resolve(pattern, x)
    };
    let mut x = vec![0.0; n];
    if !correct(linear, rhs, f_solution, &mut x)? {
        return Ok(false);
    }
    let mut residual = vec![0.0; n];
    let norm_a = residual_of(a, &x, rhs, &mut residual);
    if backward_error(norm_a, &x, rhs, &residual) > BACKWARD_ERROR {
        let mut f_r = residual.clone();
        let mut dx = vec![0.0; n];
        if !(linear.resolve(pattern, &mut f_r)? && correct(linear, &residual, &f_r, &mut dx)?) {
            return Ok(false);
        }
        x.iter_mut().zip(&dx).for_each(|(xi, d)| *xi += d);
        residual_of(a, &x, rhs, &mut residual);
        if backward_error(norm_a, &x, rhs, &residual) > BACKWARD_ERROR {
            return Ok(false);
        }
    }
    check_solution(&x, rhs, diagonal_scale(a), "Woodbury")?;
    rhs.copy_from_slice(&x);
    Ok(true)
}

/// residual ← b − A x (A with both triangles stored); returns ‖A‖∞.
fn residual_of(
    a: SparseColMatRef<'_, usize, f64>,
    x: &[f64],
    b: &[f64],
    residual: &mut [f64],
) -> f64 {
    residual.copy_from_slice(b);
    let mut row_sums = vec![0.0f64; b.len()];
    let (cp, ri, v) = (a.col_ptr(), a.row_idx(), a.val());
    for j in 0..a.ncols() {
        for k in cp[j]..cp[j + 1] {
            residual[ri[k]] -= v[k] * x[j];
            row_sums[ri[k]] += v[k].abs();
        }
    }
    row_sums.iter().fold(0.0, |m, &s| m.max(s))
}

fn backward_error(norm_a: f64, x: &[f64], b: &[f64], residual: &[f64]) -> f64 {
    let inf = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let e = inf(residual) / (norm_a * inf(x) + inf(b));
    if e.is_nan() {
        f64::INFINITY
    } else {
        e
    }
}

/// The largest diagonal magnitude of `a` (0 where it has none stored).
fn diagonal_scale(a: SparseColMatRef<'_, usize, f64>) -> f64 {
    let (cp, ri, v) = (a.col_ptr(), a.row_idx(), a.val());
    (0..a.ncols())
        .flat_map(|j| (cp[j]..cp[j + 1]).filter(move |&k| ri[k] == j))
        .fold(0.0f64, |m, k| m.max(v[k].abs()))
}

/// In-place Cholesky of the m × m row-major lower triangle `g` (the upper part is not
/// read); false where a pivot is not positive.
fn dense_cholesky(g: &mut [f64], m: usize) -> bool {
    for j in 0..m {
        let mut d = g[j * m + j];
        for k in 0..j {
            d -= g[j * m + k] * g[j * m + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        g[j * m + j] = d;
        for i in j + 1..m {
            let mut s = g[i * m + j];
            for k in 0..j {
                s -= g[i * m + k] * g[j * m + k];
            }
            g[i * m + j] = s / d;
        }
    }
    true
}

/// Solves L Lᵀ z = z in place with `l` from [`dense_cholesky`].
fn dense_solve(l: &[f64], m: usize, z: &mut [f64]) {
    for i in 0..m {
        let s = (0..i).fold(z[i], |s, k| s - l[i * m + k] * z[k]);
        z[i] = s / l[i * m + i];
    }
    for i in (0..m).rev() {
        let s = (i + 1..m).fold(z[i], |s, k| s - l[k * m + i] * z[k]);
        z[i] = s / l[i * m + i];
    }
}
