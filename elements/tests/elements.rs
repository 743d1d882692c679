//! Element behaviour that does not need the assembler: the chain rule through the
//! interpolation operator (against differences of the energy over node positions),
//! rigid-motion invariance, stress-free states and error reporting.

use epimech_elements::materials::{LinearSpring, MaxwellBar, MaxwellState};
use epimech_elements::{
    polygon_area, AreaCell, Bar, Drag, Element, ElementError, Interpolation, LocalEval, PointRef,
    Stencil, Vector2,
};
use proptest::prelude::*;

mod common;
use common::worst;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

fn eval<E: Element + ?Sized>(e: &E, pts: &[Vector2<f64>], dt: f64) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(e.n_points());
    e.evaluate(pts, dt, &mut out).unwrap();
    out
}

/// Gradient with respect to the stencil's nodes from central differences of the energy,
/// and Hessian from central differences of that node gradient as the stencil computes it
/// (so that the Hessian check does not pay the h⁻² round-off of second differences).
fn node_fd<E: Element>(
    e: &E,
    s: &Stencil,
    x: &[Vector2<f64>],
    dt: f64,
    h: f64,
) -> (Vec<f64>, Vec<f64>) {
    let dofs: Vec<(usize, usize)> = s.nodes().iter().flat_map(|&n| [(n, 0), (n, 1)]).collect();
    let m = dofs.len();
    let mut pts = Vec::new();
    let shifted = |k: usize, d: f64| {
        let mut y = x.to_vec();
        let (n, c) = dofs[k];
        y[n][c] += d;
        y
    };
    let mut g = vec![0.0; m];
    let mut hess = vec![0.0; m * m];
    for i in 0..m {
        let (p, q) = (shifted(i, h), shifted(i, -h));
        let mut energy = |y: &[Vector2<f64>]| {
            s.gather(y, &mut pts);
            e.energy(&pts, dt).unwrap()
        };
        g[i] = (energy(&p) - energy(&q)) / (2.0 * h);
        let (gp, gq) = (node_analytic(e, s, &p, dt).0, node_analytic(e, s, &q, dt).0);
        for j in 0..m {
            hess[j * m + i] = (gp[j] - gq[j]) / (2.0 * h);
        }
    }
    (g, hess)
}

/// Analytic node-level gradient and Hessian through the stencil.
fn node_analytic<E: Element>(
    e: &E,
    s: &Stencil,
    x: &[Vector2<f64>],
    dt: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut pts = Vec::new();
    s.gather(x, &mut pts);
    let local = eval(e, &pts, dt);
    let (mut g, mut h) = (Vec::new(), Vec::new());
    s.scatter(&local, &mut g, &mut h);
    (g, h)
}

/// Six nodes of a small patch, two triangles sharing an edge, and independent nodes.
fn patch(jitter: &[f64]) -> (Vec<Vector2<f64>>, Interpolation) {
    let mut x = vec![
        v(0.0, 0.0),
        v(1.0, 0.1),
        v(0.4, 0.9),
        v(1.5, 1.0),
        v(-0.6, 1.2),
        v(2.2, -0.4),
    ];
    for (k, p) in x.iter_mut().enumerate() {
        p.x += jitter[2 * k];
        p.y += jitter[2 * k + 1];
    }
    // Vertices 0, 1: barycentres of two triangles; 2: a weighted, non-barycentric row.
    let rows = vec![
        vec![(0, 1.0 / 3.0), (1, 1.0 / 3.0), (2, 1.0 / 3.0)],
        vec![(1, 1.0 / 3.0), (3, 1.0 / 3.0), (2, 1.0 / 3.0)],
        vec![(4, 0.5), (0, 0.25), (2, 0.25)],
    ];
    (x, Interpolation::new(6, &rows).unwrap())
}

