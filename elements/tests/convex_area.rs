//! The convexified Hessian of `AreaCell` (`Element::convex_evaluate`, the tangent of the
//! core's `NewtonOptions::convexify`): at random non-trivial polygons (3 to 9 corners,
//! expanded and compressed against A₀) its energy and gradient are `evaluate`'s bit for
//! bit; its Hessian is positive semidefinite, at least the exact one in the Loewner order,
//! and equal to c∇A∇Aᵀ plus the eigen-projection of g∇²A onto the semidefinite matrices
//! computed numerically (so the closed form of |∇²A| is checked against an independent
//! eigen-decomposition); where the exact Hessian is semidefinite (A = A₀) the two are
//! equal, and elsewhere the exact one is indefinite. With an arc side it is Gauss–Newton.

use epimech_elements::{AreaCell, Element, LocalEval, Vector2};
use nalgebra::{DMatrix, SymmetricEigen};
use proptest::prelude::*;

mod common;
use common::polygon;

fn evaluated(e: &AreaCell, pts: &[Vector2<f64>], convex: bool) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(e.n_points());
    if convex {
        e.convex_evaluate(pts, 0.0, &mut out).unwrap();
    } else {
        e.evaluate(pts, 0.0, &mut out).unwrap();
    }
    out
}

fn matrix(out: &LocalEval) -> DMatrix<f64> {
    let m = out.gradient.len();
    DMatrix::from_row_slice(m, m, &out.hessian)
}

fn min_eigenvalue(a: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new(a.clone()).eigenvalues.min()
}

/// The projection of a symmetric matrix onto the semidefinite ones: its negative
/// eigenvalues set to 0.
fn positive_part(a: &DMatrix<f64>) -> DMatrix<f64> {
    let e = SymmetricEigen::new(a.clone());
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0)));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

fn scale(a: &DMatrix<f64>) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300)
}

/// The checks at one state; `pts` has A ≠ A₀ unless `at_reference`.
fn check(e: &AreaCell, pts: &[Vector2<f64>], at_reference: bool) -> Result<(), TestCaseError> {
    let exact = evaluated(e, pts, false);
    let convex = evaluated(e, pts, true);
    prop_assert_eq!(exact.energy.to_bits(), convex.energy.to_bits());
    for (a, b) in exact.gradient.iter().zip(&convex.gradient) {
        prop_assert_eq!(a.to_bits(), b.to_bits());
    }
    let (h, hc) = (matrix(&exact), matrix(&convex));
    let tol = 1e-12 * scale(&h);
    prop_assert!((&hc - hc.transpose()).amax() <= tol, "not symmetric");
    prop_assert!(min_eigenvalue(&hc) >= -tol, "λ_min {}", min_eigenvalue(&hc));
    prop_assert!(
        min_eigenvalue(&(&hc - &h)) >= -tol,
        "not above the exact Hessian: λ_min(Hc − H) = {}",
        min_eigenvalue(&(&hc - &h))
    );
    // H = c∇A∇Aᵀ + g∇²A with ∇E = g∇A: the rank-one part from the gradient alone.
    let a0 = e.reference_area;
    let s = e.relative_change(pts);
    let (c, g) = (e.penalty / (a0 * a0), e.penalty * s / a0);
    if at_reference {
        prop_assert!((&hc - &h).amax() <= tol, "differs where H is semidefinite");
        prop_assert!(min_eigenvalue(&h) >= -tol);
        return Ok(());
    }
    let da = DMatrix::from_column_slice(h.nrows(), 1, &exact.gradient) / g;
    let rank_one = &da * da.transpose() * c;
    let projected = &rank_one + positive_part(&(&h - &rank_one));
    prop_assert!(
        (&hc - &projected).amax() <= 1e-9 * scale(&h),
        "closed form against the eigen-projection: {:e}",
        (&hc - &projected).amax()
    );
    prop_assert!(
        min_eigenvalue(&h) < -tol,
        "the exact Hessian is semidefinite"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_convexified_area_hessian_is_the_semidefinite_part_of_its_curvature(
        n in 3usize..10,
        jitter in prop::collection::vec(-0.2f64..0.2, 18),
        size in 0.5f64..2.0,
        penalty in 0.1f64..10.0,
        reference in prop::sample::select(vec![0.5, 0.8, 1.25, 2.0]),
    ) {
        let pts: Vec<Vector2<f64>> = polygon(n, &jitter[..2 * n]).iter().map(|p| p * size).collect();
        // A₀ a multiple of the polygon's own area: expanded (s > 0) or compressed (s < 0).
        let area = epimech_elements::polygon_area(&pts);
        let e = AreaCell::new(penalty, reference * area, n).unwrap();
        check(&e, &pts, false)?;
        let at = AreaCell::new(penalty, area, n).unwrap();
        check(&at, &pts, true)?;
    }

    #[test]
    fn with_an_arc_side_the_convexified_area_hessian_is_gauss_newton(
        jitter in prop::collection::vec(-0.2f64..0.2, 12),
        reference in 0.5f64..2.0,
    ) {
        let pts = polygon(6, &jitter);
        let e = AreaCell::new(1.5, reference, 6).unwrap().with_arc_side(1, 3).unwrap();
        let exact = evaluated(&e, &pts, false);
        let convex = evaluated(&e, &pts, true);
        prop_assert_eq!(exact.energy.to_bits(), convex.energy.to_bits());
        let hc = matrix(&convex);
        let s = e.relative_change(&pts);
        let g = 1.5 * s / reference;
        let da = DMatrix::from_column_slice(12, 1, &exact.gradient) / g;
        let gauss_newton = &da * da.transpose() * (1.5 / (reference * reference));
        prop_assert!((&hc - gauss_newton).amax() <= 1e-12 * scale(&hc));
        prop_assert!(min_eigenvalue(&hc) >= -1e-12 * scale(&hc));
    }
}
