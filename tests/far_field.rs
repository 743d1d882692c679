//! The far-field outer boundary (issue 18 item 4, docs/MODEL.md §2b): its moduli against
//! the lattice formulas, equilibrium when it replaces the clamp, and patch-size
//! convergence where the clamp drifts. Every test prints what it measured (`--nocapture`).

#[path = "common/protocol.rs"]
mod common;

use common::{config, relaxed, simulate, worst_difference, worst_difference_within};
use epimech::config::Config;
use epimech::elements::Vector2;
use epimech::model::{
    BarRole, FarFieldLoad, FarFieldModuliFrom, FarFieldRim, LoopKind, Modulus, OuterBoundary,
    SupportKey, VertexKey,
};
use epimech::nodal::nodal_gradient;
use epimech::output::StepRecord;
use epimech::protocol::build_tissue;

/// Relative errors of the nodal and vertex relaxing moduli of a stress-free regular disc
/// against the infinite lattice: μ_D = (√3/4) κ_D for the triangular network of spacing s,
/// μ_V = κ_V / (4√3) for the honeycomb of its triangles' barycentres, with κ = dT/dl the
/// axial stiffness of a stress-free bar under the per-length law, k / (ℓ₀ l). Measured on
/// the part of the patch `from` names.
fn lattice_errors(rings: usize, from: FarFieldModuliFrom) -> (f64, f64, f64) {
    let mut c = config(rings);
    c.boundary.far_field_moduli = from;
    let t = build_tissue(&c).unwrap();
    let m = t.far_field_moduli().unwrap();
    let p = &t.params;
    let ell = p.reference_lengths();
    let (s, sv) = (p.cell_size, p.cell_size / 3f64.sqrt());
    let mu_d = 3f64.sqrt() / 4.0 * p.material.k_d / (ell.nodal * s);
    let mu_v = p.material.k_v / (ell.vertex * sv) / (4.0 * 3f64.sqrt());
    let persistent = m.nodal.persistent.max(m.vertex.persistent);
    println!(
        "{from:?}, {rings} rings: μ_D {:.5} (lattice {mu_d:.5}), μ_V {:.5} (lattice {mu_v:.5}), persistent {persistent:.1e}",
        m.nodal.relaxing, m.vertex.relaxing
    );
    (
        (m.nodal.relaxing - mu_d).abs() / mu_d,
        (m.vertex.relaxing - mu_v).abs() / mu_v,
        persistent / mu_d,
    )
}

#[test]
fn bulk_moduli_of_a_regular_disc_are_the_lattice_formulas_at_any_size() {
    for rings in [3, 6, 10] {
        let (d, v, p) = lattice_errors(rings, FarFieldModuliFrom::Bulk);
        // Every element kept has the bulk's energy density: only round-off is left.
        assert!(d < 1e-9 && v < 1e-9, "{rings} rings: nodal {d}, vertex {v}");
        assert!(p < 1e-9, "a stress-free network has no tension to turn");
    }
}

#[test]
fn whole_patch_moduli_approach_the_lattice_formulas_as_one_over_the_rings() {
    let (d10, v10, p10) = lattice_errors(10, FarFieldModuliFrom::Patch);
    let (d20, v20, p20) = lattice_errors(20, FarFieldModuliFrom::Patch);
    println!("errors: nodal {d10:.4} → {d20:.4}, vertex {v10:.4} → {v20:.4}");
    // The patch's edge lacks bars (nodal) or adds arcs and spokes (vertex): an O(1/rings)
    // error that halves with the rings.
    assert!(d20 < 0.1 && v20 < 0.1, "nodal {d20}, vertex {v20}");
    assert!(d20 < 0.7 * d10 && v20 < 0.7 * v10);
    assert!(d10 > 0.01 && v10 > 0.01, "the rim's error is there to see");
    // A stress-free network has no tension to turn and no area pressure.
    assert!(p10 < 1e-9 && p20 < 1e-9);
}