fn jitter() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-0.15f64..0.15, 12)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn stencil_chain_rule_matches_energy_differences(j in jitter(), rest in 0.1f64..0.8, dt in 0.0f64..50.0) {
        let (x, interp) = patch(&j);
        let law = MaxwellBar { stiffness: 2.0, rate: 0.004, contractility: 1.0 };
        let bar = Bar::new(law, MaxwellState { rest_length: rest }).unwrap();
        let cases = [
            [PointRef::Vertex(0), PointRef::Vertex(1)],
            [PointRef::Vertex(0), PointRef::Node(5)],
            [PointRef::Node(4), PointRef::Vertex(1)],
            // Shared nodes between the two ends: weights must add up, not overwrite.
            [PointRef::Vertex(2), PointRef::Vertex(0)],
        ];
        for refs in cases {
            let s = interp.stencil(&refs).unwrap();
            let (ga, ha) = node_analytic(&bar, &s, &x, dt);
            let (gf, hf) = node_fd(&bar, &s, &x, dt, 1e-6);
            prop_assert_eq!(ga.len(), 2 * s.nodes().len());
            prop_assert!(worst(&ga, &gf) <= 1e-6, "{refs:?} gradient {:e}", worst(&ga, &gf));
            prop_assert!(worst(&ha, &hf) <= 1e-6, "{refs:?} hessian {:e}", worst(&ha, &hf));
        }
    }

    #[test]
    fn area_cell_through_mixed_stencil(j in jitter(), a0 in 0.1f64..2.0) {
        let (x, interp) = patch(&j);
        // A cell whose corners mix interpolated vertices and independent nodes, as at a
        // curved boundary (Appendix A).
        let refs = [PointRef::Vertex(0), PointRef::Node(5), PointRef::Node(3), PointRef::Vertex(1), PointRef::Vertex(2)];
        let s = interp.stencil(&refs).unwrap();
        let cell = AreaCell::new(200.0, a0, refs.len()).unwrap();
        let (ga, ha) = node_analytic(&cell, &s, &x, 0.0);
        let (gf, hf) = node_fd(&cell, &s, &x, 0.0, 1e-6);
        prop_assert!(worst(&ga, &gf) <= 1e-6, "gradient {:e}", worst(&ga, &gf));
        prop_assert!(worst(&ha, &hf) <= 1e-6, "hessian {:e}", worst(&ha, &hf));
    }

    #[test]
    fn rigid_motions_leave_energy_and_residual_norm_unchanged(
        j in jitter(), angle in -3.1f64..3.1, tx in -5.0f64..5.0, ty in -5.0f64..5.0,
    ) {
        let (x, interp) = patch(&j);
        let rot = nalgebra::Rotation2::new(angle);
        let moved: Vec<_> = x.iter().map(|p| rot * p + v(tx, ty)).collect();
        let law = MaxwellBar { stiffness: 2.0, rate: 0.004, contractility: 1.0 };
        let bar = Bar::new(law, MaxwellState { rest_length: 0.5 }).unwrap();
        let spring = Bar::new(LinearSpring { stiffness: 1.0, rest_length: 0.3 }, ()).unwrap();
        let cell = AreaCell::new(50.0, 0.4, 4).unwrap();
        let bar_s = interp.stencil(&[PointRef::Vertex(0), PointRef::Node(5)]).unwrap();
        let cell_s = interp
            .stencil(&[PointRef::Vertex(0), PointRef::Node(5), PointRef::Vertex(1), PointRef::Vertex(2)])
            .unwrap();
        let checks: [(&dyn Element, &Stencil); 3] = [(&bar, &bar_s), (&spring, &bar_s), (&cell, &cell_s)];
        for (e, s) in checks {
            let (mut p, mut q) = (Vec::new(), Vec::new());
            s.gather(&x, &mut p);
            s.gather(&moved, &mut q);
            let (a, b) = (eval(e, &p, 10.0), eval(e, &q, 10.0));
            let norm = |g: &[f64]| g.iter().map(|v| v * v).sum::<f64>().sqrt();
            prop_assert!((a.energy - b.energy).abs() <= 1e-10 * a.energy.abs().max(1e-12));
            prop_assert!((norm(&a.gradient) - norm(&b.gradient)).abs() <= 1e-9 * norm(&a.gradient).max(1e-12));
            // Translation alone: the gradient must not change at all (up to round-off).
            let shifted: Vec<_> = p.iter().map(|p| p + v(tx, ty)).collect();
            let c = eval(e, &shifted, 10.0);
            prop_assert!(worst(&a.gradient, &c.gradient) <= 1e-8);
            // Equilibrium of the element: its forces sum to zero.
            let (fx, fy) = a.gradient.chunks(2).fold((0.0, 0.0), |(x, y), g| (x + g[0], y + g[1]));
            prop_assert!(fx.abs().max(fy.abs()) <= 1e-10 * norm(&a.gradient).max(1e-12));
        }
    }
}

