//! The hybrid tissue (issue 3): initial state, tangent, ablation, remodelling with the
//! equilibrium-preserving mapping, and the outer boundary condition. Every test prints
//! what it measured (`--nocapture`).

use epimech::config::Config;
use epimech::elements::{polygon_area, Vector2};
use epimech::linsolve::LinearSolver;
use epimech::mesh::{self, Triangulation};
use epimech::model::{EpmReport, LoopKind, ModelError, OuterBoundary, Params, Tissue};
use epimech::newton::NewtonOptions;
use epimech::protocol::{build_tissue, newton_options, params};
use epimech::stepping::StepOptions;
use proptest::prelude::*;
use std::collections::BTreeSet;

#[path = "common/tissue_check.rs"]
mod tissue_check;
use tissue_check::{fd_check_off_equilibrium, residual};

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

fn config(rings: usize) -> Config {
    let mut c = Config::default();
    c.tissue.rings = rings;
    c
}

fn options() -> NewtonOptions {
    newton_options(&Config::default())
}

/// A driver of the model API with the solver settings of the program.
struct Drive {
    opts: StepOptions,
    linear: LinearSolver,
    time: f64,
}

impl Drive {
    fn new() -> Self {
        Self {
            opts: StepOptions::new(options(), 5),
            linear: LinearSolver::new(),
            time: 0.0,
        }
    }

    fn steps(&mut self, t: &mut Tissue, n: usize, dt: f64, remodel: bool) -> Vec<EpmReport> {
        let mut reports = Vec::new();
        for _ in 0..n {
            t.step(self.time, dt, &self.opts, &mut self.linear)
                .unwrap_or_else(|e| panic!("step at t = {}: {e}", self.time));
            self.time += dt;
            if remodel {
                let r = t.remodel().expect("remodel");
                if r.flips > 0 && r.intercalations == 0 && !r.closed {
                    reports.extend(r.epm);
                }
            }
        }
        reports
    }
}