#[test]
fn bulk_moduli_of_a_disordered_preconditioned_patch_do_not_depend_on_its_size() {
    let moduli = |rings: usize, from: FarFieldModuliFrom| {
        let mut c = config(rings);
        c.tissue.jitter = 0.2;
        c.boundary.far_field_moduli = from;
        let (t, _, _) = relaxed(&c, 5, false);
        let m = t.far_field_moduli().unwrap();
        println!("{from:?}, {rings} rings, jitter 0.2: {m:?}");
        m
    };
    let spread = |a: &Modulus, b: &Modulus| {
        let rel = |x: f64, y: f64| (x - y).abs() / y;
        rel(a.relaxing, b.relaxing).max(rel(a.persistent, b.persistent))
    };
    let (b6, b12) = (
        moduli(6, FarFieldModuliFrom::Bulk),
        moduli(12, FarFieldModuliFrom::Bulk),
    );
    let (p6, p12) = (
        moduli(6, FarFieldModuliFrom::Patch),
        moduli(12, FarFieldModuliFrom::Patch),
    );
    let bulk = spread(&b6.vertex, &b12.vertex).max(spread(&b6.nodal, &b12.nodal));
    let patch = spread(&p6.vertex, &p12.vertex).max(spread(&p6.nodal, &p12.nodal));
    println!("6 against 12 rings: bulk {bulk:.4}, whole patch {patch:.4}");
    assert!(bulk < 0.5 * patch, "bulk {bulk}, whole patch {patch}");
}

#[test]
fn bulk_moduli_refuse_a_patch_without_a_bulk() {
    // A 3 × 3 rectangle: every element reaches a centre of the outer loop.
    let mut c = config(2);
    c.tissue.shape = epimech::config::TissueShape::Rectangle;
    (c.tissue.nx, c.tissue.ny) = (3, 3);
    c.wound.radius = 0.3;
    c.boundary.far_field_moduli = FarFieldModuliFrom::Bulk;
    let t = build_tissue(&c).unwrap();
    let e = t.far_field_moduli().unwrap_err().to_string();
    assert!(
        e.contains("boundary.far_field_moduli") && e.contains("9 cells"),
        "{e}"
    );
    c.boundary.far_field_moduli = FarFieldModuliFrom::Patch;
    assert!(build_tissue(&c).unwrap().far_field_moduli().is_ok());
}

/// Cuts a relaxed 6-ring disc under the far field with rim reading `rim`, and returns the
/// clamp's largest reaction on the rim before and the largest residual after, over every
/// node the supports act on (through the rim's weights, when the rim follows).
fn residual_at_the_supports(rim: FarFieldRim) -> (f64, f64) {
    let mut c = config(6);
    c.boundary.outer = OuterBoundary::FarField;
    c.boundary.far_field_rim = rim;
    let (mut t, _, _) = relaxed(&c, 5, false);
    let outer = t.loops.iter().find(|l| l.kind == LoopKind::Outer).unwrap();
    let rim_nodes = outer.nodes.clone();
    let n_rim = rim_nodes.len() + outer.polygon().len();
    let b = &t.system;
    let before = nodal_gradient(&b.sets(), &b.x, 0.0).unwrap();
    let reaction = rim_nodes
        .iter()
        .map(|&n| before[n].norm())
        .fold(0.0, f64::max);
    t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
    let b = &t.system;
    let followers = t.rim_weights.len();
    match rim {
        FarFieldRim::Free => assert_eq!(followers, 0),
        FarFieldRim::Follow | FarFieldRim::Ghost => {
            assert_eq!(followers, outer_polygon_len(&t))
        }
    }
    assert_eq!(
        b.assembler.dofs().n_free(),
        2 * (b.x.len() - followers),
        "every node is free but the rim vertices that follow"
    );
    assert_eq!(t.far_field.len(), n_rim);
    let after = nodal_gradient(&b.sets(), &b.x, 0.0).unwrap();
    let worst = b
        .support
        .stencils
        .iter()
        .flat_map(|s| s.nodes().to_vec())
        .map(|n| after[n].norm())
        .fold(0.0, f64::max);
    println!("{rim:?}: clamp reaction up to {reaction:.3e}; residual at the supports {worst:.3e}");
    (reaction, worst)
}

