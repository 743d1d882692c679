//! The convexified tangent of the core's Newton (`NewtonOptions::convexify`, issue 25,
//! docs/MODEL.md §10) on the tyssue sheets of the vertex-model example: it relaxes all
//! three from the files' state to max |∇E| < 1e-8 over every component (held ones
//! included) at the minima of the issue, takes convexified directions where K is
//! indefinite and ends on plain Cholesky steps of K; a system with no convexified
//! tangent takes the same iterates as without the option; the element bound's re-solve
//! from the last factor (linsolve/resolve.rs) takes the iterates of factorising, to
//! round-off, with fewer factorisations; and the wound model's config key
//! `solver.convexify` reaches the option; with the exact per-element projection in place
//! of the closed forms the sheet relaxes to the same minimum.

#[path = "common/hiding.rs"]
mod hiding;
#[path = "../examples/vertex_model/sheet.rs"]
mod sheet;

use epimech::config::{Config, ConfigError};
use epimech_core::assembly::Assembler;
use epimech_core::element_system::ElementSystem;
use epimech_core::linsolve::{Factorization, LinearSolve, LinearSolver, TallyingSolver};
use epimech_core::newton::{solve, NewtonOptions, NewtonReport};
use hiding::{Hide, Hiding};
use sheet::{Parameters, Sheet, VertexModel};
use std::path::Path;

fn sheet(cells: usize) -> Sheet {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/data/tyssue/sheet_{cells}"));
    Sheet::read(&dir).unwrap()
}

fn options(convexify: bool) -> NewtonOptions {
    NewtonOptions {
        rel_tol: 0.0,
        abs_tol: 1e-9,
        max_iterations: 200,
        line_search_steps: 40,
        convexify,
        ..NewtonOptions::default()
    }
}

/// Relaxes a sheet; with `hide`, with its convexified tangent hidden. The report and the max |∇E| over
/// all components at the end.
fn relax(s: &Sheet, options: &NewtonOptions, hide: bool) -> (NewtonReport, f64) {
    relax_with(s, options, hide, &mut LinearSolver::new())
}

fn relax_with(
    s: &Sheet,
    options: &NewtonOptions,
    hide: bool,
    linear: &mut dyn LinearSolve,
) -> (NewtonReport, f64) {
    let p = Parameters::from_sheet(s, "S").unwrap();
    let model = VertexModel::new(s, &p).unwrap();
    let sets = model.sets();
    let mut asm = Assembler::new(s.rigid_body_dofs().unwrap(), &sets).unwrap();
    let mut sys = ElementSystem::new(&mut asm, &sets, s.vertices.clone(), 0.0);
    let mut u = sys.unknowns();
    let result = if hide {
        solve(
            &mut Hiding(&mut sys, Hide::ConvexTangent),
            &mut u,
            options,
            linear,
        )
    } else {
        solve(&mut sys, &mut u, options, linear)
    };
    let report = result.unwrap_or_else(|e| panic!("{e}"));
    sys.assembler.dofs().scatter(&u, &mut sys.positions);
    let gradient = model.full_gradient_norm(&sys.positions).unwrap();
    (report, gradient)
}

/// Iterations that follow a convexified one and whose first attempt was accepted (one
/// factorisation and one evaluation: a re-solve from the last factor counts no
/// factorisation, but its failed attempt an evaluation): each must be a plain Cholesky step
/// of K, since the damping of the element bound is not carried out of a convexified
/// iteration. Returns their number.
fn undamped_after_convexified(cells: usize, report: &NewtonReport) -> usize {
    let mut count = 0;
    for (k, w) in report.history.windows(2).enumerate() {
        let first_try = w[1].factorizations == 1 && w[1].evaluations == 1;
        if w[0].convexified && !w[1].convexified && first_try {
            assert_eq!(
                (w[1].factorization, w[1].shift),
                (Factorization::Cholesky, 0.0),
                "{cells} cells, iteration {}: damped after a convexified iteration",
                k + 2
            );
            count += 1;
        }
    }
    count
}

#[test]
fn the_convexified_newton_relaxes_all_three_sheets_to_their_minima() {
    let mut undamped = 0;
    // The minima of issue 25 (the reference runs), to the digits it gives.
    for (cells, minimum, digits) in [
        (95, 32.31760, 1e-5),
        (396, 133.36985003474598, 1e-10),
        (1589, 539.27929, 1e-5),
    ] {
        let (report, gradient) = relax(&sheet(cells), &options(true), false);
        assert!(gradient < 1e-8, "{cells} cells: max |∇E| = {gradient:e}");
        assert!(
            (report.energy - minimum).abs() <= digits * minimum,
            "{cells} cells: E = {} against {minimum}",
            report.energy
        );
        let convexified = report.history.iter().filter(|h| h.convexified).count();
        assert!(convexified > 0, "{cells} cells: no convexified direction");
        let last = report.history.last().unwrap();
        assert!(!last.convexified && last.factorization == Factorization::Cholesky);
        undamped += undamped_after_convexified(cells, &report);
    }
    assert!(
        undamped > 0,
        "no convexified iteration was followed by a first-try step"
    );
}

