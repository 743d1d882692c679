//! The Cholesky path of `LinearSolver`: a caller's fill-reducing ordering gives the
//! solution of the default (AMD) one, a list that is not a permutation is an error naming
//! the entry, and the symbolic analysis is done once per pattern.

use epimech_core::linsolve::{
    nested_dissection, solve_positive, LinearError, LinearSolve, LinearSolver, Ordering, ShiftScan,
};
use faer::sparse::{SparseColMat, Triplet};

/// A 2-D grid Laplacian plus a varying diagonal (positive definite), both triangles stored.
fn grid(n: usize) -> SparseColMat<usize, f64> {
    let id = |i: usize, j: usize| i * n + j;
    let mut t = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let k = id(i, j);
            t.push(Triplet::new(k, k, 4.5 + (k as f64 * 0.37).sin()));
            if i + 1 < n {
                t.push(Triplet::new(k, id(i + 1, j), -1.0));
                t.push(Triplet::new(id(i + 1, j), k, -1.0));
            }
            if j + 1 < n {
                t.push(Triplet::new(k, id(i, j + 1), -1.0));
                t.push(Triplet::new(id(i, j + 1), k, -1.0));
            }
        }
    }
    SparseColMat::try_new_from_triplets(n * n, n * n, &t).unwrap()
}

fn rhs(len: usize) -> Vec<f64> {
    (0..len).map(|i| (i as f64 * 1.3).cos()).collect()
}

