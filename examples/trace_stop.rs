//! Replays the step a run stopped in and prints what stopped it: the iteration history of
//! each Newton solve of the step's Δt cuts, and at the last iterate of the deepest failing
//! solve the tangent's lowest eigenvalues, the DOF nodes their modes live on, and the
//! largest residual entries (issue 19 item 5: which element, which mode). A step that
//! goes through is followed by its topology rounds, each round's changes printed: a stop
//! in a round's Δt = 0 response shows there.
//!
//! `cargo run --release --example trace_stop -- [key=value]...`

use epimech::config::Config;
use epimech::linsolve::LinearSolver;
use epimech::mesh::{check_orientation, MeshError};
use epimech::model::Tissue;
use epimech::newton::{self, NewtonOptions, NewtonReport, System};
use epimech::output::StepRecord;
use epimech::protocol::{self, Observer, Protocol};
use epimech::stepping::Evolving;
use std::sync::atomic::AtomicBool;

/// Keeps a copy of the tissue after every recorded step.
#[derive(Default)]
struct LastGood {
    state: Option<(f64, Tissue)>,
}

impl Observer for LastGood {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        self.state = Some((r.time_s, t.clone()));
        Ok(())
    }
}

fn print_history(dt: f64, report: &NewtonReport) {
    println!(
        "dt = {dt}: initial ‖R‖ = {:.3e}, W = {:.12}",
        report.initial_residual, report.energy
    );
    for (k, h) in report.history.iter().enumerate() {
        println!(
            "  it {k:2}: ‖R‖ = {:.3e}  W = {:.12}  α = {:.3e}  shift = {:.2e}  |Δu| = {:.2e}  {:?}",
            h.residual, h.energy, h.step, h.shift, h.increment, h.factorization
        );
    }
}

/// Which DOF node (and so which cell centre or boundary vertex) a free unknown moves.
fn node_of(t: &Tissue, unknown: usize) -> String {
    let b = &t.system;
    let node = (0..b.x.len())
        .find(|&n| (0..2).any(|c| b.assembler.dofs().equation(n, c) == Some(unknown)))
        .unwrap_or(usize::MAX);
    let kind = if node < b.n_cells {
        "centre"
    } else {
        "boundary vertex"
    };
    let p = b.x.get(node).copied().unwrap_or_default();
    format!("{kind} node {node} at ({:.3}, {:.3})", p.x, p.y)
}

/// The four shortest vertex bars: a bar near zero length has a direction known only to
/// round-off, and so a residual floor of order T·ε·|x|/l.
fn shortest_bars(t: &Tissue) {
    let b = &t.system;
    let mut bars: Vec<(f64, usize)> = (0..b.vertex.elements.len())
        .map(|i| {
            let p = b.vertex.points(i, &b.x);
            ((p[1] - p[0]).norm(), i)
        })
        .collect();
    bars.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!("shortest vertex bars:");
    for &(l, i) in bars.iter().take(4) {
        let rest = b.vertex.elements[i].state.rest_length;
        println!(
            "    bar {i}: l = {l:.3e}, L = {rest:.3e}, strain {:.3}, role {:?}",
            l / rest - 1.0,
            b.vertex_roles.get(i)
        );
    }
}

/// The lowest eigenpairs of the step's tangent at `u`, and the largest residual entries.
fn analyse(t: &Tissue, dt: f64, u: &[f64]) -> Result<(), String> {
    let mut t = t.clone();
    let (mut system, _) = t.step_system(dt).map_err(|e| e.to_string())?;
    let n = system.dim();
    let mut r: Vec<f64> = vec![0.0; n];
    let (_, k) = system.tangent(u, &mut r).map_err(|e| e.to_string())?;
    let k = k.to_dense();
    let dense = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| k[(i, j)]);
    let asymmetry = (&dense - dense.transpose()).amax();
    let eig = dense.symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    drop(system);
    println!("tangent: {n} unknowns, max |K − Kᵀ| = {asymmetry:.2e}");
    for &m in order.iter().take(4) {
        let v = eig.eigenvectors.column(m);
        let mut comps: Vec<usize> = (0..n).collect();
        comps.sort_by(|&a, &b| v[b].abs().total_cmp(&v[a].abs()));
        println!("  λ = {:.4e}; largest components:", eig.eigenvalues[m]);
        for &c in comps.iter().take(4) {
            println!("    {:+.3} on unknown {c}: {}", v[c], node_of(&t, c));
        }
    }
    shortest_bars(&t);
    let mut comps: Vec<usize> = (0..n).collect();
    comps.sort_by(|&a, &b| r[b].abs().total_cmp(&r[a].abs()));
    println!("largest residual entries:");
    for &c in comps.iter().take(4) {
        println!("    {:+.3e} on unknown {c}: {}", r[c], node_of(&t, c));
    }
    Ok(())
}

