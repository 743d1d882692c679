//! The curved bar of a free cell side (issue 18 item 1, docs/MODEL.md §2d session 11): its
//! tangent against finite differences at random curved states, its length against the arc
//! it stands for (fourth order in the bar where the chord is second), and its invariances.

use epimech_core::elements::{Bar, CurveShape, Element, ElementError, Span, Vector2};
use epimech_core::fdcheck::check_element;
use epimech_core::materials::{Material, MaxwellBar, MaxwellLine, MaxwellState};
use proptest::prelude::*;

const SHAPES: [CurveShape; 4] = [
    CurveShape::Chord,
    CurveShape::Parabola(Span::First),
    CurveShape::Parabola(Span::Second),
    CurveShape::Mean,
];

fn law() -> MaxwellLine {
    MaxwellLine {
        law: MaxwellBar {
            stiffness: 2.0,
            rate: 0.004,
            contractility: 1.0,
        },
        reference_length: 0.3,
    }
}

fn bar(shape: CurveShape, rest_length: f64) -> Bar<MaxwellLine> {
    Bar::curved(law(), MaxwellState { rest_length }, shape).unwrap()
}

/// `n` points along an arc of curvature `kappa` with spacing `h`, then moved by `noise`.
fn chain(n: usize, h: f64, kappa: f64, noise: &[f64]) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|i| {
            let s = (i as f64 - 0.5 * (n as f64 - 1.0)) * h;
            let p = if kappa.abs() < 1e-12 {
                Vector2::new(s, 0.0)
            } else {
                let phi = s * kappa;
                Vector2::new(phi.sin() / kappa, (1.0 - phi.cos()) / kappa)
            };
            p + Vector2::new(noise[2 * i], noise[2 * i + 1])
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn tangents_match_differences_at_random_curved_states(
        noise in prop::collection::vec(-0.08f64..0.08, 8),
        h in 0.2f64..1.0,
        kappa in -1.5f64..1.5,
        rest in 0.1f64..0.6,
        dt in 0.0f64..50.0,
    ) {
        for shape in SHAPES {
            let pts = chain(shape.n_points(), h, kappa, &noise);
            let report = check_element(&bar(shape, rest), &pts, dt, 1e-6).unwrap();
            prop_assert!(report.worst() < 1e-6, "{shape:?}: {report}");
        }
    }

    #[test]
    fn rigid_motions_leave_the_length_unchanged(
        noise in prop::collection::vec(-0.08f64..0.08, 8),
        angle in 0.0f64..6.3,
        shift in prop::collection::vec(-5.0f64..5.0, 2),
    ) {
        let (c, s) = (angle.cos(), angle.sin());
        for shape in SHAPES {
            let pts = chain(shape.n_points(), 0.5, 0.8, &noise);
            let moved: Vec<_> = pts
                .iter()
                .map(|p| Vector2::new(c * p.x - s * p.y + shift[0], s * p.x + c * p.y + shift[1]))
                .collect();
            let b = bar(shape, 0.3);
            let (l0, l1) = (b.length(&pts).unwrap().0, b.length(&moved).unwrap().0);
            prop_assert!((l0 - l1).abs() < 1e-12 * l0, "{shape:?}: {l0} against {l1}");
        }
    }
}

/// Worst relative error, over the shapes that read a curve, of a bar of arc length h on a
/// circle of curvature 1, and the chord's.
fn arc_errors(h: f64) -> (f64, f64) {
    let b = |shape| bar(shape, 0.3);
    let chord = (b(CurveShape::Chord)
        .length(&chain(2, h, 1.0, &[0.0; 4]))
        .unwrap()
        .0
        - h)
        / h;
    let curve = SHAPES[1..]
        .iter()
        .map(|&shape| {
            let pts = chain(shape.n_points(), h, 1.0, &[0.0; 8]);
            ((b(shape).length(&pts).unwrap().0 - h) / h).abs()
        })
        .fold(0.0, f64::max);
    (chord.abs(), curve)
}

#[test]
fn the_curve_reads_an_arc_to_fourth_order_where_the_chord_reads_it_to_second() {
    let (chord_1, curve_1) = arc_errors(0.4);
    let (chord_2, curve_2) = arc_errors(0.2);
    println!(
        "h 0.4 → 0.2: chord {chord_1:.3e} → {chord_2:.3e}, parabola {curve_1:.3e} → {curve_2:.3e}"
    );
    // Halving the bar divides a second-order error by 4 and a fourth-order one by 16.
    assert!((3.5..4.5).contains(&(chord_1 / chord_2)), "chord");
    assert!(curve_1 / curve_2 > 12.0, "parabola: {}", curve_1 / curve_2);
    assert!(curve_1 < 0.1 * chord_1);
}

