//! Unit tests of the projected Levenberg–Marquardt ([`super`]).

use super::*;

/// A curve-fitting problem with a known minimum inside the box, and one whose
/// unconstrained minimum lies beyond a bound.
fn exp_fit(a: f64, k: f64) -> impl Fn(&[f64]) -> Vec<f64> + Sync {
    move |u: &[f64]| {
        (0..20)
            .map(|i| {
                let t = i as f64 * 0.2;
                u[0] * (-u[1] * t).exp() - a * (-k * t).exp()
            })
            .collect()
    }
}

fn bounds(lo: [f64; 2], hi: [f64; 2]) -> Bounds {
    Bounds {
        lo: lo.to_vec(),
        hi: hi.to_vec(),
        step: vec![1e-6; 2],
    }
}

#[test]
fn finds_an_interior_minimum() {
    let f = exp_fit(2.0, 0.7);
    let out = minimise(
        &f,
        &bounds([0.0, 0.0], [5.0, 5.0]),
        &[4.0, 3.0],
        LmOptions::default(),
    );
    assert!(
        (out.u[0] - 2.0).abs() < 1e-4 && (out.u[1] - 0.7).abs() < 1e-4,
        "{out:?}"
    );
}

#[test]
fn secant_updates_reach_the_same_minimum_with_fewer_evaluations() {
    let f = exp_fit(2.0, 0.7);
    let b = bounds([0.0, 0.0], [5.0, 5.0]);
    let every = minimise(&f, &b, &[4.0, 3.0], LmOptions::default());
    let secant = minimise(
        &f,
        &b,
        &[4.0, 3.0],
        LmOptions {
            refresh_every: 4,
            max_iterations: 60,
            ..LmOptions::default()
        },
    );
    assert!(
        (secant.u[0] - 2.0).abs() < 1e-4 && (secant.u[1] - 0.7).abs() < 1e-4,
        "{secant:?}"
    );
    assert!(secant.termination.starts_with("converged"), "{secant:?}");
    // The returned Jacobian is a difference one at the end point, not the secant.
    let fresh = jacobian(&f, &b, &secant.u, &secant.residuals);
    assert!((&fresh - &secant.jacobian).norm() <= 1e-12 * fresh.norm());
    assert!(
        secant.evaluations < every.evaluations,
        "{} against {}",
        secant.evaluations,
        every.evaluations
    );
}

#[test]
fn returns_the_lowest_point_it_evaluated_even_off_the_damped_steps() {
    // A smooth bowl with χ² = 1 at its bottom u = 2, and a narrow well of χ² 0 at
    // 1.02, which only the forward difference from the start 1.0 lands in (a
    // remodelling event makes the wound-area χ² jump like this).
    let seen = std::sync::Mutex::new(Vec::new());
    let f = |u: &[f64]| {
        let r = if (u[0] - 1.02).abs() < 1e-3 {
            vec![0.0, 0.0]
        } else {
            vec![u[0] - 2.0, 1.0]
        };
        seen.lock().unwrap().push(chi2(&r));
        r
    };
    let b = Bounds {
        lo: vec![0.0],
        hi: vec![5.0],
        step: vec![0.02],
    };
    let out = minimise(&f, &b, &[1.0], LmOptions::default());
    let lowest = seen
        .lock()
        .unwrap()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    assert_eq!(chi2(&out.residuals), lowest, "{out:?}");
    assert!((out.u[0] - 1.02).abs() < 1e-3, "{out:?}");
}

#[test]
fn stops_on_a_bound_and_keeps_it_exactly() {
    // The decay rate would be −0.3 unconstrained; the box says ≥ 0.
    let f = exp_fit(2.0, -0.3);
    let out = minimise(
        &f,
        &bounds([0.0, 0.0], [5.0, 5.0]),
        &[1.0, 1.0],
        LmOptions::default(),
    );
    assert_eq!(out.u[1], 0.0, "{out:?}");
    assert!(
        out.termination.starts_with("converged"),
        "{}",
        out.termination
    );
}

/// A linear ridge r = A u − y whose unconstrained minimum (3, 1) lies beyond the bound
/// u0 ≤ 1, with nearly parallel columns, at random non-trivial data: the box minimum
/// holds u0 = 1 and moves u1 along the ridge to `u1` = argmin |A₁ u1 − (y − A₀)|.
struct Ridge {
    a: DMatrix<f64>,
    y: Vec<f64>,
    b: Bounds,
    u1: f64,
}