fn norm_inf(r: &[f64]) -> f64 {
    r.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn boundary_cells(t: &Tissue, kind: LoopKind) -> Vec<usize> {
    t.loops
        .iter()
        .filter(|l| l.kind == kind)
        .flat_map(|l| l.nodes.clone())
        .collect()
}

/// Cell i's area as its element counts it (to the arc of a free side under the default
/// `material.free_side = "curves"`).
fn cell_area(t: &Tissue, i: usize) -> f64 {
    t.system.cell_area(i)
}

/// Area of an interior cell from the mesh alone: the triangle barycentres around its
/// centre sorted by angle (interior cells are star-shaped about their centre), so that
/// it does not rely on the model's own fan ordering.
fn interior_area_from_mesh(t: &Tissue, i: usize) -> f64 {
    let x = &t.centres;
    let mut corners: Vec<Vector2<f64>> = t
        .mesh
        .triangles()
        .iter()
        .filter(|tr| tr.contains(&i))
        .map(|tr| (x[tr[0]] + x[tr[1]] + x[tr[2]]) / 3.0)
        .collect();
    let c = x[i];
    corners.sort_by(|a, b| {
        let (pa, pb) = (a - c, b - c);
        pa.y.atan2(pa.x).total_cmp(&pb.y.atan2(pb.x))
    });
    polygon_area(&corners)
}

#[test]
fn curved_boundary_cells_start_with_their_target_area() {
    let mut t = build_tissue(&config(5)).unwrap();
    let outer = boundary_cells(&t, LoopKind::Outer);
    let on_loop: BTreeSet<usize> = outer.iter().copied().collect();
    let interior: Vec<f64> = (0..t.centres.len())
        .filter(|i| !on_loop.contains(i))
        .map(|i| interior_area_from_mesh(&t, i))
        .collect();
    let mean = interior.iter().sum::<f64>() / interior.len() as f64;
    let mut worst_outer: f64 = 0.0;
    for &i in &outer {
        let a = cell_area(&t, i);
        let a0 = t.system.cells.elements[i].reference_area;
        worst_outer = worst_outer
            .max((a - mean).abs() / mean)
            .max((a0 - mean).abs() / mean);
    }
    // Ablate from a strained state, so that "keeps its area" is not just "is regular".
    let mut d = Drive::new();
    d.steps(&mut t, 5, 100.0, true);
    let before: Vec<f64> = (0..t.centres.len()).map(|i| cell_area(&t, i)).collect();
    let (centre, radius) = (v(0.0, 0.0), 1.5);
    let kept: Vec<usize> = (0..t.centres.len())
        .filter(|&i| (t.system.x[i] - centre).norm() >= radius)
        .collect();
    t.ablate(centre, radius).unwrap();
    let edge = boundary_cells(&t, LoopKind::Wound);
    let mut worst_wound: f64 = 0.0;
    for &i in &edge {
        let target = before[kept[i]];
        let a0 = t.system.cells.elements[i].reference_area;
        worst_wound = worst_wound
            .max((cell_area(&t, i) - target).abs() / target)
            .max((a0 - target).abs() / target);
    }
    println!(
        "boundary areas: {} outer cells, worst |A − mean interior|/mean = {worst_outer:.2e} \
         (mean {mean:.6}); {} wound-edge cells, worst |A − A_before|/A_before = {worst_wound:.2e}",
        outer.len(),
        edge.len()
    );
    assert!(!outer.is_empty() && !edge.is_empty());
    assert!(worst_outer <= 1e-8, "outer: {worst_outer:e}");
    assert!(worst_wound <= 1e-8, "wound edge: {worst_wound:e}");
}

#[test]
fn initial_tissue_is_at_equilibrium() {
    let mut t = build_tissue(&config(5)).unwrap();
    let b = &t.system;
    let mut worst_bar: f64 = 0.0;
    for g in [&b.nodal, &b.vertex] {
        for (i, bar) in g.elements.iter().enumerate() {
            let p = g.points(i, &b.x);
            let l = bar.length_at(&p);
            worst_bar = worst_bar.max((l - bar.state.rest_length).abs() / l);
        }
    }
    let worst_area = t.max_area_change();
    let r = norm_inf(&residual(&mut t, 0.0));
    // The same residual after moving one interior centre, to show the check can see a
    // force: a stress-free tissue is only at equilibrium where it is.
    t.system.x[0] += v(0.05, -0.03);
    let moved = norm_inf(&residual(&mut t, 0.0));
    println!(
        "initial state: max |l − L|/l = {worst_bar:.1e}, max |A − A0|/A0 = {worst_area:.1e}, \
         ‖R‖∞ = {r:.2e} (after moving a centre by 0.06: {moved:.2e})"
    );
    assert!(worst_bar <= 1e-12 && worst_area <= 1e-8);
    assert!(r <= 1e-9, "‖R‖∞ = {r:e}");
    assert!(moved > 1e3 * r.max(1e-12));
}

#[test]
fn tangent_matches_finite_differences_with_wound_and_boundary_vertices() {
    let mut t = build_tissue(&config(4)).unwrap();
    let mut d = Drive::new();
    d.steps(&mut t, 4, 100.0, true);
    t.ablate(v(0.0, 0.0), 1.5).unwrap();
    d.steps(&mut t, 1, 0.0, false);
    d.steps(&mut t, 6, 5.0, false);
    t.set_purse_contractility(Some(Params::default().purse_string.eps_w));
    d.steps(&mut t, 3, 10.0, true);
    let b = &mut t.system;
    let dofs = b.assembler.dofs();
    let free_centres = (0..b.n_cells)
        .filter(|&n| dofs.equation(n, 0).is_some())
        .count();
    let free_vertices = (b.n_cells..b.x.len())
        .filter(|&n| dofs.equation(n, 0).is_some())
        .count();
    let unknowns = dofs.n_free();
    let dt = 10.0;
    let report = fd_check_off_equilibrium(&mut t, dt);
    println!(
        "FD check at dt = {dt} s on {unknowns} unknowns ({free_centres} free centres, \
         {free_vertices} free boundary vertices): {report}"
    );
    assert!(free_centres > 0 && free_vertices > 0);
    assert!(report.tangent_error <= 1e-6, "{report}");
    // The energy is O(10²), so its central differences carry ~1e-8 of round-off: the
    // gradient is held to what that allows.
    assert!(report.gradient_error <= 1e-4, "{report}");
}

/// Whether segments pq and rs cross or touch (shared endpoints excluded by the caller).
fn segments_meet(p: Vector2<f64>, q: Vector2<f64>, r: Vector2<f64>, s: Vector2<f64>) -> bool {
    let o = |a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>| mesh::orient(&a, &b, &c);
    let (d1, d2) = (o(r, s, p), o(r, s, q));
    let (d3, d4) = (o(p, q, r), o(p, q, s));
    d1 * d2 <= 0.0 && d3 * d4 <= 0.0
}

#[test]
fn ablation_removes_the_circle_and_leaves_a_simple_hole() {
    let mut t = build_tissue(&config(5)).unwrap();
    let (centre, radius) = (v(0.3, -0.2), 1.6);
    let inside = t
        .centres
        .iter()
        .filter(|p| (*p - centre).norm() < radius)
        .count();
    let n0 = t.centres.len();
    let removed = t.ablate(centre, radius).unwrap();
    assert_eq!((removed, t.centres.len()), (inside, n0 - inside));
    assert!(t.centres.iter().all(|p| (p - centre).norm() >= radius));
    let l = t.wound_loop().expect("a wound loop").clone();
    // Closed: consecutive wound-edge cells, the last with the first, share a boundary edge.
    let tris = t.mesh.triangles();
    for k in 0..l.len() {
        let (a, b) = (l.nodes[k], l.nodes[(k + 1) % l.len()]);
        let n = tris
            .iter()
            .filter(|tr| tr.contains(&a) && tr.contains(&b))
            .count();
        assert_eq!(n, 1, "wound edge ({a}, {b}) in {n} triangles");
    }
    let poly: Vec<Vector2<f64>> = l
        .polygon()
        .iter()
        .map(|id| t.system.x[t.system.node_of[id]])
        .collect();
    let n = poly.len();
    let mut crossings = 0;
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let (r, s) = (poly[j], poly[(j + 1) % n]);
            crossings += usize::from(segments_meet(p, q, r, s));
        }
    }
    let area = t.wound_area();
    println!(
        "ablation: {removed} cells removed, {} on the wound edge, {n} wound vertices, \
         {crossings} self-intersections, area {area:.4} (circle {:.4})",
        l.len(),
        std::f64::consts::PI * radius * radius
    );
    assert_eq!(crossings, 0);
    assert!(area > 0.0);
    // The loop runs with the tissue on its left, so the hole is clockwise.
    assert!(polygon_area(&poly) < 0.0);
}