#[test]
fn a_custom_ordering_solves_like_amd_and_the_analysis_is_kept() {
    let a = grid(12);
    let n = a.nrows();
    let mut amd = LinearSolver::new();
    let mut x_amd = rhs(n);
    assert!(amd.solve_shifted(1, a.as_ref(), 0.0, &mut x_amd).unwrap());
    // Rows of the grid in reverse, then interleaved: an ordering AMD would not choose.
    let order: Vec<usize> = (0..n)
        .rev()
        .step_by(2)
        .chain((0..n).rev().skip(1).step_by(2))
        .collect();
    let mut custom = LinearSolver::with_ordering(Ordering::Custom(order));
    let mut x = rhs(n);
    assert!(custom.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
    let diff = x
        .iter()
        .zip(&x_amd)
        .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
    assert!(diff < 1e-12, "custom and AMD orderings differ by {diff:e}");
    // A second solve on the same pattern reuses the analysis; a new pattern redoes it.
    let mut again = rhs(n);
    assert!(custom
        .solve_shifted(1, a.as_ref(), 0.5, &mut again)
        .unwrap());
    assert_eq!(custom.symbolic_count, 1);
    assert!(custom
        .solve_shifted(2, a.as_ref(), 0.0, &mut again)
        .unwrap());
    assert_eq!(custom.symbolic_count, 2);
}

/// A clone of a solver that has factorised (and so holds the cached analyses) solves the
/// next matrices of the pattern to the bit as the solver does, by Cholesky and by LU, with
/// the solver's ordering; it redoes the analysis once, and solving with one leaves the
/// other's cache as it was.
#[test]
fn a_clone_solves_as_the_solver_with_its_settings() {
    let a = grid(9);
    let n = a.nrows();
    let order: Vec<usize> = (0..n).rev().collect();
    for lu_only in [false, true] {
        let mut solver = LinearSolver::with_ordering(Ordering::Custom(order.clone()));
        solver.lu_only = lu_only;
        let mut x = rhs(n);
        solver.solve(1, a.as_ref(), &mut x).unwrap();
        let mut clone = solver.clone();
        assert_eq!(clone.ordering, Ordering::Custom(order.clone()));
        assert_eq!(clone.lu_only, lu_only);
        // Other values on the same pattern: the cached analysis is used by the solver only.
        let values: Vec<f64> = a
            .val()
            .iter()
            .enumerate()
            .map(|(k, v)| v * (1.0 + 0.1 * (k as f64).sin().abs()))
            .collect();
        let m = faer::sparse::SparseColMatRef::new(a.symbolic(), &values);
        let (mut from_solver, mut from_clone) = (rhs(n), rhs(n));
        let before = solver.symbolic_count;
        let by = solver.solve(1, m, &mut from_solver).unwrap();
        assert_eq!(solver.symbolic_count, before, "lu_only {lu_only}");
        assert_eq!(clone.solve(1, m, &mut from_clone).unwrap(), by);
        assert_eq!(clone.symbolic_count, before + 1, "lu_only {lu_only}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&from_clone), bits(&from_solver), "lu_only {lu_only}");
    }
}

#[test]
fn an_ordering_that_is_not_a_permutation_is_an_error_naming_the_entry() {
    let a = grid(3);
    let mut order: Vec<usize> = (0..9).collect();
    order[5] = 2;
    let mut solver = LinearSolver::with_ordering(Ordering::Custom(order));
    let mut x = rhs(9);
    match solver.solve_shifted(1, a.as_ref(), 0.0, &mut x) {
        Err(LinearError::Symbolic(msg)) => assert!(msg.contains("entry 5 is 2"), "{msg}"),
        other => panic!("expected a symbolic error, got {other:?}"),
    }
    let mut short = LinearSolver::with_ordering(Ordering::Custom(vec![0, 1, 2]));
    match short.solve_shifted(1, a.as_ref(), 0.0, &mut x) {
        Err(LinearError::Symbolic(msg)) => assert!(msg.contains("3 entries for 9"), "{msg}"),
        other => panic!("expected a symbolic error, got {other:?}"),
    }
}

#[test]
fn a_shift_growth_that_is_not_above_one_is_an_error_naming_it() {
    let a = grid(3);
    for growth in [1.0, 0.5, f64::NAN] {
        let mut x = rhs(9);
        // Indefinite: −a, so that the scan is needed.
        let neg: Vec<f64> = a.val().iter().map(|v| -v).collect();
        let m = faer::sparse::SparseColMatRef::new(a.symbolic(), &neg);
        match solve_positive(
            &mut LinearSolver::new(),
            1,
            m,
            &mut x,
            &ShiftScan::fresh(growth),
            &mut Vec::new(),
        ) {
            Err(LinearError::InvalidOption(msg)) => assert!(msg.contains("shift_growth"), "{msg}"),
            other => panic!("growth {growth}: expected an option error, got {other:?}"),
        }
    }
}

/// Nested dissection from the grid's coordinates: a permutation that solves like AMD, whose
/// last unknowns (the top separator) lie on one grid line across the middle, and whose
/// factor has fewer values than the row-by-row order's band (on this 40 × 40 grid about
/// half; AMD's has fewer still: docs/PERFORMANCE.md).
#[test]
fn nested_dissection_of_a_grid_is_a_small_fill_ordering() {
    let m = 40;
    let a = grid(m);
    let n = a.nrows();
    let coords: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            [
                (k % m) as f64 + 0.01 * (k as f64).sin(),
                2.0 * (k / m) as f64,
            ]
        })
        .collect();
    let order = nested_dissection(&coords, a.symbolic()).unwrap();
    let mut sorted = order.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..n).collect::<Vec<_>>());
    let top: Vec<usize> = order[n - m..].to_vec();
    assert!(
        top.iter().all(|&k| k / m == top[0] / m),
        "top separator {top:?} is not one grid row"
    );
    let solve = |ordering: Ordering| {
        let mut solver = LinearSolver::with_ordering(ordering);
        let mut x = rhs(n);
        assert!(solver.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
        (x, solver.factor_len().unwrap())
    };
    let (x_nd, fill_nd) = solve(Ordering::Custom(order));
    let (x_amd, fill_amd) = solve(Ordering::Amd);
    let (_, fill_band) = solve(Ordering::Custom((0..n).collect()));

    println!("fill: nested dissection {fill_nd}, AMD {fill_amd}, band {fill_band}");
    let diff = x_nd
        .iter()
        .zip(&x_amd)
        .fold(0.0f64, |d, (p, q)| d.max((p - q).abs()));
    assert!(diff < 1e-12, "nested dissection and AMD differ by {diff:e}");
    assert!(
        fill_nd < fill_band,
        "fill {fill_nd} against the band's {fill_band}"
    );
    let bad = nested_dissection(&coords[1..], a.symbolic()).unwrap_err();
    assert!(format!("{bad}").contains("coordinates"), "{bad}");
}

