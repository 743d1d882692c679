//! Solves with the factor of the last successful Cholesky (`LinearSolve::resolve`,
//! `LinearSolve::inverse_block`) and the Woodbury solve of a matrix whose diagonal is raised
//! on a few unknowns (`solve_diagonal_update`), each against a fresh factorisation of the
//! matrix it claims to solve.

use epimech_core::linsolve::{solve_diagonal_update, LinearError, LinearSolve, LinearSolver};
use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};

/// An `n` × `n` grid of nodes, each 2 × 2 square of nodes an element coupling its four
/// unknowns with a stiffness that varies over four decades from element to element (the
/// square's Laplacian plus a little of the identity, so positive definite), assembled with
/// both triangles stored: the block pattern of a tissue's cells.
fn elements(n: usize, ground: f64) -> SparseColMat<usize, f64> {
    let id = |i: usize, j: usize| i * n + j;
    let mut t = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let s = 10f64.powf(2.0 * ((i * 5 + j * 11) as f64 * 0.13).cos());
            let nodes = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            for (a, &p) in nodes.iter().enumerate() {
                for (b, &q) in nodes.iter().enumerate() {
                    let v = if a == b { 3.0 + ground } else { -1.0 };
                    t.push(Triplet::new(p, q, s * v));
                }
            }
        }
    }
    SparseColMat::try_new_from_triplets(n * n, n * n, &t).unwrap()
}

fn rhs(len: usize, phase: f64) -> Vec<f64> {
    (0..len)
        .map(|i| (i as f64 * 1.3 + phase).cos() + 0.2)
        .collect()
}

/// The solution of `a x = b` by a fresh solver's Cholesky at shift `tau`.
fn fresh(a: SparseColMatRef<'_, usize, f64>, tau: f64, b: &[f64]) -> Vec<f64> {
    let mut x = b.to_vec();
    assert!(LinearSolver::new()
        .solve_shifted(9, a, tau, &mut x)
        .unwrap());
    x
}

/// A solver that has factorised `a` at τ = 0 with `b`, the solution, and its count of
/// factorisations then.
fn factorised(a: SparseColMatRef<'_, usize, f64>, b: &[f64]) -> (LinearSolver, Vec<f64>, usize) {
    let mut solver = LinearSolver::new();
    let mut x = b.to_vec();
    assert!(solver.solve_shifted(1, a, 0.0, &mut x).unwrap());
    let count = solver.numeric_count;
    (solver, x, count)
}

fn relative_difference(x: &[f64], y: &[f64]) -> f64 {
    let inf = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, |m, x| m.max(x.abs()));
    inf(&mut x.iter().zip(y).map(|(a, b)| a - b)) / inf(&mut y.iter().copied())
}

/// `a` with `d` added to the diagonal entries of `update`'s unknowns.
fn raised(a: &SparseColMat<usize, f64>, update: &[(usize, f64)]) -> SparseColMat<usize, f64> {
    let mut b = a.clone();
    let (cp, ri) = (
        a.symbolic().col_ptr().to_vec(),
        a.symbolic().row_idx().to_vec(),
    );
    for &(i, d) in update {
        let k = (cp[i]..cp[i + 1]).find(|&k| ri[k] == i).unwrap();
        b.val_mut()[k] += d;
    }
    b
}

/// The unknowns of two clusters of grid nodes (a few cells' worth, as the element bound
/// damps), with raises of 1 to 10⁶ times their diagonal entries.
fn damped_unknowns(a: &SparseColMat<usize, f64>, n: usize) -> Vec<(usize, f64)> {
    let diag = |i: usize| {
        let (cp, ri) = (a.symbolic().col_ptr(), a.symbolic().row_idx());
        a.val()[(cp[i]..cp[i + 1]).find(|&k| ri[k] == i).unwrap()]
    };
    let nodes = [
        (3, 4),
        (3, 5),
        (4, 4),
        (4, 5),
        (n - 5, n - 9),
        (n - 4, n - 9),
    ];
    nodes
        .iter()
        .enumerate()
        .map(|(c, &(i, j))| {
            let u = i * n + j;
            (u, 10f64.powi(c as i32) * diag(u))
        })
        .collect()
}

#[test]
fn resolve_solves_several_right_hand_sides_with_the_last_factor_as_a_fresh_one_does() {
    let a = elements(30, 1e-3);
    let n = a.nrows();
    for tau in [0.0, 0.25] {
        let mut solver = LinearSolver::new();
        let mut first = rhs(n, 0.0);
        assert!(solver
            .solve_shifted(1, a.as_ref(), tau, &mut first)
            .unwrap());
        let count = solver.numeric_count;
        let mut block: Vec<f64> = (0..3).flat_map(|c| rhs(n, c as f64)).collect();
        assert!(solver.resolve(1, &mut block).unwrap());
        assert_eq!(
            solver.numeric_count, count,
            "no factorisation in a re-solve"
        );
        for c in 0..3 {
            let want = fresh(a.as_ref(), tau, &rhs(n, c as f64));
            let got = &block[c * n..(c + 1) * n];
            let e = relative_difference(got, &want);
            assert!(
                e < 1e-13,
                "τ = {tau}, right-hand side {c}: differs by {e:.2e}"
            );
        }
    }
}

