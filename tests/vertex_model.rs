//! The vertex-model example's relaxation (issue 22 item 6, issue 25): the 95-cell tyssue
//! sheet, its start energy against an independent sum over the CSV files and against
//! params.txt, and a relaxation to max |∇E| < 1e-8 over every component, fixed ones
//! included (so the rigid-body components held are not holding any force).

#[path = "common/hiding.rs"]
mod hiding;
#[path = "../examples/vertex_model/sheet.rs"]
mod sheet;

use epimech_core::assembly::Assembler;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::Vector2;
use epimech_core::linsolve::LinearSolver;
use epimech_core::newton::{solve, NewtonError, NewtonOptions, NewtonReport, System};
use hiding::{Hide, Hiding};
use sheet::{Parameters, Sheet, VertexModel};
use std::path::Path;

fn sheet_95() -> Sheet {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/tyssue/sheet_95");
    Sheet::read(&dir).unwrap()
}

/// E summed straight from the coordinates, with none of the element code: shoelace areas,
/// perimeters as sums of side lengths, and each geometric edge's length once.
fn independent_energy(s: &Sheet, p: &Parameters) -> f64 {
    let x = &s.vertices;
    let mut e = 0.0;
    let mut seen = std::collections::HashSet::new();
    for f in &s.faces {
        let n = f.len();
        let (mut area, mut perimeter) = (0.0, 0.0);
        for k in 0..n {
            let (a, b) = (x[f[k]], x[f[(k + 1) % n]]);
            area += 0.5 * (a.x * b.y - b.x * a.y);
            let l = ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt();
            perimeter += l;
            if seen.insert((f[k].min(f[(k + 1) % n]), f[k].max(f[(k + 1) % n]))) {
                e += p.line_tension * l;
            }
        }
        e += 0.5 * p.area_modulus * (area - p.preferred_area).powi(2);
        e += 0.5 * p.contractility * perimeter * perimeter;
    }
    e
}

#[test]
fn start_energy_matches_an_independent_sum_and_params() {
    let s = sheet_95();
    let p = Parameters::from_sheet(&s, "S").unwrap();
    let model = VertexModel::new(&s, &p).unwrap();
    let sets = model.sets();
    let asm = Assembler::new(s.rigid_body_dofs().unwrap(), &sets).unwrap();
    let e = asm.energy(&sets, &s.vertices, 0.0).unwrap();
    let independent = independent_energy(&s, &p);
    assert!(
        (e - independent).abs() <= 1e-12 * independent,
        "{e} vs {independent}"
    );
    let reference = s.param("S.E_initial").unwrap();
    assert!(
        (e - reference).abs() <= 1e-12 * reference,
        "{e} vs params.txt {reference}"
    );
    assert_eq!(s.edges().len() as f64, s.param("edges").unwrap());
}

/// A relaxation of the 95-cell sheet from the files' state.
struct Relaxed {
    result: Result<NewtonReport, NewtonError>,
    start_energy: f64,
    positions: Vec<Vector2<f64>>,
}

/// Relaxes the 95-cell sheet to max |∇E| < 1e-9 over the free components with the default
/// globalisation, with or without its element-wise step bound, and with or without the
/// shift scan's warm start.
fn relax_95(element_bound: bool, shift_warm_start: bool, max_iterations: usize) -> Relaxed {
    let s = sheet_95();
    let p = Parameters::from_sheet(&s, "S").unwrap();
    let model = VertexModel::new(&s, &p).unwrap();
    let sets = model.sets();
    let mut asm = Assembler::new(s.rigid_body_dofs().unwrap(), &sets).unwrap();
    let mut sys = ElementSystem::new(&mut asm, &sets, s.vertices.clone(), 0.0);
    let mut u = sys.unknowns();
    let start_energy = sys.energy(&u).unwrap();
    let opts = NewtonOptions {
        rel_tol: 0.0,
        abs_tol: 1e-9,
        max_iterations,
        line_search_steps: 40,
        element_bound,
        shift_warm_start,
        ..NewtonOptions::default()
    };
    let result = solve(&mut sys, &mut u, &opts, &mut LinearSolver::new());
    sys.assembler.dofs().scatter(&u, &mut sys.positions);
    Relaxed {
        result,
        start_energy,
        positions: sys.positions,
    }
}

