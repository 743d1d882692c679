//! A second model from the same parts: the standard planar vertex model (area, perimeter
//! and line-tension elements; examples/data/tyssue/README.md) on a sheet read from disk,
//! relaxed by the core's Newton to max |∇E| < 1e-8.
//!
//! `cargo run --release --example vertex_model -- examples/data/tyssue/sheet_95 [--set S]
//! [--globalisation trust-region|energy|residual] [--no-element-bound] [--no-warm-start] [--shift-growth G]
//! [--convexify] [--project]
//! [--trace] [--breakdown]`
//!
//! Prints the start energy (checked against `<set>.E_initial` of params.txt when present),
//! the relaxed energy, max |∇E| over all components, the iterations and the wall time of the
//! solve, and the iteration and time at which E first came within 1e-6 of the end energy.
//! `--breakdown` adds where the time of the relaxation to within 1e-6 went (breakdown.rs).

mod breakdown;
mod sheet;

use epimech_core::assembly::Assembler;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::Vector2;
use epimech_core::linsolve::LinearSolver;
use epimech_core::newton::{solve, Globalisation, NewtonOptions, NewtonReport};
use sheet::{Parameters, Sheet, VertexModel};
use std::path::PathBuf;
use std::time::Instant;

type Error = Box<dyn std::error::Error>;

struct Args {
    sheet: PathBuf,
    set: String,
    globalisation: Globalisation,
    trace: bool,
    breakdown: bool,
    max_iterations: usize,
    element_bound: bool,
    shift_warm_start: bool,
    shift_growth: f64,
    convexify: bool,
    project_hessians: bool,
}

fn parse_args() -> Result<Args, Error> {
    let mut it = std::env::args().skip(1);
    let (mut sheet, mut set, mut trace, mut max_iterations) = (None, "S".to_string(), false, 500);
    let mut breakdown = false;
    let mut globalisation = NewtonOptions::default().globalisation;
    let defaults = NewtonOptions::default();
    let mut element_bound = defaults.element_bound;
    let mut shift_warm_start = defaults.shift_warm_start;
    let mut shift_growth = defaults.shift_growth;
    let mut convexify = defaults.convexify;
    let mut project_hessians = defaults.project_hessians;
    while let Some(a) = it.next() {
        match a.as_str() {
            "--set" => set = it.next().ok_or("--set needs a value (S or F)")?,
            "--globalisation" => {
                let g = it.next().ok_or("--globalisation needs a value")?;
                globalisation = g.parse().map_err(|e: String| e)?;
            }
            "--trace" => trace = true,
            "--breakdown" => breakdown = true,
            "--no-element-bound" => element_bound = false,
            "--convexify" => convexify = true,
            // The convexified route with each element's exact Hessian projected.
            "--project" => (convexify, project_hessians) = (true, true),
            "--warm-start" => shift_warm_start = true,
            "--no-warm-start" => shift_warm_start = false,
            "--shift-growth" => {
                let g = it.next().ok_or("--shift-growth needs a value")?;
                shift_growth = g
                    .parse()
                    .map_err(|_| format!("--shift-growth `{g}` is not a number"))?;
            }
            "--max-iterations" => {
                let m = it.next().ok_or("--max-iterations needs a value")?;
                max_iterations = m
                    .parse()
                    .map_err(|_| format!("--max-iterations `{m}` is not a count"))?;
            }
            _ if sheet.is_none() => sheet = Some(PathBuf::from(a)),
            _ => return Err(format!("unexpected argument `{a}`").into()),
        }
    }
    let sheet =
        sheet.ok_or("usage: vertex_model SHEET_DIR [--set S] [--globalisation G] [--trace]")?;
    Ok(Args {
        sheet,
        set,
        globalisation,
        trace,
        breakdown,
        max_iterations,
        element_bound,
        shift_warm_start,
        shift_growth,
        convexify,
        project_hessians,
    })
}

/// Newton settings for a relaxation to max |∇E| < 1e-8 on the free components: the core's
/// default globalisation, the same on every sheet.
fn options(args: &Args, max_iterations: usize) -> NewtonOptions {
    NewtonOptions {
        element_bound: args.element_bound,
        shift_warm_start: args.shift_warm_start,
        shift_growth: args.shift_growth,
        convexify: args.convexify,
        project_hessians: args.project_hessians,
        globalisation: args.globalisation,
        rel_tol: 0.0,
        abs_tol: 1e-9,
        increment_tol: 1e-10,
        max_iterations,
        line_search_steps: 40,
        ..NewtonOptions::default()
    }
}

/// The outcome of one relaxation.
struct Relaxation {
    /// The report (that of the error, on failure).
    report: NewtonReport,
    seconds: f64,
    positions: Vec<Vector2<f64>>,
    failure: Option<String>,
}

/// Relaxes from the sheet's state, stopping after `opts.max_iterations`.
fn relax(sheet: &Sheet, model: &VertexModel, opts: &NewtonOptions) -> Result<Relaxation, Error> {
    let sets = model.sets();
    let t = Instant::now();
    let mut assembler = Assembler::new(sheet.rigid_body_dofs()?, &sets)?;
    let mut system = ElementSystem::new(&mut assembler, &sets, sheet.vertices.clone(), 0.0);
    let mut u = system.unknowns();
    let mut linear = LinearSolver::new();
    let result = solve(&mut system, &mut u, opts, &mut linear);
    let seconds = t.elapsed().as_secs_f64();
    system.assembler.dofs().scatter(&u, &mut system.positions);
    let (report, failure) = match result {
        Ok(r) => (r, None),
        Err(e) => (e.report().clone(), Some(e.to_string())),
    };
    Ok(Relaxation {
        report,
        seconds,
        positions: system.positions,
        failure,
    })
}

