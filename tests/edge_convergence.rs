//! The converged model (issue 18): answers that do not depend on how the wound edge is cut
//! into bars, free sides whose bars stay comparable, and Eq (3) without an outward jump.
//! Every test prints what it measured (`--nocapture`).

#[path = "common/protocol.rs"]
mod common;

use common::{config, simulate, worst_difference};
use epimech::config::Config;
use epimech::linsolve::LinearSolver;
use epimech::mesh::{self, Triangulation};
use epimech::model::{BarEnergy, BarRole, IntercalationVertex, Tissue};
use epimech::output::StepRecord;
use epimech::protocol::{newton_options, params, run, Observer};
use epimech::stepping::StepOptions;
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

/// Fig 6 (e)–(h) of the paper, (k_D, k_V, ε_w, δ) = (0.2, 2.0, 3.0, 0.2): a wound that
/// closes through intercalations, on a 7-ring disc.
fn closing(rings: usize) -> Config {
    let mut c = config(rings);
    c.purse_string.eps_w = 3.0;
    c.remodel.delta = 0.2;
    c
}

#[test]
fn closure_time_does_not_depend_on_the_bars_per_side() {
    let mut times = Vec::new();
    for alpha in [1.0, 4.0] {
        let mut c = closing(7);
        c.tissue.boundary_arc_vertices = alpha;
        let (s, _) = simulate(&c);
        println!("α = {alpha}: {} at {:?} s", s.stop_reason, s.closure_time_s);
        times.push(s.closure_time_s.expect("the wound closes"));
    }
    let rel = (times[0] - times[1]).abs() / times[1];
    println!("closure time α = 1 vs 4: {:.2} %", 100.0 * rel);
    assert!(rel <= 0.03, "closure times {times:?} differ by {rel:.3}");
}

/// Under Eq (7) per bar the same two runs differ by far more: the measurement that the
/// test above guards against.
#[test]
fn per_bar_reading_depends_on_the_bars_per_side() {
    let mut peaks = Vec::new();
    for alpha in [1.0, 4.0] {
        let mut c = config(7);
        c.material.bar_energy = BarEnergy::PerBar;
        c.tissue.boundary_arc_vertices = alpha;
        c.protocol.t_end = 240.0;
        let (s, rows) = simulate(&c);
        let late = rows.last().map(|r| r.wound_area_rel).unwrap_or(f64::NAN);
        println!(
            "per bar, α = {alpha}: A(240 s)/A(t_ab) = {late:.4} ({})",
            s.stop_reason
        );
        peaks.push(late);
    }
    let mut per_length = Vec::new();
    for alpha in [1.0, 4.0] {
        let mut c = config(7);
        c.tissue.boundary_arc_vertices = alpha;
        c.protocol.t_end = 240.0;
        let (_, rows) = simulate(&c);
        per_length.push(rows.last().map(|r| r.wound_area_rel).unwrap_or(f64::NAN));
    }
    println!("per length: A(240 s)/A(t_ab) = {per_length:.4?}");
    let (d_bar, d_line) = (
        (peaks[0] - peaks[1]).abs(),
        (per_length[0] - per_length[1]).abs(),
    );
    assert!(d_line <= 0.03, "per length: {per_length:?}");
    assert!(
        d_bar > 3.0 * d_line,
        "per bar {peaks:?} vs per length {per_length:?}"
    );
}

/// Records the worst length ratio of the arc bars on any one free side of the wound.
struct SideRatios {
    worst: f64,
}

impl Observer for SideRatios {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        if r.phase == "precondition" {
            return Ok(());
        }
        let b = &t.system;
        let mut sides: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
        for (i, role) in b.vertex_roles.iter().enumerate() {
            if let BarRole::Arc { wound: true, cell } = *role {
                let p = b.vertex.points(i, &b.x);
                let length = b.vertex.elements[i].length_at(&p);
                sides.entry(cell).or_default().push(length);
            }
        }
        for lengths in sides.values().filter(|l| l.len() > 1) {
            let (lo, hi) = lengths
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
                    (lo.min(l), hi.max(l))
                });
            self.worst = self.worst.max(hi / lo);
        }
        Ok(())
    }
}

/// With intercalation off (δ = 1.49: Eq (3)'s threshold 0.001 P) the two bars of each free
/// side of a radius-2.5 wound stay within a factor 2 of each other for 2 h. Under Eq (7)
/// per bar one of them collapses (docs/MODEL.md §2a).
#[test]
fn series_bars_on_a_free_side_stay_comparable() {
    let mut c = config(8);
    c.wound.radius = 2.5;
    c.remodel.delta = 1.49;
    c.protocol.t_end = 7200.0;
    c.protocol.closure_dt = 20.0;
    // The whole 2 h, even once the wound has stalled open.
    c.protocol.stall_window = 0.0;
    let mut obs = SideRatios { worst: 1.0 };
    let s = run(&c, &mut obs, &AtomicBool::new(false)).expect("run");
    println!(
        "{}: worst length ratio of two bars on one side {:.3}",
        s.stop_reason, obs.worst
    );
    assert!(s.completed, "{}", s.stop_reason);
    assert!(obs.worst < 2.0, "worst ratio {}", obs.worst);
}