#[test]
fn the_95_cell_sheet_relaxes_to_a_gradient_below_1e_8() {
    let s = sheet_95();
    let p = Parameters::from_sheet(&s, "S").unwrap();
    let model = VertexModel::new(&s, &p).unwrap();
    let relaxed = relax_95(true, NewtonOptions::default().shift_warm_start, 200);
    let e0 = relaxed.start_energy;
    let report = relaxed.result.unwrap_or_else(|e| panic!("{e}"));
    let gradient = model.full_gradient_norm(&relaxed.positions).unwrap();
    assert!(gradient < 1e-8, "max |∇E| = {gradient:e}");
    assert!(report.energy < e0);
    // The reported energy is the independent sum at the relaxed state, and the iterates
    // descended to it.
    let again = Sheet {
        vertices: relaxed.positions.clone(),
        faces: s.faces.clone(),
        params: s.params.clone(),
    };
    let independent = independent_energy(&again, &p);
    assert!((report.energy - independent).abs() <= 1e-12 * independent);
    let mut last = e0;
    for h in &report.history {
        assert!(h.energy <= last + 1e-12 * e0);
        last = h.energy;
    }
}

/// The non-convex energy of issue 25 on which a shifted Newton with a backtracking line
/// search stalls: an edge (vertices 181–186) is driven through zero length, where Λl has a
/// kink; every full step crosses it, the line search cuts the step of every unknown to
/// α ~ l/|Δu| ~ 1e-5 and ‖R‖∞ sits at ~0.3 (the edge's pull). The element-wise step bound
/// damps only the unknowns of the elements whose models fail and converges. The stall is
/// that of the scan from τ₀ at every iteration (the warm start off): with the warm start,
/// the default since session 7, the plain line search happens to converge on this sheet
/// (23 iterations; a kink makes the path round-off-sensitive, docs/MODEL.md §10).
#[test]
fn the_element_bound_converges_where_the_line_search_stalls_at_a_kink() {
    let iterations = match relax_95(true, false, 200).result {
        Ok(r) => r.iterations(),
        Err(e) => panic!("with the element bound: {e}"),
    };
    assert!(iterations <= 60, "{iterations} iterations");
    match relax_95(false, false, 200).result {
        Ok(r) => panic!(
            "the plain line search converged in {} iterations: no stall left to test",
            r.iterations()
        ),
        Err(e) => {
            let residual = e.report().final_residual;
            assert!(residual > 1e-3, "stalled at ‖R‖∞ = {residual:e}");
        }
    }
}

/// The line search's energy-only trial points (`System::energy_only`) leave the solve
/// exactly as it was with a residual at every trial point: on the 95-cell sheet, through
/// its shifted, damped and quadratic phases, every iteration's energy, residual norm,
/// increment, step, shift and counts are the same bits, and the residual norms that the
/// next tangent supplied are all there (none left NaN).
#[test]
fn energy_only_trial_points_leave_every_iterate_unchanged() {
    let s = sheet_95();
    let p = Parameters::from_sheet(&s, "S").unwrap();
    let model = VertexModel::new(&s, &p).unwrap();
    let sets = model.sets();
    let opts = NewtonOptions {
        rel_tol: 0.0,
        abs_tol: 1e-9,
        max_iterations: 200,
        line_search_steps: 40,
        ..NewtonOptions::default()
    };
    let run = |hide: bool| {
        let mut asm = Assembler::new(s.rigid_body_dofs().unwrap(), &sets).unwrap();
        let mut sys = ElementSystem::new(&mut asm, &sets, s.vertices.clone(), 0.0);
        let mut u = sys.unknowns();
        assert!(sys.energy_only(&u).is_some());
        let report = if hide {
            solve(
                &mut Hiding(&mut sys, Hide::EnergyOnly),
                &mut u,
                &opts,
                &mut LinearSolver::new(),
            )
        } else {
            solve(&mut sys, &mut u, &opts, &mut LinearSolver::new())
        };
        (report.unwrap_or_else(|e| panic!("{e}")), u)
    };
    let (with, u_with) = run(false);
    let (without, u_without) = run(true);
    assert!(with.iterations() > 10 && with.converged);
    let shifted = with.history.iter().filter(|h| h.shift > 0.0).count();
    assert!(shifted > 0, "the path has shifted steps");
    assert_eq!(with.history.len(), without.history.len());
    for (a, b) in with.history.iter().zip(&without.history) {
        let fields = |h: &epimech_core::newton::Iteration| {
            [h.residual, h.energy, h.increment, h.step, h.shift].map(f64::to_bits)
        };
        assert!(!a.residual.is_nan());
        assert_eq!(fields(a), fields(b));
        assert_eq!(
            (a.factorizations, a.evaluations),
            (b.factorizations, b.evaluations)
        );
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&u_with), bits(&u_without));
    assert_eq!(
        with.final_residual.to_bits(),
        without.final_residual.to_bits()
    );
}