/// Relaxations timed by [`relax_with_breakdown`]; the fastest is printed.
const BREAKDOWN_REPEATS: usize = 5;

/// Relaxes as [`relax`] does, with the system's and the solver's calls tallied.
fn relax_with_breakdown(
    sheet: &Sheet,
    model: &VertexModel,
    opts: &NewtonOptions,
) -> Result<breakdown::Breakdown, Error> {
    let sets = model.sets();
    let t = Instant::now();
    let mut assembler = Assembler::new(sheet.rigid_body_dofs()?, &sets)?;
    let pattern = t.elapsed();
    let mut inner = ElementSystem::new(&mut assembler, &sets, sheet.vertices.clone(), 0.0);
    let mut u = inner.unknowns();
    let mut system = breakdown::TimedSystem::new(&mut inner);
    let mut linear = breakdown::TimedSolver::default();
    let t = Instant::now();
    let iterations = match solve(&mut system, &mut u, opts, &mut linear) {
        Ok(r) => r.iterations(),
        Err(e) => e.report().iterations(),
    };
    let solve = t.elapsed();
    Ok(breakdown::Breakdown::new(
        &system, &linear, pattern, solve, iterations,
    ))
}

/// The sheet's size and its start energy, against params.txt's where it has one.
fn print_start(args: &Args, sheet: &Sheet, model: &VertexModel) -> Result<(), Error> {
    let sets = model.sets();
    let dofs = sheet.rigid_body_dofs()?;
    let asm = Assembler::new(dofs.clone(), &sets)?;
    let e0 = asm.energy(&sets, &sheet.vertices, 0.0)?;
    println!(
        "{}: {} cells, {} vertices, {} edges, {} unknowns (3 rigid-body components fixed), set {}",
        args.sheet.display(),
        sheet.faces.len(),
        sheet.vertices.len(),
        sheet.edges().len(),
        dofs.n_free(),
        args.set
    );
    match sheet.param(&format!("{}.E_initial", args.set)) {
        Ok(reference) => println!(
            "start energy {e0:.15} (params.txt {reference:.15}, relative difference {:.1e})",
            (e0 - reference).abs() / reference.abs()
        ),
        Err(_) => println!("start energy {e0:.15} (no reference in params.txt)"),
    }
    Ok(())
}

/// One line per Newton iteration.
fn print_trace(report: &NewtonReport) {
    for (k, it) in report.history.iter().enumerate() {
        println!(
            "  it {:3}: E = {:.15}  ‖R‖∞ = {:.3e}  ‖Δu‖∞ = {:.3e}  α = {:.3e}  τ = {:.2e}  {} factorisations, {} evaluations  {:?}{}",
            k + 1,
            it.energy,
            it.residual,
            it.increment,
            it.step,
            it.shift,
            it.factorizations,
            it.evaluations,
            it.factorization,
            if it.convexified { " convexified" } else { "" }
        );
    }
}

fn main() -> Result<(), Error> {
    let args = parse_args()?;
    let sheet = Sheet::read(&args.sheet)?;
    let params = Parameters::from_sheet(&sheet, &args.set)?;
    let model = VertexModel::new(&sheet, &params)?;
    print_start(&args, &sheet, &model)?;
    let opts = options(&args, args.max_iterations);
    let Relaxation {
        report,
        seconds: secs,
        positions: x,
        failure,
    } = relax(&sheet, &model, &opts)?;
    if args.trace {
        print_trace(&report);
    }
    println!(
        "{}: E = {:.15}, max |∇E| = {:.3e} (free components {:.3e}), {} iterations, {:.4} s ({:?})",
        if failure.is_none() {
            "converged"
        } else {
            "FAILED"
        },
        report.energy,
        model.full_gradient_norm(&x)?,
        report.final_residual,
        report.iterations(),
        secs,
        args.globalisation
    );
    let factorizations: usize = report.history.iter().map(|h| h.factorizations).sum();
    let evaluations: usize = report.history.iter().map(|h| h.evaluations).sum();
    println!(
        "{factorizations} numeric factorisations, {} tangent and {evaluations} residual evaluations",
        report.iterations() + 1
    );
    let (shortest, at) = sheet
        .edges()
        .iter()
        .map(|&[a, b]| ((x[b] - x[a]).norm(), [a, b]))
        .min_by(|p, q| p.0.total_cmp(&q.0))
        .ok_or("a sheet without edges")?;
    println!("shortest edge {shortest:.3e} between vertices {at:?}");
    if let Some(f) = failure {
        return Err(f.into());
    }
    // Time to within 1e-6 of the end energy: the same solve stopped at that iteration
    // (deterministic, so it retraces the same iterates).
    if let Some(k) = report
        .history
        .iter()
        .position(|h| h.energy - report.energy <= 1e-6)
    {
        let t = relax(&sheet, &model, &options(&args, k + 1))?.seconds;
        println!(
            "within 1e-6 of the end energy after {} iterations, {:.4} s",
            k + 1,
            t
        );
        if args.breakdown {
            let opts = options(&args, k + 1);
            let mut fastest = relax_with_breakdown(&sheet, &model, &opts)?;
            for _ in 1..BREAKDOWN_REPEATS {
                fastest = fastest.faster(relax_with_breakdown(&sheet, &model, &opts)?);
            }
            fastest.print(BREAKDOWN_REPEATS);
        }
    }
    Ok(())
}