#[test]
fn without_a_convexified_tangent_the_option_changes_nothing() {
    let s = sheet(95);
    let (off, _) = relax(&s, &options(false), false);
    let (hidden, _) = relax(&s, &options(true), true);
    let (on, _) = relax(&s, &options(true), false);
    // The same iterates; the first indefinite iteration tried K at τ = 0 once more.
    let fields = |r: &NewtonReport| {
        let f = |h: &epimech_core::newton::Iteration| {
            [h.residual, h.energy, h.increment, h.step, h.shift].map(f64::to_bits)
        };
        r.history.iter().map(f).collect::<Vec<_>>()
    };
    assert_eq!(fields(&off), fields(&hidden));
    assert_eq!(off.energy.to_bits(), hidden.energy.to_bits());
    assert!(hidden.history.iter().all(|h| !h.convexified));
    assert_ne!(
        fields(&off),
        fields(&on),
        "the option does nothing on the sheet"
    );
}

#[test]
fn the_re_solve_from_the_last_factor_takes_the_factorising_iterates_with_fewer_factorisations() {
    for cells in [95, 396] {
        let s = sheet(cells);
        // The default solver without its re-solves from the last factor (the trait's
        // defaults): every re-solve of the element bound factorises.
        let mut factorising = TallyingSolver {
            reuse: false,
            ..TallyingSolver::default()
        };
        let (want, _) = relax_with(&s, &options(true), false, &mut factorising);
        let mut linear = LinearSolver::new();
        let (got, gradient) = relax_with(&s, &options(true), false, &mut linear);
        assert!(gradient < 1e-8, "{cells} cells: max |∇E| = {gradient:e}");
        assert_eq!(got.iterations(), want.iterations(), "{cells} cells");
        // The Woodbury re-solve is exact to round-off, so the iterates agree to round-off
        // (an energy within 1e-12 relative at every iteration).
        for (k, (g, w)) in got.history.iter().zip(&want.history).enumerate() {
            let e = (g.energy - w.energy).abs() / w.energy.abs();
            assert!(
                e < 1e-12,
                "{cells} cells, iteration {}: E differs by {e:.1e}",
                k + 1
            );
            assert_eq!((g.convexified, g.step), (w.convexified, w.step));
        }
        let count = |r: &NewtonReport| r.history.iter().map(|h| h.factorizations).sum::<usize>();
        assert!(
            count(&got) < count(&want),
            "{cells} cells: {} factorisations against {} without the re-solve",
            count(&got),
            count(&want)
        );
    }
}

#[test]
fn solver_convexify_reaches_the_newton_options_and_a_bad_value_is_refused_by_key() {
    assert!(!Config::default().solver.convexify);
    let c = Config::from_toml_str("[solver]\nconvexify = true\n").unwrap();
    assert!(c.solver.convexify);
    assert!(epimech::protocol::newton_options(&c).convexify);
    assert!(!epimech::protocol::newton_options(&Config::default()).convexify);
    for bad in ["1", "\"yes\"", "0.0"] {
        let msg = match Config::from_toml_str(&format!("[solver]\nconvexify = {bad}\n")) {
            Err(e @ ConfigError::Parse { .. }) => e.to_string(),
            other => panic!("{bad}: {other:?}"),
        };
        assert!(msg.contains("convexify") && msg.contains("line 2"), "{msg}");
    }
    let e = Config::default()
        .with_value("solver.convexify", "on".into())
        .unwrap_err();
    assert!(
        matches!(e, ConfigError::Override { ref key, .. } if key == "solver.convexify"),
        "{e:?}"
    );
}

/// The exact per-element projection (`NewtonOptions::project_hessians`, session 17) in
/// place of the closed forms: the same minimum, by other iterates.
#[test]
fn newton_with_projected_hessians_reaches_the_default_minimum() {
    let options = |convexify, project_hessians| NewtonOptions {
        project_hessians,
        ..options(convexify)
    };
    let s = sheet(95);
    let (default, _) = relax(&s, &options(false, false), false);
    let (projected, gradient) = relax(&s, &options(true, true), false);
    let (closed_form, _) = relax(&s, &options(true, false), false);
    assert!(gradient < 1e-8, "max |∇E| = {gradient:e}");
    let e = (projected.energy - default.energy).abs() / default.energy;
    assert!(
        e < 1e-12,
        "E = {} against {}",
        projected.energy,
        default.energy
    );
    assert!(projected.history.iter().any(|h| h.convexified));
    let last = projected.history.last().unwrap();
    assert!(!last.convexified && last.factorization == Factorization::Cholesky);
    // The projection is not the closed form: the iterates differ.
    let energies = |r: &NewtonReport| {
        r.history
            .iter()
            .map(|h| h.energy.to_bits())
            .collect::<Vec<_>>()
    };
    assert_ne!(energies(&projected), energies(&closed_form));
    // Without `convexify` the option does nothing.
    let (off, _) = relax(&s, &options(false, true), false);
    assert_eq!(energies(&off), energies(&default));
}