#[test]
fn resolve_declines_after_a_failed_factorisation_or_for_another_pattern() {
    let a = elements(12, 1e-3);
    let n = a.nrows();
    let mut solver = LinearSolver::new();
    let mut x = rhs(n, 0.0);
    assert!(solver.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
    let mut b = rhs(n, 1.0);
    assert!(!solver.resolve(2, &mut b).unwrap(), "another pattern's id");
    assert_eq!(b, rhs(n, 1.0));
    // The same pattern made indefinite: the factorisation fails and its factor is gone.
    let mut indefinite = a.clone();
    indefinite.val_mut().iter_mut().for_each(|v| *v = -*v);
    assert!(!solver
        .solve_shifted(1, indefinite.as_ref(), 0.0, &mut x)
        .unwrap());
    assert!(!solver.resolve(1, &mut b).unwrap());
    let mut out = vec![0.0; 4];
    assert!(!solver.inverse_block(1, &[0, 5], &mut out).unwrap());
    assert_eq!(b, rhs(n, 1.0));
    let mut ragged = vec![0.0; n + 1];
    assert!(solver.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
    let err = solver.resolve(1, &mut ragged).unwrap_err();
    assert!(matches!(err, LinearError::InvalidOption(ref m) if m.contains(&format!("{}", n + 1))));
}

#[test]
fn the_inverse_block_is_that_of_fresh_solves() {
    let (grid, a) = (30, elements(30, 1e-3));
    let n = a.nrows();
    let mut solver = LinearSolver::new();
    let mut x = rhs(n, 0.0);
    assert!(solver.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
    let unknowns: Vec<usize> = damped_unknowns(&a, grid).iter().map(|u| u.0).collect();
    let m = unknowns.len();
    let mut block = vec![0.0; m * m];
    assert!(solver.inverse_block(1, &unknowns, &mut block).unwrap());
    for (c, &j) in unknowns.iter().enumerate() {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let column = fresh(a.as_ref(), 0.0, &e);
        let want: Vec<f64> = unknowns.iter().map(|&i| column[i]).collect();
        let got: Vec<f64> = (0..m).map(|r| block[c * m + r]).collect();
        let d = relative_difference(&got, &want);
        assert!(d < 1e-12, "column {c} (unknown {j}) differs by {d:.2e}");
    }
}

#[test]
fn a_diagonal_update_solves_the_damped_matrix_as_its_fresh_factorisation_does() {
    let (grid, a) = (30, elements(30, 1e-3));
    let n = a.nrows();
    let update = damped_unknowns(&a, grid);
    let damped = raised(&a, &update);
    let b = rhs(n, 0.5);
    let (mut solver, f_solution, count) = factorised(a.as_ref(), &b);
    let mut x = b.clone();
    let solved = solve_diagonal_update(
        &mut solver,
        1,
        damped.as_ref(),
        &update,
        &f_solution,
        &mut x,
    )
    .unwrap();
    assert!(solved);
    assert_eq!(solver.numeric_count, count, "no factorisation");
    let want = fresh(damped.as_ref(), 0.0, &b);
    let d = relative_difference(&x, &want);
    // Both solutions have backward errors of round-off size (measured: 9e-16 apart).
    assert!(
        d < 1e-12,
        "differs from the fresh factorisation's by {d:.2e}"
    );
    // The same update from F's factor again: F is still the last factor.
    let mut again = b.clone();
    let update2 = [update.clone(), vec![(7, 1.0)]].concat();
    let damped2 = raised(&a, &update2);
    assert!(solve_diagonal_update(
        &mut solver,
        1,
        damped2.as_ref(),
        &update2,
        &f_solution,
        &mut again
    )
    .unwrap());
    let d2 = relative_difference(&again, &fresh(damped2.as_ref(), 0.0, &b));
    assert!(d2 < 1e-12, "the second update differs by {d2:.2e}");
}

#[test]
fn a_diagonal_update_declines_without_a_kept_factor_and_refuses_a_bad_update() {
    let a = elements(12, 1e-3);
    let n = a.nrows();
    // A mixed-precision solve keeps no double-precision factor of its matrix.
    let mut plain = LinearSolver::new();
    plain.mixed_precision = true;
    let b = rhs(n, 0.0);
    let mut f_solution = b.clone();
    assert!(plain
        .solve_shifted(1, a.as_ref(), 0.0, &mut f_solution)
        .unwrap());
    let update = [(3, 2.0)];
    let damped = raised(&a, &update);
    let mut x = b.clone();
    let solved =
        solve_diagonal_update(&mut plain, 1, damped.as_ref(), &update, &f_solution, &mut x);
    assert!(!solved.unwrap() && plain.mixed_fallbacks() == 0);
    assert_eq!(x, b, "the right-hand side is left as it was");
    for bad in [[(3, 0.0)], [(3, -1.0)], [(n, 1.0)], [(3, f64::NAN)]] {
        let err = solve_diagonal_update(&mut plain, 1, a.as_ref(), &bad, &f_solution, &mut x)
            .unwrap_err();
        assert!(matches!(err, LinearError::InvalidOption(ref m) if m.contains("diagonal update")));
    }
}

/// The block of F⁻¹ over `unknowns` (row-major) from columns of fresh solves.
fn fresh_block(a: SparseColMatRef<'_, usize, f64>, unknowns: &[usize]) -> Vec<f64> {
    let (n, m) = (a.nrows(), unknowns.len());
    let mut block = vec![0.0; m * m];
    for (c, &j) in unknowns.iter().enumerate() {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let column = fresh(a, 0.0, &e);
        for (r, &i) in unknowns.iter().enumerate() {
            block[r * m + c] = column[i];
        }
    }
    block
}

/// The element bound's re-solves of one iteration damp a growing set of unknowns against
/// one factor, and each block takes the columns of L⁻¹ of the blocks before it from the
/// solver's cache: every block, over sets that grow, overlap, come in another order and
/// reach other parts of the grid, is that of fresh solves, and every Woodbury solve on it
/// is the fresh factorisation's of the damped matrix; after a factorisation of another
/// matrix of the pattern the blocks are that matrix's (a stale cache would give F's).
#[test]
fn cached_blocks_and_their_solves_are_those_of_fresh_factorisations() {
    let (grid, a) = (30, elements(30, 1e-3));
    let n = a.nrows();
    let base = damped_unknowns(&a, grid);
    let far: Vec<(usize, f64)> = [17 * grid + 3, 2 * grid + 25, 20 * grid + 20, 7]
        .iter()
        .map(|&u| (u, 3.0))
        .collect();
    let sets: Vec<Vec<(usize, f64)>> = vec![
        base[..2].to_vec(),
        base.clone(),
        // The same unknowns in another order with larger raises, and new ones.
        base.iter()
            .rev()
            .map(|&(i, d)| (i, 10.0 * d))
            .chain(far.clone())
            .collect(),
        // A set that drops some cached unknowns and adds one next to them.
        [far[1..].to_vec(), vec![(base[0].0 + 1, 0.5)]].concat(),
    ];
    let b = rhs(n, 0.25);
    let (mut solver, f_solution, count) = factorised(a.as_ref(), &b);
    for (k, update) in sets.iter().enumerate() {
        let unknowns: Vec<usize> = update.iter().map(|u| u.0).collect();
        let m = unknowns.len();
        let mut block = vec![0.0; m * m];
        assert!(solver.inverse_block(1, &unknowns, &mut block).unwrap());
        let d = relative_difference(&block, &fresh_block(a.as_ref(), &unknowns));
        assert!(d < 1e-12, "set {k}: the block differs by {d:.2e}");
        let damped = raised(&a, update);
        let mut x = b.clone();
        assert!(solve_diagonal_update(
            &mut solver,
            1,
            damped.as_ref(),
            update,
            &f_solution,
            &mut x
        )
        .unwrap());
        let d = relative_difference(&x, &fresh(damped.as_ref(), 0.0, &b));
        assert!(d < 1e-12, "set {k}: the solve differs by {d:.2e}");
    }
    assert_eq!(solver.numeric_count, count, "no factorisation");
    // Another matrix of the pattern: twice F plus a raised diagonal, so its inverse is
    // not a multiple of F's.
    let mut twice = a.clone();
    twice.val_mut().iter_mut().for_each(|v| *v *= 2.0);
    let other = raised(&twice, &far);
    let mut y = b.clone();
    assert!(solver
        .solve_shifted(1, other.as_ref(), 0.0, &mut y)
        .unwrap());
    let unknowns: Vec<usize> = sets[2].iter().map(|u| u.0).collect();
    let m = unknowns.len();
    let mut block = vec![0.0; m * m];
    assert!(solver.inverse_block(1, &unknowns, &mut block).unwrap());
    let d = relative_difference(&block, &fresh_block(other.as_ref(), &unknowns));
    assert!(
        d < 1e-12,
        "after a new factorisation the block differs by {d:.2e}"
    );
}