/// Drives a Fig 6 (e)-like tissue through the protocol by hand and returns, for every
/// intercalation of Eq (3), the change of the wound's area and perimeter in that event as
/// fractions of A(t_ab) and of the perimeter before.
fn intercalation_jumps(vertex: IntercalationVertex, alpha: f64) -> Vec<(f64, f64)> {
    let mut c = closing(7);
    c.tissue.boundary_arc_vertices = alpha;
    let mut p = params(&c);
    p.remodel.intercalation_vertex = vertex;
    let centres = mesh::hex_disc(7, 1.0, 0.0, 1).unwrap();
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let mut t = Tissue::new(p, centres, tri).unwrap();
    let opts = newton_options(&c);
    let mut lin = LinearSolver::new();
    let mut time = 0.0;
    let mut step = |t: &mut Tissue, dt: f64| {
        t.step(time, dt, &StepOptions::new(opts.clone(), 5), &mut lin)
            .expect("step");
        time += dt;
    };
    for _ in 0..30 {
        step(&mut t, 100.0);
        t.remodel().expect("remodel");
    }
    t.ablate(epimech::elements::Vector2::new(0.0, 0.0), 1.5)
        .unwrap();
    step(&mut t, 0.0);
    let wound_area_at_ablation = t.wound_area();
    for _ in 0..48 {
        step(&mut t, 5.0);
    }
    t.set_purse_contractility(Some(t.params.purse_string.eps_w));
    let mut jumps = Vec::new();
    for _ in 0..90 {
        if t.wound_loop().is_none() {
            break;
        }
        step(&mut t, 10.0);
        let (a, perim) = (t.wound_area(), wound_perimeter(&t));
        let r = t.remodel().expect("remodel");
        if r.intercalations > 0 && t.wound_loop().is_some() {
            jumps.push((
                (t.wound_area() - a) / wound_area_at_ablation,
                wound_perimeter(&t) / perim - 1.0,
            ));
        }
    }
    jumps
}

fn wound_perimeter(t: &Tissue) -> f64 {
    let Some(l) = t.wound_loop() else { return 0.0 };
    let b = &t.system;
    let pts: Vec<_> = l.polygon().iter().map(|id| b.x[b.node_of[id]]).collect();
    (0..pts.len())
        .map(|i| (pts[(i + 1) % pts.len()] - pts[i]).norm())
        .sum()
}

fn worst_jumps(j: &[(f64, f64)]) -> (f64, f64) {
    j.iter().fold(
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
        |(a, p), &(da, dp)| (a.max(da), p.max(dp)),
    )
}

/// (largest area jump / A(t_ab), largest relative perimeter jump) of the default
/// placement (halfway along the leaving side), with the reflection of Appendix A printed
/// beside it.
fn default_placement_jumps(alpha: f64) -> (f64, f64) {
    let refl = intercalation_jumps(IntercalationVertex::Reflection, alpha);
    let mid = intercalation_jumps(IntercalationVertex::SideMidpoint, alpha);
    let (wr, wm) = (worst_jumps(&refl), worst_jumps(&mid));
    println!(
        "α = {alpha}: largest increase of wound area / A(t_ab) and relative increase of its \
         perimeter in one event: reflection ({} events) {:.4} / {:.4}; side midpoint ({} \
         events) {:.4} / {:.4}",
        refl.len(),
        wr.0,
        wr.1,
        mid.len(),
        wm.0,
        wm.1
    );
    assert!(!mid.is_empty(), "no intercalation to measure");
    wm
}

/// The outward jump measured on main 5d85ed4 (α = 4: wound perimeter 5.7 → 7.8 and
/// A 0.25 → 0.79 in one event) came with Eq (7) per bar and `area_target = "keep"`. With
/// the default placement no event enlarges the wound by more than 2 % of A(t_ab).
#[test]
fn eq3_does_not_enlarge_the_wound() {
    for alpha in [1.0, 4.0] {
        let (area, _) = default_placement_jumps(alpha);
        assert!(area <= 0.02, "area jump {area}");
    }
}

/// The perimeter half of issue 18 item 3: no event lengthens the wound's edge by more than
/// 2 %. Under the session-4 reading a side folded behind the new boundary edge fell back to
/// Appendix A's reflected barycentre and lengthened the edge by 4.4 % in one event at α = 4;
/// mirroring the side's midpoint across that edge instead keeps every event at or below
/// −0.3 % (docs/MODEL.md §5).
#[test]
fn eq3_does_not_lengthen_the_wound_edge() {
    for alpha in [1.0, 4.0] {
        let (_, perimeter) = default_placement_jumps(alpha);
        assert!(perimeter <= 0.02, "perimeter jump {perimeter}");
    }
}

/// Issue 18 item 1 at the intercalations (docs/MODEL.md §2d, session 9): with the joined
/// free sides kept, each Eq (3) event's elastic response grows with the bars per side, and
/// α = 8 and 16 differ by 0.0052 on this closing set; with the sides redressed (their
/// vertices on the arc that keeps each cell's area, their bars at the line's strain) the
/// event converges: 0.0014.
#[test]
fn redressed_joined_sides_make_the_intercalations_converge_in_alpha() {
    use epimech::model::JoinedSides;
    let gap = |sides: JoinedSides| {
        let run = |alpha: f64| {
            let mut c = closing(7);
            c.tissue.boundary_arc_vertices = alpha;
            c.remodel.joined_sides = sides;
            // Session 9's measurement, on chords: with curved sides "kept" stops at 720 s
            // at α = 8 (docs/MODEL.md §2d, session 11).
            c.material.free_side = epimech::model::FreeSide::Chords;
            let (s, rows) = simulate(&c);
            assert!(s.closed, "{sides:?}, α = {alpha}: {}", s.stop_reason);
            rows
        };
        worst_difference(&run(8.0), &run(16.0))
    };
    let (kept, redressed) = (gap(JoinedSides::Kept), gap(JoinedSides::Redressed));
    println!("α = 8 vs 16, worst |ΔA/A(t_ab)|: kept {kept:.4}, redressed {redressed:.4}");
    assert!(redressed < 0.003, "{redressed}");
    assert!(redressed < 0.5 * kept, "kept {kept}, redressed {redressed}");
}