fn outer_polygon_len(t: &epimech::model::Tissue) -> usize {
    t.loops
        .iter()
        .find(|l| l.kind == LoopKind::Outer)
        .map_or(0, |l| l.polygon().len())
}

#[test]
fn the_far_field_replaces_the_clamp_in_equilibrium() {
    for rim in [FarFieldRim::Free, FarFieldRim::Follow, FarFieldRim::Ghost] {
        let (reaction, worst) = residual_at_the_supports(rim);
        assert!(
            reaction > 1e-3,
            "the clamp carried no load: the test would be empty"
        );
        assert!(
            worst <= 1e-9 * reaction,
            "{rim:?}: attaching moved the equilibrium: {worst}"
        );
    }
}

fn patch_run(outer: OuterBoundary, rings: usize) -> Vec<StepRecord> {
    patch_run_with(outer, rings, |_| ())
}

fn patch_run_with(outer: OuterBoundary, rings: usize, set: fn(&mut Config)) -> Vec<StepRecord> {
    let mut c: Config = config(rings);
    c.boundary.outer = outer;
    set(&mut c);
    c.protocol.t_end = 1200.0;
    c.protocol.stall_window = 0.0;
    let (s, rows) = simulate(&c);
    let last = rows.last().unwrap();
    println!(
        "{outer:?}, {rings} rings: {} (A/A(t_ab) = {:.4} at {} s)",
        s.stop_reason, last.wound_area_rel, last.time_s
    );
    rows
}

#[test]
fn far_field_answers_do_not_depend_on_the_patch_size_where_the_clamp_does() {
    let far = worst_difference(
        &patch_run(OuterBoundary::FarField, 8),
        &patch_run(OuterBoundary::FarField, 16),
    );
    let clamped = worst_difference(
        &patch_run(OuterBoundary::Clamped, 8),
        &patch_run(OuterBoundary::Clamped, 16),
    );
    println!("8 vs 16 rings, worst |ΔA/A(t_ab)|: far field {far:.4}, clamped {clamped:.4}");
    assert!(far <= 0.03, "far field 8 vs 16 rings: {far}");
    assert!(clamped > 3.0 * far, "clamped {clamped} vs far field {far}");
}

/// Issue 18 item 4 without the purse string (ε_w = ε_V), from 10 rings on: the wound
/// opens for the whole run, through a burst of six intercalations at 820 s on 12, 16, 20
/// and 40 rings. Under the rim that follows its triangle's affine motion 10 rings took it
/// one step earlier (session 13, 10 against 40 rings: 0.171 pointwise at the burst,
/// 0.0073 with event times to within a step); with the ghost rim (session 16, not the
/// default) it takes it in the same step, and 10 against 16 rings holds pointwise
/// (docs/MODEL.md §2b).
#[test]
fn without_the_purse_string_the_far_field_opening_does_not_depend_on_the_patch_size() {
    let no_purse = |c: &mut Config| {
        c.purse_string.eps_w = c.material.eps_v;
        c.protocol.t_end = 1500.0;
        c.boundary.far_field_rim = FarFieldRim::Ghost;
    };
    let small = patch_run_with(OuterBoundary::FarField, 10, no_purse);
    let large = patch_run_with(OuterBoundary::FarField, 16, no_purse);
    let step = config(10).protocol.closure_dt;
    let within = worst_difference_within(&small, &large, step);
    let changes = large.last().unwrap().n_remodel - large[0].n_remodel;
    println!(
        "no purse string, 10 vs 16 rings: {within:.4} with event times to within {step} s, \
         {:.4} pointwise; {changes} topology changes on 16 rings",
        worst_difference(&small, &large)
    );
    assert!(
        changes > 0,
        "no topology change: the burst is not in the run"
    );
    assert!(
        large.last().unwrap().wound_area_rel > 2.0,
        "the wound must open"
    );
    assert!(within <= 0.03, "10 vs 16 rings: {within}");
    let pointwise = worst_difference(&small, &large);
    assert!(pointwise <= 0.03, "10 vs 16 rings, pointwise: {pointwise}");
}