#[test]
fn on_a_straight_side_every_shape_is_the_chord() {
    for shape in SHAPES {
        let pts = chain(shape.n_points(), 0.7, 0.0, &[0.0; 8]);
        let l = bar(shape, 0.3).length(&pts).unwrap().0;
        assert!((l - 0.7).abs() < 1e-14, "{shape:?}: {l}");
    }
}

#[test]
fn the_length_and_its_derivatives_agree_with_differences_for_every_shape() {
    // What the mapping after a topology change reads (the length's gradient), beside the
    // element's own tangent above.
    let noise = [0.03, -0.02, 0.01, 0.04, -0.05, 0.02, 0.0, -0.01];
    let h = 1e-6;
    for shape in SHAPES {
        let mut pts = chain(shape.n_points(), 0.6, 0.9, &noise);
        let b = bar(shape, 0.3);
        let (_, grad, hess) = b.length(&pts).unwrap();
        let m = grad.len();
        for j in 0..m {
            let orig = pts[j / 2][j % 2];
            pts[j / 2][j % 2] = orig + h;
            let (lp, gp, _) = b.length(&pts).unwrap();
            pts[j / 2][j % 2] = orig - h;
            let (lm, gm, _) = b.length(&pts).unwrap();
            pts[j / 2][j % 2] = orig;
            assert!(
                ((lp - lm) / (2.0 * h) - grad[j]).abs() < 1e-8,
                "{shape:?} gradient {j}"
            );
            for i in 0..m {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                assert!(
                    (fd - hess[i * m + j]).abs() < 1e-6,
                    "{shape:?} Hessian ({i}, {j})"
                );
            }
        }
    }
}

#[test]
fn commit_advances_the_rest_length_with_the_curved_length() {
    let pts = chain(3, 0.5, 1.2, &[0.0; 6]);
    let mut b = bar(CurveShape::Parabola(Span::First), 0.3);
    let l = b.length(&pts).unwrap().0;
    let expected = law().advance(&b.state, l, 20.0).unwrap();
    b.commit(&pts, 20.0).unwrap();
    assert_eq!(b.state, expected);
}

#[test]
fn wrong_points_are_errors_not_panics() {
    let b = bar(CurveShape::Mean, 0.3);
    let three = chain(3, 0.5, 0.5, &[0.0; 6]);
    assert!(matches!(
        b.energy(&three, 0.0),
        Err(ElementError::PointCount {
            expected: 4,
            found: 3
        })
    ));
    let same = [Vector2::new(1.0, 1.0); 3];
    let p = bar(CurveShape::Parabola(Span::Second), 0.3);
    assert!(matches!(
        p.energy(&same, 0.0),
        Err(ElementError::ZeroLength(_))
    ));
}

/// A disc's cell whose whole boundary is one free side of n bars: its area to the curve
/// against πR², against the polygon's.
fn disc_errors(n: usize) -> (f64, f64) {
    use epimech_core::elements::{polygon_area, AreaCell};
    let pts: Vec<Vector2<f64>> = (0..=n)
        .map(|k| {
            let phi = std::f64::consts::TAU * k as f64 / n as f64;
            Vector2::new(phi.cos(), phi.sin())
        })
        .collect();
    // The side runs once round, from the first corner back to a copy of it.
    let cell = AreaCell::new(1.0, 1.0, n + 1)
        .unwrap()
        .with_arc_side(0, n)
        .unwrap();
    let exact = std::f64::consts::PI;
    let curve = (cell.area(&pts) - exact).abs() / exact;
    let polygon = (polygon_area(&pts) - exact).abs() / exact;
    (curve, polygon)
}

#[test]
fn a_cells_area_to_its_arc_is_fourth_order_where_the_polygons_is_second() {
    let (c12, p12) = disc_errors(12);
    let (c24, p24) = disc_errors(24);
    println!("12 → 24 bars: polygon {p12:.3e} → {p24:.3e}, curve {c12:.3e} → {c24:.3e}");
    assert!((3.5..4.5).contains(&(p12 / p24)));
    assert!(c12 / c24 > 12.0, "{}", c12 / c24);
    assert!(c12 < 0.1 * p12);
}