#[test]
fn ablation_rejects_empty_and_edge_circles() {
    let mut t = build_tissue(&config(4)).unwrap();
    let n = t.centres.len();
    let p = v(0.5, 0.29);
    let gap = t
        .centres
        .iter()
        .map(|c| (c - p).norm())
        .fold(f64::MAX, f64::min);
    let outer = t.loops.iter().find(|l| l.kind == LoopKind::Outer).unwrap();
    let edge_cell = t.centres[outer.nodes[0]];
    for (what, centre, radius) in [
        ("no cell", p, 0.5 * gap),
        ("at the edge", edge_cell, 0.5),
        ("over all", v(0.0, 0.0), 100.0),
    ] {
        match t.ablate(centre, radius) {
            Err(e @ ModelError::Wound { .. }) => println!("circle {what}: {e}"),
            other => panic!("circle {what}: expected a wound error, got {other:?}"),
        }
        assert!(t.wound.is_none() && t.centres.len() == n);
    }
}

/// An 8 × 8 square lattice jittered by ±0.03, clamped, at δ = 0: its quadrilaterals are
/// nearly cocircular, so preconditioning flips diagonals here and there.
fn nearly_square_tissue(seed: u64) -> Tissue {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let centres: Vec<Vector2<f64>> = (0..64)
        .map(|k| {
            v((k % 8) as f64, (k / 8) as f64)
                + v(rng.gen_range(-0.03..0.03), rng.gen_range(-0.03..0.03))
        })
        .collect();
    let mut t = tissue_on(centres, true);
    t.params.remodel.delta = 0.0;
    t
}

/// Flip-only remodelling events of a square lattice of cells, jittered, with δ = 0: its
/// quadrilaterals are nearly cocircular, so the contraction of preconditioning flips
/// diagonals here and there, each right after a converged step, i.e. at equilibrium.
fn flip_events(seed: u64) -> Vec<EpmReport> {
    let mut t = nearly_square_tissue(seed);
    let d = &mut Drive::new();
    let mut out = Vec::new();
    // A solve can fail after many flips at once (the model's robustness, not the EPM's
    // concern): the events until then are kept.
    for _ in 0..20 {
        if t.step(d.time, 100.0, &d.opts, &mut d.linear).is_err() {
            break;
        }
        d.time += 100.0;
        match t.remodel() {
            Ok(r) if r.flips > 0 => out.extend(r.epm),
            Ok(_) => {}
            Err(_) => break,
        }
    }
    out
}

