//! `material.free_side` (issue 18 item 1, docs/MODEL.md §2d session 11): a free cell side
//! read as the curve through its vertices, its bars' lengths and its cell's area both, so
//! that one secondary vertex a side gives the answer of many.

#[path = "common/protocol.rs"]
mod common;
#[path = "common/tissue_check.rs"]
mod tissue_check;

use common::{before_first_event, config, simulate, worst_difference, worst_difference_within};
use epimech::assembly::Group;
use epimech::element_system::ElementSystem;
use epimech::elements::Element;
use epimech::elements::{CurveShape, Span, Vector2};
use epimech::fdcheck::{check_element, check_system};
use epimech::linsolve::LinearSolver;
use epimech::model::{BarRole, FarFieldRim, FreeSide};
use epimech::protocol::{build_tissue, newton_options};
use epimech::stepping::StepOptions;
use tissue_check::off_equilibrium;

#[test]
fn curved_free_sides_have_an_exact_tangent() {
    // The ghost rim's rows are affine in the centres (docs/MODEL.md §2b): its tangent too.
    for rim in [FarFieldRim::Follow, FarFieldRim::Ghost] {
        check_curved_sides_tangent(rim);
    }
}

/// The curved free sides' elements and the whole system against finite differences, after
/// ablation with the purse string on, with the far field's rim vertices as `rim` says.
fn check_curved_sides_tangent(rim: FarFieldRim) {
    let mut c = config(5);
    c.boundary.far_field_rim = rim;
    c.material.free_side = FreeSide::Curves;
    // Sides of three and more bars: end bars on one parabola, inner bars on two.
    c.tissue.boundary_arc_vertices = 4.0;
    let mut t = build_tissue(&c).unwrap();
    let opts = StepOptions::new(newton_options(&c), 5);
    let mut linear = LinearSolver::new();
    let mut time = 0.0;
    for dt in [100.0, 100.0, 100.0, 0.0, 5.0, 5.0, 5.0] {
        if dt == 0.0 {
            t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
        }
        t.step(time, dt, &opts, &mut linear).unwrap();
        time += dt;
    }
    t.set_purse_contractility(Some(t.params.purse_string.eps_w));
    t.step(time, 10.0, &opts, &mut linear).unwrap();
    let b = &t.system;
    let arcs: Vec<CurveShape> = b
        .vertex
        .elements
        .iter()
        .zip(&b.vertex_roles)
        .filter(|(_, r)| matches!(r, BarRole::Arc { wound: true, .. }))
        .map(|(bar, _)| bar.shape())
        .collect();
    for shape in [
        CurveShape::Parabola(Span::First),
        CurveShape::Parabola(Span::Second),
        CurveShape::Mean,
    ] {
        assert!(
            arcs.contains(&shape),
            "no wound-edge bar of shape {shape:?}"
        );
    }
    assert!(
        !arcs.contains(&CurveShape::Chord),
        "every wound side has two bars or more"
    );
    // Each curved bar and each cell, at its own points.
    for (group, worst) in [
        ("vertex bars", worst_element(&b.vertex, &b.x)),
        ("cells", worst_element(&b.cells, &b.x)),
    ] {
        println!("{rim:?}, {group}: worst element FD error {worst:.2e}");
        assert!(worst < 1e-6, "{group}: {worst}");
    }
    // The whole system. Its energy is ~10³, so below h ≈ 1e-5 round-off, ∝ 1/h, makes the
    // gradient check's error (2.4e-7 / 1.1e-6 / 3.8e-5 at h = 1e-5 / 1e-6 / 1e-7 here).
    let b = &mut t.system;
    let x = b.x.clone();
    let (assembler, sets) = b.split();
    let mut sys = ElementSystem::new(assembler, &sets, x, 10.0);
    let u = off_equilibrium(&sys.unknowns());
    let report = check_system(&mut sys, &u, 1e-5).unwrap();
    println!("{rim:?}, curved free sides, after ablation with the purse string on: {report}");
    assert!(report.worst() < 1e-6, "{report}");
}

