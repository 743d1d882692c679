//! The paper's step force (StepTension): derivatives by central differences on both sides
//! of the series/closed-form switch, agreement with the wrapped laws at Δt = 0, and the
//! property it exists for: the homeostatic state ε = ε_c carries the homeostatic tension
//! at every step length.

use epimech_materials::{Material, MaxwellBar, MaxwellLine, MaxwellState, StepTension};
use proptest::prelude::*;

fn bar(k: f64, g: f64, ec: f64) -> MaxwellBar {
    MaxwellBar {
        stiffness: k,
        rate: g,
        contractility: ec,
    }
}

fn line(k: f64, g: f64, ec: f64, l0: f64) -> MaxwellLine {
    MaxwellLine {
        law: bar(k, g, ec),
        reference_length: l0,
    }
}

fn rel_err(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(scale)
}

/// Worst relative error of force against the energy's and stiffness against the force's
/// central differences.
fn fd_errors<M: Material<State = MaxwellState>>(
    m: &M,
    rest: f64,
    l: f64,
    dt: f64,
    scale: f64,
) -> (f64, f64) {
    let s = MaxwellState { rest_length: rest };
    let h = 1e-5 * l;
    let r = m.response(&s, l, dt).unwrap();
    let p = m.response(&s, l + h, dt).unwrap();
    let q = m.response(&s, l - h, dt).unwrap();
    (
        rel_err(r.force, (p.energy - q.energy) / (2.0 * h), 1e-3 * scale),
        rel_err(
            r.stiffness,
            (p.force - q.force) / (2.0 * h),
            1e-3 * scale / l,
        ),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn derivatives_match_central_differences(
        k in 0.05f64..10.0,
        g in 1e-4f64..0.1,
        ec in -0.9f64..2.1,
        l0 in 0.1f64..2.0,
        rest in 0.1f64..3.0,
        l in 0.1f64..3.0,
        dt in 0.0f64..200.0,
    ) {
        let (fe, se) = fd_errors(&StepTension(bar(k, g, ec)), rest, l, dt, k / (rest * rest));
        prop_assert!(fe <= 1e-6 && se <= 1e-6, "per bar: force {fe:e}, stiffness {se:e}");
        let (fe, se) = fd_errors(&StepTension(line(k, g, ec, l0)), rest, l, dt, k / l0);
        prop_assert!(fe <= 1e-6 && se <= 1e-6, "per length: force {fe:e}, stiffness {se:e}");
    }

    #[test]
    fn equals_the_wrapped_law_at_dt_zero(
        k in 0.05f64..10.0, ec in -0.9f64..2.1, l0 in 0.1f64..2.0,
        rest in 0.1f64..3.0, l in 0.1f64..3.0,
    ) {
        let s = MaxwellState { rest_length: rest };
        let pairs = [
            (bar(k, 0.01, ec).response(&s, l, 0.0).unwrap(), StepTension(bar(k, 0.01, ec)).response(&s, l, 0.0).unwrap()),
            (line(k, 0.01, ec, l0).response(&s, l, 0.0).unwrap(), StepTension(line(k, 0.01, ec, l0)).response(&s, l, 0.0).unwrap()),
        ];
        for (a, b) in pairs {
            let scale = a.energy.abs().max(1.0);
            prop_assert!((a.energy - b.energy).abs() <= 1e-12 * scale, "{a:?} {b:?}");
            prop_assert!((a.force - b.force).abs() <= 1e-12 * a.force.abs().max(1.0));
            prop_assert!((a.stiffness - b.stiffness).abs() <= 1e-12 * a.stiffness.abs().max(1.0));
        }
    }
}

#[test]
fn the_energy_is_continuous_where_the_series_hands_over() {
    // u = γΔt l / L_n crosses 0.1 between these two step lengths.
    let (rest, l) = (0.5, 1.0);
    let g = 0.01;
    let dt_switch = 0.1 * rest / (g * l);
    let s = MaxwellState { rest_length: rest };
    let energies = |dt: f64| {
        [
            StepTension(bar(2.0, g, 1.0))
                .response(&s, l, dt)
                .unwrap()
                .energy,
            StepTension(line(2.0, g, 1.0, 0.3))
                .response(&s, l, dt)
                .unwrap()
                .energy,
        ]
    };
    let (lo, hi) = (
        energies(dt_switch * (1.0 - 1e-13)),
        energies(dt_switch * (1.0 + 1e-13)),
    );
    for (below, above) in lo.into_iter().zip(hi) {
        let jump = (below - above).abs() / below.abs();
        assert!(jump < 1e-12, "energy jumps by {jump:e} at the switch");
    }
}

#[test]
fn the_homeostatic_state_carries_the_homeostatic_tension_at_every_step() {
    let (ec, rest) = (1.0, 0.4);
    let l = (1.0 + ec) * rest;
    for dt in [0.0, 1.0, 10.0, 100.0, 1000.0] {
        let s = MaxwellState { rest_length: rest };
        for (name, paper, energy_of_update, homeostatic) in [
            (
                "per bar",
                StepTension(bar(2.0, 0.004, ec))
                    .response(&s, l, dt)
                    .unwrap()
                    .force,
                bar(2.0, 0.004, ec).response(&s, l, dt).unwrap().force,
                bar(2.0, 0.004, ec).homeostatic_force(l).unwrap(),
            ),
            (
                "per length",
                StepTension(line(2.0, 0.004, ec, 0.3))
                    .response(&s, l, dt)
                    .unwrap()
                    .force,
                line(2.0, 0.004, ec, 0.3).response(&s, l, dt).unwrap().force,
                line(2.0, 0.004, ec, 0.3).homeostatic_force(l).unwrap(),
            ),
        ] {
            println!("{name}, Δt = {dt}: step tension {paper:.6}, energy of the update {energy_of_update:.6}, homeostatic {homeostatic:.6}");
            assert!((paper - homeostatic).abs() <= 1e-12 * homeostatic);
            if dt >= 10.0 {
                // The other reading is off by a term of order γΔt: the reason for this law.
                assert!((energy_of_update - homeostatic).abs() > 1e-3 * homeostatic);
            }
        }
    }
}
