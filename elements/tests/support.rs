//! The far-field support: derivatives against central differences at random states and
//! steps, the anchor's relaxation against the exact solution of ȧ = γ (p − a) under Δt
//! refinement, equilibrium of the load at attachment, and refusals.

use epimech_elements::{Element, ElementError, LocalEval, MaxwellSupport, SupportBranch, Vector2};
use proptest::prelude::*;

fn eval(e: &MaxwellSupport, p: Vector2<f64>, dt: f64) -> LocalEval {
    let mut out = LocalEval::default();
    out.reset(1);
    e.evaluate(&[p], dt, &mut out).unwrap();
    out
}

fn support(
    k: [f64; 2],
    rate: [f64; 2],
    anchors: [Vector2<f64>; 2],
    f: Vector2<f64>,
) -> MaxwellSupport {
    let branches = (0..2)
        .map(|b| SupportBranch {
            stiffness: k[b],
            rate: rate[b],
            anchor: anchors[b],
        })
        .collect();
    MaxwellSupport::new(branches, f).unwrap()
}

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn derivatives_match_differences(
        c in prop::collection::vec(-1.0f64..1.0, 8),
        k in prop::collection::vec(0.01f64..5.0, 2),
        rate in prop::collection::vec(0.0f64..0.05, 2),
        dt in 0.0f64..50.0,
    ) {
        let e = support([k[0], k[1]], [rate[0], rate[1]], [v(c[0], c[1]), v(c[2], c[3])], v(c[4], c[5]));
        let p = v(c[6], c[7]);
        let a = eval(&e, p, dt);
        prop_assert!((a.energy - e.energy(&[p], dt).unwrap()).abs() < 1e-14);
        let h = 1e-6;
        for j in 0..2 {
            let (mut pp, mut pm) = (p, p);
            pp[j] += h;
            pm[j] -= h;
            let g = (e.energy(&[pp], dt).unwrap() - e.energy(&[pm], dt).unwrap()) / (2.0 * h);
            prop_assert!((g - a.gradient[j]).abs() <= 1e-6 * a.gradient[j].abs().max(1.0));
            let (gp, gm) = (eval(&e, pp, dt).gradient, eval(&e, pm, dt).gradient);
            for i in 0..2 {
                let hij = (gp[i] - gm[i]) / (2.0 * h);
                prop_assert!((hij - a.hessian[2 * i + j]).abs() <= 1e-6 * a.hessian[0].abs().max(1.0));
            }
        }
    }
}

#[test]
fn the_load_balances_the_support_where_it_was_attached() {
    let p = v(0.3, -1.2);
    let f = v(0.7, 0.25);
    let e = support([2.0, 0.5], [0.01, 0.0], [p, p], f);
    let r = eval(&e, p, 10.0);
    // The load stands for the traction the clamp carried: W's gradient at p is −f.
    assert!((r.gradient[0] + f.x).abs() < 1e-15 && (r.gradient[1] + f.y).abs() < 1e-15);
}

#[test]
fn the_anchor_relaxes_at_the_dashpot_rate_and_converges_under_dt() {
    // Point held at p: the spring's stretch decays as e^{−γt}; backward Euler converges to
    // it at first order, so halving Δt halves the error.
    let (p, a0, rate, t_end) = (v(1.0, 0.0), v(0.0, 0.5), 0.01f64, 200.0f64);
    let exact = p + (a0 - p) * (-rate * t_end).exp();
    let error = |dt: f64| {
        let mut e = support([1.0, 1.0], [rate, 0.0], [a0, a0], v(0.0, 0.0));
        let n = (t_end / dt).round() as usize;
        for _ in 0..n {
            e.commit(&[p], dt).unwrap();
        }
        // The plain spring (γ = 0) never moves.
        assert_eq!(e.branches[1].anchor, a0);
        (e.branches[0].anchor - exact).norm()
    };
    let (e1, e2, e3) = (error(20.0), error(10.0), error(5.0));
    assert!(e1 > e2 && e2 > e3, "{e1} {e2} {e3}");
    for (coarse, fine) in [(e1, e2), (e2, e3)] {
        let order = (coarse / fine).log2();
        assert!((0.8..1.2).contains(&order), "order {order}");
    }
    assert!(e3 < 1e-2 * (a0 - p).norm());
}

#[test]
fn bad_parameters_are_refused_with_their_name() {
    let ok = v(0.0, 0.0);
    let bad = [
        (f64::NAN, 0.0, ok, ok, "support stiffness"),
        (-1.0, 0.0, ok, ok, "support stiffness"),
        (1.0, -0.1, ok, ok, "support rate"),
        (1.0, f64::INFINITY, ok, ok, "support rate"),
        (1.0, 0.0, v(f64::NAN, 0.0), ok, "support anchor"),
        (1.0, 0.0, ok, v(0.0, f64::INFINITY), "support load"),
    ];
    for (stiffness, rate, anchor, load, field) in bad {
        let b = vec![SupportBranch {
            stiffness,
            rate,
            anchor,
        }];
        match MaxwellSupport::new(b, load) {
            Err(ElementError::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}