impl Ridge {
    fn new(seed: u64) -> Ridge {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let a = DMatrix::from_fn(12, 2, |i, j| {
            let t = i as f64 / 11.0;
            1.0 + t + if j == 1 { 0.2 * (t - 0.5).powi(2) } else { 0.0 }
        });
        let y: Vec<f64> = (&a * DVector::from_vec(vec![3.0, 1.0]))
            .iter()
            .map(|v| v + 0.01 * rng.gen_range(-1.0..1.0))
            .collect();
        let a1 = a.column(1);
        let rest = DVector::from_column_slice(&y) - a.column(0);
        let u1 = a1.dot(&rest) / a1.dot(&a1);
        let b = Bounds {
            lo: vec![-5.0, -5.0],
            hi: vec![1.0, 5.0],
            step: vec![1e-6; 2],
        };
        Ridge { a, y, b, u1 }
    }

    fn residuals(&self, u: &[f64]) -> Vec<f64> {
        (&self.a * DVector::from_row_slice(u))
            .iter()
            .zip(&self.y)
            .map(|(p, o)| p - o)
            .collect()
    }
}

#[test]
fn a_bound_aware_step_lands_on_the_box_minimum_of_a_linear_ridge() {
    for seed in 0..5 {
        let ridge = Ridge::new(seed);
        let u = [0.0, 0.0];
        let r = ridge.residuals(&u);
        let aware = bounded_step(&ridge.a, &r, &u, &ridge.b, &[0, 1], 1e-12).unwrap();
        assert!((aware[0] - 1.0).abs() < 1e-9, "{aware:?}");
        assert!(
            (aware[1] - ridge.u1).abs() < 1e-6,
            "{aware:?} against u1 {}",
            ridge.u1
        );
        // The clamped step keeps u1 near its unconstrained 1, far from the ridge's
        // bottom at the bound.
        let mut clamped = damped_step(&ridge.a, &r, &[0, 1], 1e-12).unwrap();
        ridge.b.clamp(&mut clamped);
        let (c, a) = (
            chi2(&ridge.residuals(&clamped)),
            chi2(&ridge.residuals(&aware)),
        );
        assert!(
            c > a + 1.0,
            "clamped {clamped:?} χ² {c} against {aware:?} χ² {a}"
        );
    }
}

#[test]
fn bound_aware_runs_reach_the_box_minimum_in_fewer_evaluations() {
    let ridge = Ridge::new(7);
    let f = |u: &[f64]| ridge.residuals(u);
    let opts = LmOptions {
        max_iterations: 100,
        ..LmOptions::default()
    };
    let clamped = minimise(&f, &ridge.b, &[0.0, 0.0], opts);
    let aware = minimise(
        &f,
        &ridge.b,
        &[0.0, 0.0],
        LmOptions {
            bound_aware: true,
            ..opts
        },
    );
    assert!(
        aware.u[0] == 1.0 && (aware.u[1] - ridge.u1).abs() < 1e-4,
        "{aware:?} against u1 {}",
        ridge.u1
    );
    assert!(
        aware.evaluations < clamped.evaluations,
        "bound-aware {} evaluations ({:?}), clamped {} ({:?}, {})",
        aware.evaluations,
        aware.u,
        clamped.evaluations,
        clamped.u,
        clamped.termination
    );
}

#[test]
fn halton_points_fill_the_box() {
    let b = bounds([-1.0, 10.0], [1.0, 20.0]);
    let p = halton_points(&b, 16);
    assert!(p
        .iter()
        .all(|x| x[0] > -1.0 && x[0] < 1.0 && x[1] > 10.0 && x[1] < 20.0));
    // Every quarter of the first axis gets 4 of 16 points.
    for q in 0..4 {
        let lo = -1.0 + 0.5 * q as f64;
        assert_eq!(
            p.iter().filter(|x| x[0] >= lo && x[0] < lo + 0.5).count(),
            4
        );
    }
}

