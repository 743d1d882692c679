//! The gradient-only path of the elements (`Element::gradient`, what a residual
//! evaluation calls): at random non-trivial states it gives `evaluate`'s energy and
//! gradient bit for bit (so a solve's iterates do not depend on which of the two computed
//! a residual), `Element::energy` gives that energy bit for bit too (a line search may
//! judge a trial point on it alone), its gradient matches central differences of the
//! energy, it needs no Hessian buffer, and a buffer of the wrong size is refused.

use epimech_elements::materials::{MaxwellBar, MaxwellState};
use epimech_elements::{
    AreaCell, Bar, CurveShape, Drag, Element, ElementError, LineTension, LocalEval, PerimeterCell,
    Span, Vector2,
};
use proptest::prelude::*;

mod common;
use common::{polygon, worst};

fn full<E: Element>(e: &E, pts: &[Vector2<f64>], dt: f64) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(e.n_points());
    e.evaluate(pts, dt, &mut out).unwrap();
    out
}

/// The gradient-only call into a buffer from `reset_gradient`, after it held a larger
/// element's evaluation (a reused scratch buffer, as in the assembler).
fn gradient_only<E: Element>(e: &E, pts: &[Vector2<f64>], dt: f64) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(e.n_points() + 3);
    out.gradient.fill(7.0);
    out.reset_gradient(e.n_points());
    e.gradient(pts, dt, &mut out).unwrap();
    out
}

/// Central differences of the energy over every local coordinate.
fn fd_gradient<E: Element>(e: &E, pts: &[Vector2<f64>], dt: f64, h: f64) -> Vec<f64> {
    (0..2 * pts.len())
        .map(|j| {
            let (mut p, mut q) = (pts.to_vec(), pts.to_vec());
            p[j / 2][j % 2] += h;
            q[j / 2][j % 2] -= h;
            (e.energy(&p, dt).unwrap() - e.energy(&q, dt).unwrap()) / (2.0 * h)
        })
        .collect()
}

/// The gradient-only path against the full call and against differences.
fn check<E: Element>(e: &E, pts: &[Vector2<f64>], dt: f64) -> Result<(), TestCaseError> {
    let a = full(e, pts, dt);
    let g = gradient_only(e, pts, dt);
    prop_assert_eq!(a.energy.to_bits(), g.energy.to_bits());
    // The energy-only call too: a line search may judge a trial point on it.
    let w = e.energy(pts, dt).unwrap();
    prop_assert_eq!(
        a.energy.to_bits(),
        w.to_bits(),
        "energy {} against {}",
        w,
        a.energy
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    prop_assert_eq!(bits(&a.gradient), bits(&g.gradient));
    let fd = fd_gradient(e, pts, dt, 1e-6);
    prop_assert!(
        worst(&g.gradient, &fd) <= 1e-6,
        "{:e}",
        worst(&g.gradient, &fd)
    );
    // A non-trivial state: the gradient is not zero.
    prop_assert!(g.gradient.iter().any(|&x| x.abs() > 1e-8));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_gradient_path_is_the_full_calls_gradient(
        n in 3usize..9,
        j in prop::collection::vec(-0.2f64..0.2, 18),
        coefficient in 0.05f64..3.0,
        rest in 0.2f64..1.5,
        dt in 0.0f64..20.0,
    ) {
        let pts = polygon(n, &j);
        check(&AreaCell::new(coefficient, 2.5, n).unwrap(), &pts, dt)?;
        check(&PerimeterCell::new(coefficient, n).unwrap(), &pts, dt)?;
        check(&LineTension::new(coefficient - 1.5).unwrap(), &pts[..2], dt)?;
        let law = MaxwellBar { stiffness: coefficient, rate: 0.004, contractility: 0.3 };
        check(&Bar::new(law, MaxwellState { rest_length: rest }).unwrap(), &pts[..2], dt)?;
        // Curved free-side bars and a cell whose last corners are a free side's arc.
        for shape in [CurveShape::Parabola(Span::First), CurveShape::Parabola(Span::Second), CurveShape::Mean] {
            // A side of k vertices, from a polygon of at least that many.
            let k = shape.n_points();
            if k <= n {
                let bar = Bar::curved(law, MaxwellState { rest_length: rest }, shape).unwrap();
                check(&bar, &pts[..k], dt)?;
            }
        }
        let arc = AreaCell::new(coefficient, 2.5, n).unwrap().with_arc_side(1, n - 2).unwrap();
        check(&arc, &pts, dt)?;
        // An element without an override goes through the default, the full call.
        check(&Drag::new(coefficient, pts[2]).unwrap(), &pts[..1], dt.max(0.1))?;
    }
}

#[test]
fn a_gradient_buffer_of_the_wrong_size_is_refused() {
    let pts = polygon(5, &[0.05; 10]);
    let cell = PerimeterCell::new(1.0, 5).unwrap();
    let mut out = LocalEval::default();
    out.reset_gradient(4);
    assert_eq!(
        cell.gradient(&pts, 0.0, &mut out),
        Err(ElementError::BufferSize {
            expected: 5,
            found: 4
        })
    );
    // The full call needs the Hessian that `reset_gradient` leaves out.
    out.reset_gradient(5);
    assert!(matches!(
        cell.evaluate(&pts, 0.0, &mut out),
        Err(ElementError::BufferSize { .. })
    ));
    assert!(cell.gradient(&pts, 0.0, &mut out).is_ok());
}