/// The worst FD error of the elements of `group` at positions `x`.
fn worst_element<E: Element>(group: &Group<E>, x: &[Vector2<f64>]) -> f64 {
    (0..group.elements.len())
        .map(|i| {
            let p = group.points(i, x);
            check_element(&group.elements[i], &p, 10.0, 1e-6)
                .unwrap()
                .worst()
        })
        .fold(0.0, f64::max)
}

/// On Fig 6 (e)–(h)'s set (7 rings), where the wound closes through intercalations, α = 1
/// against 8 (session 13, the wound edge at ε_V at ablation). Until the first
/// intercalation the curve is smooth in time, and the difference there is the free
/// sides' geometry: curves 0.0013, chords 0.0197. After it A(t) jumps at each event, and
/// the last intercalation, taken one closure step earlier at α = 8, leaves a pointwise
/// difference of a whole jump (0.032 at closure Δt 10 s, 0.033 at 5 s) that no refinement
/// removes; with event times free to differ by one closure step the whole runs differ by
/// 0.0018 (curves) and 0.020 (chords; docs/MODEL.md §2d session 13).
#[test]
fn curved_free_sides_make_one_secondary_vertex_a_side_converge() {
    let gaps = |side: FreeSide| alpha_gaps(side, FarFieldRim::Follow);
    let (chords, curves) = (gaps(FreeSide::Chords), gaps(FreeSide::Curves));
    println!(
        "α = 1 vs 8 [smooth part, whole run within a step, closure lag in steps]: \
         chords {chords:.4?}, curves {curves:.4?}"
    );
    assert!(curves[0] < 0.005, "{curves:?}");
    assert!(
        curves[0] < 0.25 * chords[0],
        "chords {chords:?}, curves {curves:?}"
    );
    assert!(curves[1] < 0.005, "{curves:?}");
    assert!(
        curves[1] < 0.25 * chords[1],
        "chords {chords:?}, curves {curves:?}"
    );
    assert!(curves[2] <= 1.0 + 1e-9, "{curves:?}");
}

/// The ghost rim (docs/MODEL.md §2b, session 17) moves every rim vertex with one field,
/// so the curved sides converge in α under it as under the followed rim: session 16's
/// ghost, whose secondaries followed one centre each, gave 0.025 within a step here.
#[test]
fn under_the_ghost_rim_curved_free_sides_converge_in_alpha() {
    let curves = alpha_gaps(FreeSide::Curves, FarFieldRim::Ghost);
    println!("ghost rim, curves, α = 1 vs 8: {curves:.4?}");
    assert!(curves[0] < 0.005, "{curves:?}");
    assert!(curves[1] < 0.005, "{curves:?}");
    assert!(curves[2] <= 1.0 + 1e-9, "{curves:?}");
}

/// α = 1 against 8 on the 7-ring closing set: the worst difference before the first
/// event, over the whole run within a closure step, and the closure lag in steps.
fn alpha_gaps(side: FreeSide, rim: FarFieldRim) -> [f64; 3] {
    let run = |alpha: f64| {
        let mut c = config(7);
        c.boundary.far_field_rim = rim;
        c.purse_string.eps_w = 3.0;
        c.remodel.delta = 0.2;
        c.material.free_side = side;
        c.tissue.boundary_arc_vertices = alpha;
        let (s, rows) = simulate(&c);
        assert!(s.closed, "{side:?}, α = {alpha}: {}", s.stop_reason);
        (s.closure_time_s.unwrap(), rows)
    };
    let ((t1, a1), (t8, a8)) = (run(1.0), run(8.0));
    let smooth = worst_difference(before_first_event(&a1), before_first_event(&a8));
    let step = config(7).protocol.closure_dt;
    let whole = worst_difference_within(&a1, &a8, step);
    [smooth, whole, (t1 - t8).abs() / step]
}