#[test]
fn epm_reduces_the_residual_of_flips_at_equilibrium() {
    let mut ratios = Vec::new();
    let mut bars = 0;
    for seed in 1..=8 {
        for e in flip_events(seed) {
            bars += e.bars;
            ratios.push(e.residual_mapped / e.residual_stress_free);
        }
    }
    assert!(!ratios.is_empty(), "no flip happened");
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let better = ratios.iter().filter(|&&r| r < 1.0).count();
    println!(
        "EPM on {} flip events ({bars} new bars): residual mapped/stress-free median {median:.3e}, \
         min {:.3e}, max {:.3e}; smaller in {better}/{}",
        ratios.len(),
        sorted[0],
        sorted[sorted.len() - 1],
        ratios.len()
    );
    assert!(median < 1.0);
    assert_eq!(better, ratios.len(), "ratios {ratios:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10))]

    #[test]
    fn remodel_keeps_a_valid_triangulation(
        moves in prop::collection::vec((-0.2f64..0.2, -0.2f64..0.2), 61),
        delta in prop::sample::select(vec![0.0, 0.2, 1.0]),
    ) {
        let mut t = build_tissue(&config(4)).unwrap();
        let area0 = t.mesh.area(&t.centres);
        // Outer cells are clamped to their boundary vertices; only interior cells move.
        let outer: BTreeSet<usize> = boundary_cells(&t, LoopKind::Outer).into_iter().collect();
        let moves: Vec<(f64, f64)> = moves
            .iter()
            .enumerate()
            .map(|(i, &m)| if outer.contains(&i) { (0.0, 0.0) } else { m })
            .collect();
        for (i, (dx, dy)) in moves.iter().enumerate().take(t.centres.len()) {
            t.system.x[i] += v(*dx, *dy);
        }
        t.params.remodel.delta = delta;
        let n_tri = t.mesh.n_triangles();
        let r = t.remodel().unwrap();
        t.mesh.validate(&t.centres).unwrap();
        let x = &t.centres;
        let worst_tri = t
            .mesh
            .triangles()
            .iter()
            .map(|tr| mesh::signed_area(&x[tr[0]], &x[tr[1]], &x[tr[2]]))
            .fold(f64::MAX, f64::min);
        let worst_cell = (0..t.centres.len()).map(|i| cell_area(&t, i)).fold(f64::MAX, f64::min);
        let moved_area: f64 = {
            let mut u = t.centres.clone();
            for (i, (dx, dy)) in moves.iter().enumerate().take(u.len()) {
                u[i] -= v(*dx, *dy);
            }
            t.mesh.area(&u)
        };
        prop_assert!(worst_tri > 0.0 && worst_cell > 0.0, "tri {worst_tri}, cell {worst_cell}");
        prop_assert_eq!(t.mesh.n_triangles(), n_tri);
        // Flips only re-divide the domain: its area is unchanged at any positions.
        prop_assert!((moved_area - area0).abs() <= 1e-9 * area0, "{moved_area} vs {area0}");
        println!("δ = {delta}: {} flips, min triangle {worst_tri:.3}, min cell {worst_cell:.3}", r.flips);
    }
}

/// Precondition for `pre` × 100 s, ablate, relax at Δt = 0, recoil `recoil` × 5 s, then
/// `closure` × 10 s with the purse string; A(t)/A(t_ab) at each step after ablation.
fn wound_protocol(
    t: &mut Tissue,
    centre: &dyn Fn(&Tissue) -> Vector2<f64>,
    pre: usize,
    recoil: usize,
    closure: usize,
) -> Vec<f64> {
    let mut d = Drive::new();
    d.steps(t, pre, 100.0, true);
    t.ablate(centre(t), 1.5).unwrap();
    d.steps(t, 1, 0.0, false);
    let wound_area_at_ablation = t.wound_area();
    let mut a = vec![1.0];
    for _ in 0..recoil {
        d.steps(t, 1, 5.0, false);
        a.push(t.wound_area() / wound_area_at_ablation);
    }
    t.set_purse_contractility(Some(t.params.purse_string.eps_w));
    for _ in 0..closure {
        d.steps(t, 1, 10.0, true);
        a.push(t.wound_area() / wound_area_at_ablation);
    }
    a
}

fn tissue_on(centres: Vec<Vector2<f64>>, clamped: bool) -> Tissue {
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let mut p = params(&Config::default());
    p.boundary.outer = if clamped {
        OuterBoundary::Clamped
    } else {
        OuterBoundary::Free
    };
    Tissue::new(p, centres, tri).unwrap()
}

#[test]
fn clamped_boundary_recoils_and_free_boundary_does_not() {
    // Below about nine rings the clamped ring is so close to the wound that no viscous
    // opening follows the instantaneous one (see the report).
    let centres = mesh::hex_disc(10, 1.0, 0.0, 1).unwrap();
    let mut peaks = Vec::new();
    for clamped in [true, false] {
        let mut t = tissue_on(centres.clone(), clamped);
        let a = wound_protocol(&mut t, &|_| v(0.0, 0.0), 10, 48, 0);
        let (k, peak) = a
            .iter()
            .enumerate()
            .fold((0, 0.0), |m, (k, &x)| if x > m.1 { (k, x) } else { m });
        println!(
            "{}: peak A/A(t_ab) = {peak:.4} at {} s, A/A(t_ab) at 240 s = {:.4}",
            if clamped { "clamped" } else { "free" },
            5 * k,
            a[a.len() - 1]
        );
        peaks.push(peak);
    }
    assert!(peaks[0] > 1.0, "the clamped wound does not open");
}

#[test]
fn free_boundary_result_does_not_depend_on_the_pinned_dofs() {
    let base = mesh::hex_disc(5, 1.0, 0.1, 3).unwrap();
    let n = base.len();
    let (th, shift) = (0.7f64, v(3.0, -2.0));
    let rot = |p: &Vector2<f64>| {
        v(
            th.cos() * p.x - th.sin() * p.y,
            th.sin() * p.x + th.cos() * p.y,
        ) + shift
    };
    // The wound is centred on the current position of the middle cell: a free tissue
    // contracts towards its pinned cell, so a circle fixed in the plane would cut
    // different cells (see the report).
    let copies: Vec<(&str, Vec<Vector2<f64>>, usize)> = vec![
        ("original", base.clone(), 0),
        ("rotated and translated", base.iter().map(rot).collect(), 0),
        // Reversed numbering: the pinned cells (first outer cell, farthest outer cell)
        // are different cells of the same tissue.
        ("renumbered", base.iter().rev().copied().collect(), n - 1),
    ];
    let mut series = Vec::new();
    for (name, centres, middle) in copies {
        let mut t = tissue_on(centres, false);
        // Recoil only: the free tissue collapses soon after (see the clamped/free test).
        let a = wound_protocol(&mut t, &|t: &Tissue| t.system.x[middle], 3, 24, 0);
        series.push((name, a));
    }
    let reference = &series[0].1;
    for (name, a) in &series[1..] {
        assert_eq!(a.len(), reference.len());
        let worst = a
            .iter()
            .zip(reference)
            .map(|(x, y)| (x - y).abs() / y.abs())
            .fold(0.0, f64::max);
        println!(
            "free boundary, {name}: max relative difference of A(t) = {worst:.2e} over {} steps \
             (A/A(t_ab) at the end {:.4})",
            a.len(),
            a[a.len() - 1]
        );
        assert!(worst <= 1e-6, "{name}: {worst:e}");
    }
}

/// Area pressures (A − A₀)/A₀² of every cell at the current state.
fn area_pressures(t: &Tissue) -> Vec<f64> {
    let b = &t.system;
    (0..b.cells.elements.len())
        .map(|i| {
            let a0 = b.cells.elements[i].reference_area;
            (b.cell_area(i) - a0) / (a0 * a0)
        })
        .collect()
}

/// Flips redraw the polygons of the cells around the flipped edge. With
/// `remodel.area_target = "pressure"` every cell's area pressure is the same after the flip
/// as before it (to round-off); with "keep" some change, which is what made the step after
/// a topology change start far from equilibrium (docs/ROBUSTNESS.md).
#[test]
fn flips_preserve_area_pressures_when_asked() {
    use epimech::model::AreaTarget;
    let mut worst = [0.0f64; 2];
    for (k, target) in [AreaTarget::Pressure, AreaTarget::Keep]
        .into_iter()
        .enumerate()
    {
        let mut t = nearly_square_tissue(7);
        t.params.remodel.area_target = target;
        let d = &mut Drive::new();
        let mut events = 0;
        for _ in 0..20 {
            if t.step(d.time, 100.0, &d.opts, &mut d.linear).is_err() {
                break;
            }
            d.time += 100.0;
            let before = area_pressures(&t);
            let scale = before.iter().fold(1e-6f64, |m, p| m.max(p.abs()));
            match t.remodel() {
                Ok(r) if r.flips > 0 => {
                    events += 1;
                    let after = area_pressures(&t);
                    for (p, q) in before.iter().zip(&after) {
                        worst[k] = worst[k].max((p - q).abs() / scale);
                    }
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
        println!(
            "{target:?}: {events} flip events, worst relative pressure change {:.3e}",
            worst[k]
        );
        // With "keep" the step after the first flips may fail; one event is enough there.
        assert!(events >= 1, "{target:?}: no flip event to test");
    }
    assert!(worst[0] < 1e-9, "pressure mapping: {:.3e}", worst[0]);
    assert!(
        worst[1] > 1e-3,
        "keep: flips did not move any pressure ({:.3e})",
        worst[1]
    );
}