/// For an equilibrium refused because a cell-centre triangle turned inside out: the
/// triangle's corners before and at the converged iterate `u`, and the boundary loops
/// (wound, outer edge) each corner is on.
fn inverted_detail(t: &Tissue, u: &[f64]) {
    let mut after = t.system.x.clone();
    t.system.assembler.dofs().scatter(u, &mut after);
    let centres = &after[..t.system.n_cells];
    let Err(MeshError::NonPositiveArea { triangle: k, .. }) =
        check_orientation(t.mesh.n_nodes, t.mesh.triangles(), centres)
    else {
        return;
    };
    let tri = t.mesh.triangles()[k];
    let area = |x: &[epimech::elements::Vector2<f64>]| {
        0.5 * (x[tri[1]] - x[tri[0]]).perp(&(x[tri[2]] - x[tri[0]]))
    };
    println!(
        "triangle {tri:?}: signed area {:.3e} before, {:.3e} at the converged iterate",
        area(&t.system.x),
        area(&after)
    );
    for &n in &tri {
        let on: Vec<String> = t
            .loops
            .iter()
            .filter_map(|l| {
                let k = l.nodes.iter().position(|&m| m == n)?;
                Some(format!("{:?} loop (position {k} of {})", l.kind, l.len()))
            })
            .collect();
        let (p, q) = (t.system.x[n], after[n]);
        println!(
            "    centre {n}: ({:.4}, {:.4}) → ({:.4}, {:.4}); {}",
            p.x,
            p.y,
            q.x,
            q.y,
            if on.is_empty() {
                "interior".to_owned()
            } else {
                on.join(", ")
            }
        );
        for (li, l) in t.loops.iter().enumerate() {
            if let Some(k) = l.nodes.iter().position(|&m| m == n) {
                let ratio = t.side_ratio(li, k);
                println!("      l/P of Eq (3) on its {:?} loop: {ratio:.4}", l.kind);
            }
        }
    }
}

/// The step from the tissue's state, cut as the protocol cuts it; prints every failing solve
/// and analyses the deepest. Returns whether the step went through.
fn replay(
    t: &mut Tissue,
    dt: f64,
    depth: usize,
    max_cuts: usize,
    options: &NewtonOptions,
    linear: &mut LinearSolver,
) -> Result<bool, String> {
    let (result, u) = {
        let (mut system, mut u) = t.step_system(dt).map_err(|e| e.to_string())?;
        (newton::solve(&mut system, &mut u, options, linear), u)
    };
    match result {
        Ok(_) => match t.accept(&u, dt) {
            Ok(()) => {
                t.commit(dt).map_err(|e| e.to_string())?;
                Ok(true)
            }
            Err(reason) => {
                println!("dt = {dt}: converged but refused: {reason}");
                inverted_detail(t, &u);
                Ok(false)
            }
        },
        Err(e) => {
            println!("dt = {dt} (cut {depth}): {e}");
            if depth >= max_cuts {
                print_history(dt, e.report());
                analyse(t, dt, &u)?;
                return Ok(false);
            }
            for _ in 0..2 {
                if !replay(t, dt / 2.0, depth + 1, max_cuts, options, linear)? {
                    return Ok(false);
                }
            }
            Ok(true)
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut c = Config::default();
    c.output.data_file = None;
    for kv in std::env::args().skip(1) {
        c = c.with_assignment(&kv)?;
    }
    let mut last = LastGood::default();
    let summary = protocol::run(&c, &mut last, &AtomicBool::new(false))?;
    println!("{}", summary.stop_reason);
    // A run that stopped in its first preconditioning step recorded nothing: replay that
    // step from the tissue as built.
    let preconditioning = last.state.is_none();
    let (time, dt, tissue) = match last.state {
        Some((time, tissue)) => (
            time,
            c.protocol.closure_dt.min(c.protocol.t_end - time),
            tissue,
        ),
        None => (0.0, c.protocol.precondition_dt, protocol::build_tissue(&c)?),
    };
    let mut p = Protocol::new(protocol::setup(&c), tissue);
    if preconditioning {
        // As `Protocol::precondition` does before the first step.
        while p.tissue.remodel()?.changes() > 0 {}
    } else {
        let contractility = p.purse_contractility(time + dt);
        p.tissue.set_purse_contractility(contractility);
    }
    println!("replaying the step from t = {time} s, dt = {dt} s");
    let options = protocol::newton_options(&c);
    let mut linear = LinearSolver::new();
    let stepped = replay(
        &mut p.tissue,
        dt,
        0,
        c.protocol.max_dt_cuts,
        &options,
        &mut linear,
    )?;
    if stepped && !preconditioning {
        replay_topology_rounds(
            &mut p.tissue,
            c.protocol.topology_rounds,
            &options,
            &mut linear,
        )?;
    }
    Ok(())
}

/// The step's topology rounds as the protocol runs them (remodel, then the Δt = 0
/// response, until none is due): a stop can come in one of these solves rather than in the
/// step's own. Prints each round's changes and the triangles they made or removed. Each
/// response is solved once, as with `solver.remeshes_along = 0`: a refusal printed here
/// is what the protocol then follows along its way (docs/MODEL.md §4).
fn replay_topology_rounds(
    t: &mut Tissue,
    rounds: usize,
    options: &NewtonOptions,
    linear: &mut LinearSolver,
) -> Result<(), Box<dyn std::error::Error>> {
    for round in 1..=rounds.max(1) {
        let before: Vec<[usize; 3]> = t.mesh.triangles().to_vec();
        let report = t.remodel()?;
        println!(
            "topology round {round}: {} flips, {} intercalations, closed {}",
            report.flips, report.intercalations, report.closed
        );
        print_changed_triangles(&before, t.mesh.triangles());
        if report.changes() == 0 || report.closed || rounds == 0 {
            return Ok(());
        }
        if !replay(t, 0.0, 0, 0, options, linear)? {
            return Ok(());
        }
    }
    Ok(())
}

/// The cell-centre triangles present in one list and not the other (corners sorted).
fn print_changed_triangles(before: &[[usize; 3]], after: &[[usize; 3]]) {
    let sorted = |v: &[[usize; 3]]| -> std::collections::BTreeSet<[usize; 3]> {
        v.iter()
            .map(|t| {
                let mut t = *t;
                t.sort_unstable();
                t
            })
            .collect()
    };
    let (b, a) = (sorted(before), sorted(after));
    println!("    removed {:?}", b.difference(&a).collect::<Vec<_>>());
    println!("    made    {:?}", a.difference(&b).collect::<Vec<_>>());
}