/// A part no larger than a leaf (here the whole 6 × 6 grid, 36 unknowns) is ordered by
/// minimum degree on its own pattern, not in index order: its factor has AMD's fill, below
/// the row-by-row band's, and the solution is AMD's to round-off. On a 12 × 12 grid (split
/// once or more) the factor's fill is below the band's too.
#[test]
fn a_nested_dissection_leaf_is_ordered_by_minimum_degree() {
    let fill_and_solution = |a: &SparseColMat<usize, f64>, ordering: Ordering| {
        let mut solver = LinearSolver::with_ordering(ordering);
        let mut x = rhs(a.nrows());
        assert!(solver.solve_shifted(1, a.as_ref(), 0.0, &mut x).unwrap());
        (solver.factor_len().unwrap(), x)
    };
    for m in [6, 12] {
        let a = grid(m);
        let n = a.nrows();
        let coords: Vec<[f64; 2]> = (0..n).map(|k| [(k % m) as f64, (k / m) as f64]).collect();
        let order = nested_dissection(&coords, a.symbolic()).unwrap();
        let (fill_nd, x_nd) = fill_and_solution(&a, Ordering::Custom(order));
        let (fill_amd, x_amd) = fill_and_solution(&a, Ordering::Amd);
        let (fill_band, _) = fill_and_solution(&a, Ordering::Custom((0..n).collect()));
        println!("{m} x {m}: fill nested dissection {fill_nd}, AMD {fill_amd}, band {fill_band}");
        if m == 6 {
            assert_eq!(fill_nd, fill_amd, "a single leaf is not ordered by AMD");
        }
        assert!(
            fill_nd < fill_band,
            "{m} x {m}: {fill_nd} against the band's {fill_band}"
        );
        let diff = x_nd
            .iter()
            .zip(&x_amd)
            .fold(0.0f64, |d, (p, q)| d.max((p - q).abs()));
        assert!(diff < 1e-12, "{m} x {m}: solutions differ by {diff:e}");
    }
}

