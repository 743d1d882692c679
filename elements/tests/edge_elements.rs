//! The line-tension and perimeter elements: gradient and Hessian against central
//! differences at random non-trivial polygons, rigid-motion invariance, and refusals.

use epimech_elements::{Element, ElementError, LineTension, LocalEval, PerimeterCell, Vector2};
use proptest::prelude::*;

mod common;
use common::{polygon, worst};

fn eval<E: Element>(e: &E, pts: &[Vector2<f64>]) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(e.n_points());
    e.evaluate(pts, 0.0, &mut out).unwrap();
    out
}

/// Central differences of the energy (gradient) and of the analytic gradient (Hessian).
fn fd<E: Element>(e: &E, pts: &[Vector2<f64>], h: f64) -> (Vec<f64>, Vec<f64>) {
    let m = 2 * pts.len();
    let (mut g, mut hess) = (vec![0.0; m], vec![0.0; m * m]);
    for j in 0..m {
        let mut p = pts.to_vec();
        let mut q = pts.to_vec();
        p[j / 2][j % 2] += h;
        q[j / 2][j % 2] -= h;
        g[j] = (e.energy(&p, 0.0).unwrap() - e.energy(&q, 0.0).unwrap()) / (2.0 * h);
        let (gp, gq) = (eval(e, &p).gradient, eval(e, &q).gradient);
        for i in 0..m {
            hess[i * m + j] = (gp[i] - gq[i]) / (2.0 * h);
        }
    }
    (g, hess)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn line_tension_derivatives_match_differences(
        j in prop::collection::vec(-0.3f64..0.3, 4), tension in -2.0f64..2.0,
    ) {
        let pts = polygon(2, &j);
        let e = LineTension::new(tension).unwrap();
        let a = eval(&e, &pts);
        let (g, h) = fd(&e, &pts, 1e-6);
        prop_assert!((a.energy - tension * (pts[1] - pts[0]).norm()).abs() <= 1e-14);
        prop_assert!(worst(&a.gradient, &g) <= 1e-6, "gradient {:e}", worst(&a.gradient, &g));
        prop_assert!(worst(&a.hessian, &h) <= 1e-6, "hessian {:e}", worst(&a.hessian, &h));
    }

    #[test]
    fn perimeter_derivatives_match_differences(
        n in 3usize..9, j in prop::collection::vec(-0.2f64..0.2, 18), gamma in 0.01f64..3.0,
    ) {
        let pts = polygon(n, &j);
        let e = PerimeterCell::new(gamma, n).unwrap();
        let a = eval(&e, &pts);
        let p: f64 = (0..n).map(|k| (pts[(k + 1) % n] - pts[k]).norm()).sum();
        prop_assert!((a.energy - 0.5 * gamma * p * p).abs() <= 1e-13 * a.energy);
        let (g, h) = fd(&e, &pts, 1e-6);
        prop_assert!(worst(&a.gradient, &g) <= 1e-6, "gradient {:e}", worst(&a.gradient, &g));
        prop_assert!(worst(&a.hessian, &h) <= 1e-6, "hessian {:e}", worst(&a.hessian, &h));
    }

    #[test]
    fn perimeter_is_invariant_under_rigid_motions(
        j in prop::collection::vec(-0.2f64..0.2, 12), angle in -3.1f64..3.1, t in -5.0f64..5.0,
    ) {
        let pts = polygon(6, &j);
        let rot = nalgebra::Rotation2::new(angle);
        let moved: Vec<_> = pts.iter().map(|p| rot * p + Vector2::new(t, -t)).collect();
        let e = PerimeterCell::new(0.7, 6).unwrap();
        let (a, b) = (eval(&e, &pts), eval(&e, &moved));
        prop_assert!((a.energy - b.energy).abs() <= 1e-12 * a.energy);
        // The forces of an isolated element balance.
        let (fx, fy) = a.gradient.chunks(2).fold((0.0, 0.0), |(x, y), g| (x + g[0], y + g[1]));
        prop_assert!(fx.abs().max(fy.abs()) <= 1e-12 * a.energy);
    }
}

#[test]
fn edge_elements_refuse_bad_parameters_and_degenerate_edges() {
    assert!(matches!(
        LineTension::new(f64::NAN),
        Err(ElementError::InvalidParameter {
            name: "line tension",
            ..
        })
    ));
    assert!(matches!(
        PerimeterCell::new(-1.0, 4),
        Err(ElementError::InvalidParameter {
            name: "perimeter contractility",
            ..
        })
    ));
    assert_eq!(
        PerimeterCell::new(1.0, 2),
        Err(ElementError::TooFewCorners(2))
    );
    let p = Vector2::new(0.3, 0.4);
    let e = LineTension::new(1.0).unwrap();
    assert!(matches!(
        e.energy(&[p, p], 0.0),
        Err(ElementError::ZeroLength(_))
    ));
    let cell = PerimeterCell::new(1.0, 3).unwrap();
    let q = Vector2::new(1.0, 0.0);
    assert!(matches!(
        cell.energy(&[p, p, q], 0.0),
        Err(ElementError::ZeroLength(_))
    ));
}