/// (position, load, reaction) of one support.
type RimLoad = (Vector2<f64>, Vector2<f64>, Vector2<f64>);
/// Each support of one rim, in loop order.
type RimLoads = Vec<RimLoad>;

/// A jittered disc after 500 s, cut, with its far field loaded as `load` says.
fn jittered_cut(load: FarFieldLoad) -> epimech::model::Tissue {
    let mut c = config(6);
    c.tissue.jitter = 0.3;
    c.boundary.outer = OuterBoundary::FarField;
    c.boundary.far_field_load = load;
    let (mut t, _, _) = relaxed(&c, 5, false);
    t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
    t
}

#[test]
fn the_traction_load_is_the_reactions_isotropic_part_spread_along_the_rim() {
    let t = jittered_cut(FarFieldLoad::Traction);
    // The same tissue under the default load: its loads are the clamp's reaction
    // (`the_far_field_replaces_the_clamp_in_equilibrium`).
    let reaction = jittered_cut(FarFieldLoad::Reaction).far_field;
    let outer = t.loops.iter().find(|l| l.kind == LoopKind::Outer).unwrap();
    let b = &t.system;
    let rim = |keys: Vec<(SupportKey, Vector2<f64>)>| -> RimLoads {
        keys.into_iter()
            .map(|(key, at)| (at, t.far_field[&key].load, reaction[&key].load))
            .collect()
    };
    let centres = rim(outer
        .nodes
        .iter()
        .map(|&n| (SupportKey::Centre(n), b.x[n]))
        .collect());
    let vertices = rim(outer
        .polygon()
        .iter()
        .map(|&id| (SupportKey::Free(id), t.boundary_vertex_position(&id)))
        .collect());
    for (name, rim) in [("centres", centres), ("vertices", vertices)] {
        let n = rim.len();
        let centroid = rim.iter().map(|r| r.0).sum::<Vector2<f64>>() / n as f64;
        let scale: f64 = rim.iter().map(|r| r.1.norm()).sum();
        let net = rim.iter().map(|r| r.1).sum::<Vector2<f64>>().norm();
        let virial = |f: &dyn Fn(&RimLoad) -> Vector2<f64>| {
            rim.iter().map(|r| f(r).dot(&(r.0 - centroid))).sum::<f64>()
        };
        let (v_load, v_reaction) = (virial(&|r| r.1), virial(&|r| r.2));
        let mut worst_tangential: f64 = 0.0;
        let mut spread = (f64::INFINITY, 0.0f64);
        for k in 0..n {
            let chord = rim[(k + 1) % n].0 - rim[(k + n - 1) % n].0;
            worst_tangential = worst_tangential.max(rim[k].1.dot(&chord).abs() / scale);
            // σ₀ is uniform: each load is σ₀ times half its chord.
            let sigma = rim[k].1.norm() / (0.5 * chord.norm());
            spread = (spread.0.min(sigma), spread.1.max(sigma));
        }
        let reaction_spread = rim
            .iter()
            .map(|r| r.2.norm())
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), f| {
                (lo.min(f), hi.max(f))
            });
        println!(
            "{name}: {n} supports, net load {net:.2e}, virial {v_load:.6} (reaction {v_reaction:.6}), \
             σ₀ {:.5}–{:.5}, reaction magnitudes {:.3}–{:.3}",
            spread.0, spread.1, reaction_spread.0, reaction_spread.1
        );
        assert!(v_reaction > 0.0, "{name}: the rim is not in tension");
        assert!(net <= 1e-12 * scale, "{name}: net load {net}");
        assert!((v_load - v_reaction).abs() <= 1e-10 * v_reaction.abs());
        assert!(
            worst_tangential <= 1e-12,
            "{name}: tangential {worst_tangential}"
        );
        assert!(
            spread.1 - spread.0 <= 1e-10 * spread.1,
            "{name}: σ₀ {spread:?}"
        );
        // The jittered rim's reaction is uneven: the test is not a comparison with itself.
        assert!(reaction_spread.1 > 1.5 * reaction_spread.0);
    }
}