#[test]
fn stress_free_states_have_zero_residual() {
    let a = v(0.3, -0.2);
    let b = v(1.1, 0.5);
    let law = MaxwellBar {
        stiffness: 2.0,
        rate: 0.004,
        contractility: 1.0,
    };
    let bar = Bar::stress_free(law, (b - a).norm()).unwrap();
    let out = eval(&bar, &[a, b], 0.0);
    assert!(
        out.gradient.iter().all(|g| g.abs() <= 1e-14),
        "{:?}",
        out.gradient
    );
    assert!(out.energy.abs() <= 1e-15);
    let spring = Bar::new(
        LinearSpring {
            stiffness: 3.0,
            rest_length: (b - a).norm(),
        },
        (),
    )
    .unwrap();
    let out = eval(&spring, &[a, b], 1.0);
    assert!(out.gradient.iter().all(|g| g.abs() <= 1e-14));

    let square = [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
    let cell = AreaCell::new(200.0, 1.0, 4).unwrap();
    let out = eval(&cell, &square, 0.0);
    assert!(out.gradient.iter().all(|g| g.abs() <= 1e-13));
    // Stress-free is not tangent-free: the area penalty stiffens normal motions.
    assert!(out.hessian.iter().any(|h| h.abs() > 1.0));

    let drag = Drag::new(5.0, a).unwrap();
    let out = eval(&drag, &[a], 10.0);
    assert!(out.gradient.iter().all(|&g| g == 0.0));
    assert_eq!(out.hessian, vec![0.5, 0.0, 0.0, 0.5]);
}

#[test]
fn area_sign_and_value() {
    // A unit square counter-clockwise has area +1, clockwise −1.
    let ccw = [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
    assert!((polygon_area(&ccw) - 1.0).abs() < 1e-15);
    let cw: Vec<_> = ccw.iter().rev().copied().collect();
    assert!((polygon_area(&cw) + 1.0).abs() < 1e-15);
    let cell = AreaCell::new(10.0, 0.8, 4).unwrap();
    assert!((cell.relative_change(&ccw) - 0.25).abs() < 1e-14);
}

#[test]
fn area_cell_rejects_bad_construction() {
    assert_eq!(
        AreaCell::new(1.0, 1.0, 2).unwrap_err(),
        ElementError::TooFewCorners(2)
    );
    assert_eq!(
        AreaCell::new(1.0, 1.0, 0).unwrap_err(),
        ElementError::TooFewCorners(0)
    );
    for a0 in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                AreaCell::new(1.0, a0, 4),
                Err(ElementError::BadReferenceArea(_))
            ),
            "A0 = {a0}"
        );
    }
    assert!(matches!(
        AreaCell::new(-1.0, 1.0, 4),
        Err(ElementError::InvalidParameter { .. })
    ));
}

#[test]
fn non_finite_points_are_reported_with_their_index() {
    let nan = v(f64::NAN, 0.0);
    let ok = v(1.0, 1.0);
    let law = MaxwellBar {
        stiffness: 2.0,
        rate: 0.004,
        contractility: 1.0,
    };
    let bar = Bar::new(law, MaxwellState { rest_length: 1.0 }).unwrap();
    let cell = AreaCell::new(1.0, 1.0, 3).unwrap();
    let drag = Drag::new(1.0, ok).unwrap();
    let cases: [(&dyn Element, Vec<Vector2<f64>>, usize); 3] = [
        (&bar, vec![ok, nan], 1),
        (&cell, vec![ok, v(0.0, 0.0), v(2.0, f64::INFINITY)], 2),
        (&drag, vec![nan], 0),
    ];
    for (e, pts, at) in cases {
        let mut out = LocalEval::default();
        out.reset(e.n_points());
        for r in [
            e.energy(&pts, 1.0).map(|_| ()),
            e.evaluate(&pts, 1.0, &mut out),
        ] {
            match r {
                Err(ElementError::NonFinite { index, .. }) => assert_eq!(index, at),
                other => panic!("expected NonFinite at {at}, got {other:?}"),
            }
        }
    }
    // Coincident bar ends are an error too, not a NaN direction.
    assert!(matches!(
        bar.energy(&[ok, ok], 1.0),
        Err(ElementError::ZeroLength(_))
    ));
}

#[test]
fn interpolation_rejects_bad_references() {
    let interp = Interpolation::barycentric(4, &[[0, 1, 2], [1, 3, 2]]).unwrap();
    assert_eq!(interp.n_vertices(), 2);
    assert!(matches!(
        interp.stencil(&[PointRef::Vertex(2)]),
        Err(ElementError::BadReference(2))
    ));
    assert!(matches!(
        interp.stencil(&[PointRef::Node(4)]),
        Err(ElementError::BadReference(4))
    ));
    assert!(Interpolation::barycentric(3, &[[0, 1, 3]]).is_err());
    // The stencil's gather agrees with applying N to every node.
    let x = [v(0.0, 0.0), v(3.0, 0.0), v(0.0, 3.0), v(3.0, 3.0)];
    let y = interp.apply(&x);
    let s = interp
        .stencil(&[PointRef::Vertex(1), PointRef::Vertex(0), PointRef::Node(3)])
        .unwrap();
    let mut pts = Vec::new();
    s.gather(&x, &mut pts);
    assert_eq!(s.nodes(), &[0, 1, 2, 3]);
    assert!((pts[0] - y[1]).norm() < 1e-15 && (pts[1] - y[0]).norm() < 1e-15);
    assert!((pts[0] - v(2.0, 2.0)).norm() < 1e-15);
    assert_eq!(pts[2], x[3]);
}