/// A residual strongly curved in u over the scale's 2 % step, like the measured series'
/// in ln ε_w (χ² +140 / +230 at ∓2 %, docs/DATA_LOOP.md session 15): frame i moves as
/// e^{k_i u} with k_i from 15 to 157.5, so one standard error of u is ≈ 0.3 %; the
/// residual at the optimum is a fixed pseudo-noise. Its minimum, by a fine scan refined
/// by golden sections (the problem is one-dimensional and smooth).
fn curved() -> (impl Fn(&[f64]) -> Vec<f64> + Sync, f64) {
    let k: Vec<f64> = (0..20).map(|i| 15.0 + 7.5 * i as f64).collect();
    let noise: Vec<f64> = (0..20).map(|i| (1.7 * i as f64 + 0.3).sin()).collect();
    let f = move |u: &[f64]| -> Vec<f64> {
        k.iter()
            .zip(&noise)
            .map(|(k, e)| (k * u[0]).exp_m1() + e)
            .collect()
    };
    let c2 = |u: f64| chi2(&f(&[u]));
    let (mut a, mut z) = (-0.1, 0.1);
    for _ in 0..200 {
        let (m1, m2) = (a + 0.382 * (z - a), a + 0.618 * (z - a));
        if c2(m1) < c2(m2) {
            z = m2;
        } else {
            a = m1;
        }
    }
    (f, 0.5 * (a + z))
}

/// The bounds of [`curved`]'s one parameter, with the scale's 2 % step.
fn curved_bounds() -> Bounds {
    Bounds {
        lo: vec![-1.0],
        hi: vec![1.0],
        step: vec![0.02],
    }
}

#[test]
fn resolution_steps_reach_the_minimum_where_the_scale_step_stalls() {
    let (f, u_min) = curved();
    let (b, at_min) = (curved_bounds(), chi2(&f(&[u_min])));
    let run = |resolution| {
        minimise(
            &f,
            &b,
            &[0.02],
            LmOptions {
                resolution,
                ..LmOptions::default()
            },
        )
    };
    let (fixed, resolved) = (run(None), run(Some(1.0)));
    let (cf, cr) = (chi2(&fixed.residuals), chi2(&resolved.residuals));
    // The scale's step creeps along its biased gradient and ends its 20 steps at 11.58
    // (the minimum 9.96); the resolved steps reach the minimum within the fit's
    // tolerances (χ² 1e-3, step 1e-4) in 5 steps.
    assert!(
        cf > at_min + 1.0,
        "the scale's step reached {cf} (minimum {at_min})"
    );
    assert!(
        cr <= at_min + 1e-3,
        "resolved steps ended at {cr} (minimum {at_min})"
    );
    assert!((resolved.u[0] - u_min).abs() < 1e-4, "{resolved:?}");
}

#[test]
fn a_run_continued_from_its_resolved_steps_reaches_the_same_minimum_with_fewer_evaluations() {
    let (f, u_min) = curved();
    let (b, at_min) = (curved_bounds(), chi2(&f(&[u_min])));
    let resolved = LmOptions {
        resolution: Some(1.0),
        ..LmOptions::default()
    };
    let first = minimise(&f, &b, &[0.02], resolved);
    // The resolved step here is ≈ 0.3 % of the scale's 2 %: the run reports it.
    assert!(first.steps[0] < 0.25 * b.step[0], "steps {:?}", first.steps);
    let central = LmOptions {
        central: true,
        ..resolved
    };
    let fresh = minimise(&f, &b, &first.u, central);
    let reused = minimise_from_steps(&f, &b, &first.u, &first.steps, central);
    for run in [&fresh, &reused] {
        let c = chi2(&run.residuals);
        assert!(c <= at_min + 1e-3, "ended at {c} (minimum {at_min})");
    }
    // From the scale's step the column is measured three times (0.02, then twice at
    // the resolved step); from the reused steps once.
    assert!(
        reused.evaluations < fresh.evaluations,
        "reused {} against fresh {}",
        reused.evaluations,
        fresh.evaluations
    );
}

#[test]
fn secant_updates_between_resolved_jacobians_reach_the_curved_minimum() {
    let (f, u_min) = curved();
    let (b, at_min) = (curved_bounds(), chi2(&f(&[u_min])));
    let run = |every| {
        minimise(
            &f,
            &b,
            &[0.02],
            LmOptions {
                resolution: Some(1.0),
                refresh_every: every,
                ..LmOptions::default()
            },
        )
    };
    let (every, secant) = (run(1), run(3));
    for r in [&every, &secant] {
        let c = chi2(&r.residuals);
        assert!(c <= at_min + 1e-3, "ended at {c} (minimum {at_min}): {r:?}");
        assert!((r.u[0] - u_min).abs() < 1e-4, "{r:?}");
    }
    eprintln!(
        "evaluations: refresh every step {}, every third {}",
        every.evaluations, secant.evaluations
    );
}
