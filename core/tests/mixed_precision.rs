//! Mixed-precision Cholesky solves (`LinearSolver::mixed_precision`): a single-precision
//! factor refined to a double-precision backward error, and wherever that cannot be had
//! (a factor that fails, a refinement that does not converge) the double-precision
//! solve's answer exactly, so that indefinite and singular matrices are judged as before.

use epimech_core::linsolve::{LinearError, LinearSolve, LinearSolver};
use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};

/// A 2-D grid of springs whose stiffnesses span four decades (1e-2 … 1e2, varying
/// smoothly), plus `ground` times each diagonal entry: positive definite for ground > 0,
/// singular (constant null vector) at 0. Both triangles stored.
fn springs(n: usize, ground: f64) -> SparseColMat<usize, f64> {
    let id = |i: usize, j: usize| i * n + j;
    let k = |a: usize, b: usize| 10f64.powf(2.0 * ((a * 7 + b * 3) as f64 * 0.11).sin());
    let mut diag = vec![0.0; n * n];
    let mut t = Vec::new();
    let mut spring = |p: usize, q: usize, s: f64, t: &mut Vec<Triplet<usize, usize, f64>>| {
        diag[p] += s;
        diag[q] += s;
        t.push(Triplet::new(p, q, -s));
        t.push(Triplet::new(q, p, -s));
    };
    for i in 0..n {
        for j in 0..n {
            if i + 1 < n {
                spring(id(i, j), id(i + 1, j), k(id(i, j), 0), &mut t);
            }
            if j + 1 < n {
                spring(id(i, j), id(i, j + 1), k(id(i, j), 1), &mut t);
            }
        }
    }
    for (p, d) in diag.iter().enumerate() {
        t.push(Triplet::new(p, p, d * (1.0 + ground)));
    }
    SparseColMat::try_new_from_triplets(n * n, n * n, &t).unwrap()
}

fn rhs(len: usize) -> Vec<f64> {
    (0..len).map(|i| (i as f64 * 1.3).cos() + 0.2).collect()
}

fn inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// ‖b − A x‖∞ and ‖A‖∞.
fn residual(a: SparseColMatRef<'_, usize, f64>, x: &[f64], b: &[f64]) -> (f64, f64) {
    let mut r = b.to_vec();
    let mut rows = vec![0.0; b.len()];
    for (j, &xj) in x.iter().enumerate() {
        for (i, &v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
            r[i] -= v * xj;
            rows[i] += v.abs();
        }
    }
    (inf(&r), inf(&rows))
}

fn mixed() -> LinearSolver {
    let mut s = LinearSolver::new();
    s.mixed_precision = true;
    s
}

/// With and without a shift: the refined solution's backward error is that of a
/// double-precision solve (‖b − Ax‖∞ ≤ √n·ε·‖A‖∞·‖x‖∞, the refinement's own test checked
/// independently here on the unpermuted matrix, within a factor 4 for the two residuals'
/// round-off), and it agrees with the double-precision solution to the conditioning's
/// digits; it came from the single-precision factor (refinement steps taken, no fallback).
#[test]
fn a_refined_solution_has_a_double_precision_backward_error() {
    let a = springs(30, 1e-3);
    let n = a.nrows();
    for tau in [0.0, 0.3] {
        let (mut x, mut x64) = (rhs(n), rhs(n));
        let mut solver = mixed();
        assert!(solver.solve_shifted(1, a.as_ref(), tau, &mut x).unwrap());
        assert!(LinearSolver::new()
            .solve_shifted(1, a.as_ref(), tau, &mut x64)
            .unwrap());
        assert!(solver.refinement_steps() >= 1, "tau {tau}");
        assert_eq!(solver.mixed_fallbacks(), 0, "tau {tau}");
        // The shifted matrix itself, to measure the residual against.
        let scale = (0..n)
            .map(|j| {
                a.as_ref()
                    .val_of_col(j)
                    .iter()
                    .fold(0.0f64, |m, v| m.max(v.abs()))
            })
            .fold(0.0, f64::max);
        let shifted: Vec<f64> = {
            let mut v = a.val().to_vec();
            for j in 0..n {
                for (k, i) in (a.col_ptr()[j]..a.col_ptr()[j + 1]).zip(a.row_idx_of_col(j)) {
                    if i == j {
                        v[k] += tau * v[k].abs().max(1e-8 * scale);
                    }
                }
            }
            v
        };
        let m = SparseColMatRef::new(a.symbolic(), &shifted);
        let (r, a_norm) = residual(m, &x, &rhs(n));
        let bound = (n as f64).sqrt() * f64::EPSILON * a_norm * inf(&x);
        assert!(
            r <= 4.0 * bound,
            "tau {tau}: residual {r:e} against {bound:e}"
        );
        let diff = x
            .iter()
            .zip(&x64)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        assert!(diff <= 1e-9 * inf(&x64), "tau {tau}: differs by {diff:e}");
        assert!(
            diff > 0.0,
            "tau {tau}: bit for bit the double solve's: was the mixed path taken?"
        );
    }
}

/// Conditioned beyond single precision (κ ≈ 10¹⁰: the grid grounded at 10⁻¹²): the
/// single-precision factor either fails or does not refine, and the answer is the
/// double-precision solve's, bit for bit.
#[test]
fn beyond_single_precision_the_double_solve_answers() {
    let a = springs(30, 1e-12);
    let n = a.nrows();
    let (mut x, mut x64) = (rhs(n), rhs(n));
    let mut solver = mixed();
    let ok = solver.solve_shifted(1, a.as_ref(), 0.0, &mut x);
    let ok64 = LinearSolver::new().solve_shifted(1, a.as_ref(), 0.0, &mut x64);
    assert_eq!(ok, ok64);
    assert_eq!(ok, Ok(true));
    assert_eq!(solver.mixed_fallbacks(), 1);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&x), bits(&x64));
}

/// An indefinite matrix is refused (false, the right-hand side untouched) and a singular
/// one is refused as the double-precision solve refuses it; a clone keeps the setting.
#[test]
fn indefinite_and_singular_matrices_are_judged_as_in_double_precision() {
    let a = springs(12, 1e-3);
    let n = a.nrows();
    // Indefinite: the grounded grid less 1.5 times a diagonal entry in the middle.
    let mut values = a.val().to_vec();
    let mid = n / 2 + 6;
    let k = (a.col_ptr()[mid]..a.col_ptr()[mid + 1])
        .find(|&k| a.row_idx()[k] == mid)
        .unwrap();
    values[k] *= -0.5;
    let indefinite = SparseColMatRef::new(a.symbolic(), &values);
    let mut x = rhs(n);
    let mut solver = mixed();
    assert_eq!(solver.solve_shifted(1, indefinite, 0.0, &mut x), Ok(false));
    assert_eq!(x, rhs(n));
    assert_eq!(
        LinearSolver::new().solve_shifted(1, indefinite, 0.0, &mut rhs(n)),
        Ok(false)
    );
    // Singular: the ungrounded grid (constant null vector), which the probe reaches.
    let singular = springs(12, 0.0);
    let mut y = rhs(n);
    let got = mixed().solve_shifted(1, singular.as_ref(), 0.0, &mut y);
    let want = LinearSolver::new().solve_shifted(1, singular.as_ref(), 0.0, &mut rhs(n));
    // Its last pivot is round-off: zero or negative (not positive definite), or
    // positive and caught by the probe (`Singular`); the same either way.
    assert_eq!(got, want);
    assert!(
        matches!(want, Ok(false) | Err(LinearError::Singular(_))),
        "{want:?}"
    );
    assert!(solver.clone().mixed_precision);
}
