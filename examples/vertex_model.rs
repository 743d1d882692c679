//! A classic vertex model (Nagai–Honda / Farhadifar style) from the same elements as the
//! hybrid model: vertices are the unknowns themselves (no cell centres, no interpolation),
//! junctions are springs, and each hexagonal cell carries an area penalty. The sheet is
//! perturbed at random, its outer vertices are clamped, and it is relaxed to equilibrium
//! with Δt = 0 by the same Newton driver.
//!
//! W = Σ_cells ½ λ ((A − A₀)/A₀)² + Σ_junctions ½ k ((l − L₀)/L₀)², with L₀ shorter than
//! the side of the regular hexagon so that the junctions are in tension, as line tension
//! keeps them in the Farhadifar model, and the area term resists the contraction.
//!
//! Run with `cargo run --release --example vertex_model`.

use epimech::assembly::{Assembler, Body, Group};
use epimech::dofs::DofMap;
use epimech::elements::{AreaCell, Bar, Stencil, Vector2};
use epimech::linsolve::LinearSolver;
use epimech::materials::LinearSpring;
use epimech::newton::{solve, NewtonOptions};
use epimech::problem::ElementSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// Cells across and up the sheet.
const CELLS_X: usize = 5;
const CELLS_Y: usize = 5;
/// Junction rest length as a fraction of the regular hexagon's side.
const REST_FRACTION: f64 = 0.85;
const SPRING_STIFFNESS: f64 = 1.0;
const AREA_PENALTY: f64 = 50.0;
/// Relative spread of the junction rest lengths and of the reference areas.
const REST_SPREAD: f64 = 0.1;
const AREA_SPREAD: f64 = 0.2;
/// Random displacement of every free vertex, in units of the side.
const NOISE: f64 = 0.15;

/// Vertices (deduplicated between neighbouring cells) and, per cell, its six vertex
/// indices counter-clockwise, for pointy-top hexagons of unit side in offset rows.
fn hexagonal_sheet(nx: usize, ny: usize) -> (Vec<Vector2<f64>>, Vec<Vec<usize>>) {
    let s3 = 3f64.sqrt();
    let mut index: HashMap<(i64, i64), usize> = HashMap::new();
    let mut vertices = Vec::new();
    let mut cells = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
            let c = Vector2::new(s3 * (i as f64 + shift), 1.5 * j as f64);
            let corners = (0..6)
                .map(|k| {
                    let t = std::f64::consts::PI / 6.0 + k as f64 * std::f64::consts::PI / 3.0;
                    let p = c + Vector2::new(t.cos(), t.sin());
                    // Shared corners computed from different centres differ by round-off
                    // only, so a coarse key identifies them.
                    let key = ((p.x * 1e6).round() as i64, (p.y * 1e6).round() as i64);
                    *index.entry(key).or_insert_with(|| {
                        vertices.push(p);
                        vertices.len() - 1
                    })
                })
                .collect();
            cells.push(corners);
        }
    }
    (vertices, cells)
}

fn main() -> Result<(), epimech::newton::SystemError> {
    let (reference, cells) = hexagonal_sheet(CELLS_X, CELLS_Y);
    let n = reference.len();

    let mut junctions: Vec<[usize; 2]> = cells
        .iter()
        .flat_map(|c| (0..c.len()).map(move |k| [c[k], c[(k + 1) % c.len()]]))
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    junctions.sort_unstable();
    junctions.dedup();

    // Heterogeneous cells and junctions, so that the equilibrium is not the regular
    // lattice and the area penalty has to compete with the springs.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut bars = Group::new();
    let mut rest = Vec::with_capacity(junctions.len());
    for &[a, b] in &junctions {
        let spring = LinearSpring {
            stiffness: SPRING_STIFFNESS,
            rest_length: REST_FRACTION * (1.0 + REST_SPREAD * rng.gen_range(-1.0..1.0)),
        };
        rest.push(spring.rest_length);
        bars.push(Bar::new(spring, ())?, Stencil::direct(&[a, b]));
    }
    let regular_area = 1.5 * 3f64.sqrt();
    let mut areas = Group::new();
    for c in &cells {
        let a0 = regular_area * (1.0 + AREA_SPREAD * rng.gen_range(-1.0..1.0));
        areas.push(
            AreaCell::new(AREA_PENALTY, a0, c.len())?,
            Stencil::direct(c),
        );
    }
    let bodies: [&dyn Body; 2] = [&bars, &areas];

    // Vertices shared by fewer than three cells lie on the outline: clamp them, which
    // removes the rigid modes and holds the sheet at its size.
    let mut valence = vec![0usize; n];
    for c in &cells {
        for &v in c {
            valence[v] += 1;
        }
    }
    let clamped: Vec<usize> = (0..n).filter(|&v| valence[v] < 3).collect();
    let dofs = DofMap::with_fixed_nodes(n, &clamped);

    let mut x = reference.clone();
    for (v, p) in x.iter_mut().enumerate() {
        if valence[v] == 3 {
            p.x += NOISE * rng.gen_range(-1.0..1.0);
            p.y += NOISE * rng.gen_range(-1.0..1.0);
        }
    }

    println!(
        "vertex model: {} cells, {} vertices ({} clamped), {} junctions, {} unknowns",
        cells.len(),
        n,
        clamped.len(),
        junctions.len(),
        dofs.n_free()
    );
    let mut assembler = Assembler::new(dofs, &bodies)?;
    let mut system = ElementSystem::new(&mut assembler, &bodies, x, 0.0);
    let mut u = system.unknowns();
    let e0 = system.energy(&u)?;
    let mut linear = LinearSolver::new();
    let report = solve(&mut system, &mut u, &NewtonOptions::default(), &mut linear)
        .map_err(|e| format!("{e}\n{:#?}", e.report()))?;

    println!(
        "initial energy {e0:.6e}, ‖R₀‖∞ = {:.3e}",
        report.initial_residual
    );
    for (k, it) in report.history.iter().enumerate() {
        println!(
            "  it {:2}: ‖R‖∞ = {:.3e}  ‖Δu‖∞ = {:.3e}  α = {:<8} {:?}",
            k + 1,
            it.residual,
            it.increment,
            it.step,
            it.factorization
        );
    }
    println!("  convergence orders {:.2?}", report.convergence_orders());
    println!(
        "converged: {} in {} iterations, energy {:.6e}, {} symbolic analyses",
        report.converged,
        report.iterations(),
        report.energy,
        linear.symbolic_count
    );

    let positions = &system.positions;
    let rel: Vec<f64> = areas
        .elements
        .iter()
        .enumerate()
        .map(|(i, cell)| cell.relative_change(&areas.points(i, positions)))
        .collect();
    let max = rel.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let mean = rel.iter().map(|r| r.abs()).sum::<f64>() / rel.len() as f64;
    println!("relative area error |A − A₀|/A₀: max {max:.3e}, mean {mean:.3e}");
    let strains: Vec<f64> = junctions
        .iter()
        .zip(&rest)
        .map(|(&[a, b], l0)| (positions[b] - positions[a]).norm() / l0 - 1.0)
        .collect();
    let (lo, hi) = strains
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &s| {
            (l.min(s), h.max(s))
        });
    println!("junction strains in [{lo:.4}, {hi:.4}]");
    for (i, r) in rel.iter().enumerate() {
        if i % CELLS_X == 0 {
            print!("  row {:>2}:", i / CELLS_X);
        }
        print!(" {r:+.4}");
        if i % CELLS_X == CELLS_X - 1 {
            println!();
        }
    }
    Ok(())
}