/// The shift scan skips the shifts that a Lanczos bound proves too small (lanczos.rs) but
/// ends on the shift the full scan from the first one finds, with the same solution, and
/// factorises fewer times: on grids shifted indefinite by several amounts; and with the
/// bound computed first (a scan that expects an indefinite matrix), fewer again.
#[test]
fn the_shift_scan_skips_hopeless_shifts_and_ends_on_the_full_scans_shift() {
    use epimech_core::linsolve::first_shift;
    let a = grid(12);
    let n = 144;
    for (case, offset) in [0.5, 2.0, 3.0, 3.4, 20.0].into_iter().enumerate() {
        // a − offset·I: indefinite wherever offset exceeds a's smallest eigenvalue (≈ 0.6);
        // below 3.5 its diagonal stays positive, so the scan starts at τ₀ = 10⁻³.
        let diag: Vec<usize> = (0..n)
            .map(|j| {
                (a.col_ptr()[j]..a.col_ptr()[j + 1])
                    .find(|&k| a.row_idx()[k] == j)
                    .unwrap()
            })
            .collect();
        let mut values = a.val().to_vec();
        diag.iter().for_each(|&k| values[k] -= offset);
        let m = faer::sparse::SparseColMatRef::new(a.symbolic(), &values);
        let mut linear = LinearSolver::new();
        let mut x = rhs(n);
        let p = solve_positive(
            &mut linear,
            1,
            m,
            &mut x,
            &ShiftScan::fresh(4.0),
            &mut Vec::new(),
        )
        .unwrap();
        // The full scan by hand: τ = 0, then τ₀·4^k until Cholesky succeeds.
        let mut full = LinearSolver::new();
        let mut y = rhs(n);
        let (mut tau, mut count) = (0.0, 1);
        if !full.solve_shifted(2, m, 0.0, &mut y).unwrap() {
            tau = first_shift(m).unwrap();
            count += 1;
            while !full.solve_shifted(2, m, tau, &mut y).unwrap() {
                tau *= 4.0;
                count += 1;
            }
        }
        assert_eq!(p.shift, tau, "case {case}: offset {offset}");
        assert_eq!(x, y, "case {case}: the same solution, bit for bit");
        assert!(
            p.factorizations <= count,
            "case {case}: {} > {count}",
            p.factorizations
        );
        if (2.0..4.0).contains(&offset) {
            assert!(
                p.factorizations < count,
                "case {case}: nothing skipped ({count})"
            );
        }
        // Expecting an indefinite matrix: the bound comes first, and where it proves the
        // matrix indefinite the unshifted Cholesky is skipped too; a positive definite one
        // (offset 0.5) is still solved unshifted.
        let expecting = ShiftScan {
            expect_indefinite: true,
            ..ShiftScan::fresh(4.0)
        };
        let mut z = rhs(n);
        let q = solve_positive(
            &mut LinearSolver::new(),
            1,
            m,
            &mut z,
            &expecting,
            &mut Vec::new(),
        )
        .unwrap();
        assert_eq!(q.shift, tau, "case {case}: expecting indefinite");
        assert_eq!(z, y, "case {case}: expecting indefinite, the same solution");
        if tau > 0.0 {
            assert!(
                q.factorizations < p.factorizations,
                "case {case}: the unshifted Cholesky was not skipped"
            );
        } else {
            assert_eq!(q.factorizations, 1, "case {case}");
        }
    }
}

/// `Ordering::NestedDissection` orders each new pattern from the solver's coordinates: the
/// factor of a 30 × 30 grid is the caller's `Custom(nested_dissection(..))` one (same fill,
/// same solution bit for bit); coordinates of another count leave the pattern to minimum
/// degree (AMD's fill, counted as a fallback), and coordinates set before a new pattern
/// are used for it.
#[test]
fn the_nested_dissection_ordering_follows_the_solvers_coordinates() {
    let m = 30;
    let a = grid(m);
    let n = a.nrows();
    let coords: Vec<[f64; 2]> = (0..n)
        .map(|k| [(k % m) as f64, (k / m) as f64 + 0.02 * (k as f64).cos()])
        .collect();
    let solve = |solver: &mut LinearSolver, pattern: u64| {
        let mut x = rhs(n);
        assert!(solver
            .solve_shifted(pattern, a.as_ref(), 0.0, &mut x)
            .unwrap());
        (x, solver.factor_len().unwrap())
    };
    let order = nested_dissection(&coords, a.symbolic()).unwrap();
    let (x_custom, fill_custom) =
        solve(&mut LinearSolver::with_ordering(Ordering::Custom(order)), 1);
    let (x_amd, fill_amd) = solve(&mut LinearSolver::new(), 1);
    assert_ne!(
        fill_custom, fill_amd,
        "the test cannot tell the orderings apart"
    );
    let mut nd = LinearSolver::with_ordering(Ordering::NestedDissection);
    nd.coordinates = coords[1..].to_vec();
    let (x, fill) = solve(&mut nd, 1);
    assert_eq!((fill, nd.ordering_fallbacks), (fill_amd, 1));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&x), bits(&x_amd));
    nd.coordinates = coords.clone();
    // The same pattern keeps its analysis; a new one is ordered by the coordinates.
    assert_eq!(solve(&mut nd, 1).1, fill_amd);
    let (x, fill) = solve(&mut nd, 2);
    assert_eq!((fill, nd.ordering_fallbacks), (fill_custom, 1));
    assert_eq!(bits(&x), bits(&x_custom));
    assert_eq!(nd.clone().coordinates, coords);
}