/// The rim's followed vertices keep the regular disc's six-fold symmetry: after ablation
/// the six symmetric wound-edge cells have one l/P (Eq 3) to round-off. With the
/// follower's triangle picked by round-off where a vertex is equidistant from two, they
/// differed by 6e-6, enough to split six symmetric GDT flips over three steps on 10 rings
/// (docs/MODEL.md §2b, session 11).
#[test]
fn the_followed_rim_keeps_the_lattices_symmetry() {
    for rim in [FarFieldRim::Follow, FarFieldRim::Ghost] {
        six_symmetric_cells_have_one_side_ratio(rim);
    }
}

fn six_symmetric_cells_have_one_side_ratio(rim: FarFieldRim) {
    let mut c = config(10);
    c.boundary.far_field_rim = rim;
    let (mut t, opts, mut linear) = relaxed(&c, 5, false);
    t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
    let step = epimech::stepping::StepOptions::new(opts, 5);
    t.step(500.0, 0.0, &step, &mut linear).unwrap();
    let li = t
        .loops
        .iter()
        .position(|l| l.kind == LoopKind::Wound)
        .unwrap();
    let mut ratios: Vec<f64> = (0..t.loops[li].len())
        .map(|k| t.side_ratio(li, k))
        .collect();
    ratios.sort_by(f64::total_cmp);
    assert_eq!(ratios.len(), 12, "a ring of 12 cells around the wound");
    for class in ratios.chunks(6) {
        let spread = (class[5] - class[0]) / class[0];
        println!(
            "{rim:?}: six symmetric cells: l/P {:.9}, spread {spread:.1e}",
            class[0]
        );
        assert!(spread < 1e-9, "{rim:?}: {class:?}");
    }
}

/// The wound edge's new bars (spokes and free sides) start at the junctions' strain ε_V
/// under every outer boundary (docs/MODEL.md §7). Attaching the far field rebuilds the
/// groups from the keyed state; until session 13 that state lacked the new bars' states,
/// so under the far field they started stress-free (strain 0).
#[test]
fn new_wound_edge_bars_start_at_the_junctions_strain_under_every_outer_boundary() {
    for outer in [OuterBoundary::Clamped, OuterBoundary::FarField] {
        let mut c = config(6);
        c.boundary.outer = outer;
        let (mut t, _, _) = relaxed(&c, 5, false);
        t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
        let b = &t.system;
        let eps_v = c.material.eps_v;
        let wound = t.loops.iter().find(|l| l.kind == LoopKind::Wound).unwrap();
        let wound_ids = wound.polygon();
        let on_wound = |k: &VertexKey| matches!(k, VertexKey::Free(id) if wound_ids.contains(id));
        let mut checked = 0;
        for (i, role) in b.vertex_roles.iter().enumerate() {
            let (ka, kb) = &b.vertex_keys[i];
            let on_wound_edge = match role {
                BarRole::Arc { wound, .. } => *wound,
                BarRole::Spoke => on_wound(ka) || on_wound(kb),
                BarRole::Interior => false,
            };
            if !on_wound_edge {
                continue;
            }
            let bar = &b.vertex.elements[i];
            let strain = bar.length_at(&b.vertex.points(i, &b.x)) / bar.state.rest_length - 1.0;
            assert!(
                (strain - eps_v).abs() < 1e-9,
                "{outer:?}: wound-edge bar {i} ({role:?}) starts at strain {strain}, not ε_V = {eps_v}"
            );
            checked += 1;
        }
        println!("{outer:?}: {checked} wound-edge bars at ε_V");
        assert!(
            checked >= 24,
            "{outer:?}: only {checked} wound-edge bars found"
        );
    }
}
