//! Eq (3) directly, on a free outer edge: a boundary cell whose free side is below the
//! threshold 0.1 (1.5 − δ) of its perimeter leaves the boundary; one above it stays.

use epimech::config::Config;
use epimech::elements::{polygon_area, Vector2};
use epimech::mesh::{self, Triangulation};
use epimech::model::{LoopKind, OuterBoundary, Tissue};
use epimech::protocol::params;

/// A free hexagonal disc of 5 rings whose side cell at (4, √3) is pushed 0.1 inwards, so
/// that it sits in a shallow notch (its closing triangle with its two neighbours is
/// positively oriented), with the boundary vertices of its free side scaled by `shrink`
/// about their centroid. Returns the tissue, the outer loop's index and the cell's place
/// on it.
fn notched(shrink: f64) -> (Tissue, usize, usize) {
    let mut centres = mesh::hex_disc(5, 1.0, 0.0, 1).unwrap();
    let side = Vector2::new(4.0, 3f64.sqrt());
    let cell = centres
        .iter()
        .position(|p| (p - side).norm() < 1e-9)
        .expect("the disc has a side cell at (4, √3)");
    centres[cell] -= 0.1 * Vector2::new(3f64.sqrt() / 2.0, 0.5);
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let mut p = params(&Config::default());
    p.boundary.outer = OuterBoundary::Free;
    p.remodel.delta = 0.0;
    let mut t = Tissue::new(p, centres, tri).unwrap();
    let li = t
        .loops
        .iter()
        .position(|l| l.kind == LoopKind::Outer)
        .unwrap();
    let k = t.loops[li]
        .nodes
        .iter()
        .position(|&n| n == cell)
        .expect("the side cell is on the outer edge");
    let nodes: Vec<usize> = t.loops[li]
        .side(k)
        .iter()
        .map(|id| t.system.node_of[id])
        .collect();
    let mid = nodes.iter().map(|&n| t.system.x[n]).sum::<Vector2<f64>>() / nodes.len() as f64;
    for n in nodes {
        t.system.x[n] = mid + (t.system.x[n] - mid) * shrink;
    }
    // Eq (3) reads the committed state, which remodelling syncs from the positions.
    for (k, id) in t.system.boundary_ids.iter().enumerate() {
        t.boundary_positions
            .insert(*id, t.system.x[t.system.n_cells + k]);
    }
    (t, li, k)
}

/// (l/P of the notched cell, whether it is still on the outer loop after one remodel,
/// how many cells left the loop).
fn after_remodel(shrink: f64) -> (f64, bool, usize) {
    let (mut t, li, k) = notched(shrink);
    let cell = t.loops[li].nodes[k];
    let ratio = t.side_ratio(li, k);
    let before = t.loops[li].len();
    let report = t.remodel().unwrap();
    let l = &t.loops[li];
    println!(
        "free side scaled by {shrink}: l/P = {ratio:.4}, {} intercalation(s), {} flip(s), outer loop {before} → {}",
        report.intercalations,
        report.flips,
        l.len()
    );
    (ratio, l.nodes.contains(&cell), before - l.len())
}

#[test]
fn a_boundary_cell_below_the_threshold_leaves_the_free_edge_and_one_above_stays() {
    let threshold = 0.1 * 1.5;
    let (short, stays_short, removed_short) = after_remodel(0.1);
    assert!(short < threshold, "the shrunk side gives l/P = {short}");
    assert!(!stays_short && removed_short == 1);
    let (long, stays_long, removed_long) = after_remodel(1.0);
    assert!(long > threshold, "the notch's own side gives l/P = {long}");
    assert!(stays_long && removed_long == 0);
}

/// A free 5-ring disc whose side cell at (4, √3) is moved along the side towards its
/// neighbour at (3.5, 3√3/2), to `gap` from it, and 0.1 inwards (so that its closing
/// triangle is positively oriented), with `remodel.short_ring_edge` = `fraction` and
/// δ = 1.4, whose Eq (3) threshold 0.01 no cell of the disc is below. Returns the tissue,
/// the outer loop's index, the two cells and their centres' distance over the smaller
/// of their sizes √A.
fn crowded(gap: f64, fraction: f64) -> (Tissue, usize, [usize; 2], f64) {
    let mut centres = mesh::hex_disc(5, 1.0, 0.0, 1).unwrap();
    let find = |c: &[Vector2<f64>], p: Vector2<f64>| {
        c.iter()
            .position(|q| (q - p).norm() < 1e-9)
            .expect("a lattice cell")
    };
    let (side, next) = (
        Vector2::new(4.0, 3f64.sqrt()),
        Vector2::new(3.5, 1.5 * 3f64.sqrt()),
    );
    let (cell, neighbour) = (find(&centres, side), find(&centres, next));
    let inward = -Vector2::new(3f64.sqrt() / 2.0, 0.5);
    centres[cell] = next + (side - next) * gap + 0.1 * inward;
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    // The thin triangle of the two cells and the interior one is a contact: trim only
    // what is flatter.
    tri.trim_hull(&centres, 20.0).unwrap();
    let mut p = params(&Config::default());
    p.boundary.outer = OuterBoundary::Free;
    p.remodel.delta = 1.4;
    p.remodel.short_ring_edge = fraction;
    let t = Tissue::new(p, centres, tri).unwrap();
    let li = t
        .loops
        .iter()
        .position(|l| l.kind == LoopKind::Outer)
        .unwrap();
    let size = |c: usize| polygon_area(&t.system.cells.points(c, &t.system.x)).sqrt();
    let relative =
        (t.centres[cell] - t.centres[neighbour]).norm() / size(cell).min(size(neighbour));
    (t, li, [cell, neighbour], relative)
}

/// Neither cell's l/P is below Eq (3)'s threshold, so Eq (3) as written keeps both on the
/// edge however close their centres come; under `remodel.short_ring_edge` the one of them
/// with the smaller l/P whose closing triangle is positive leaves once their distance is
/// below that fraction of their size, and not before (docs/MODEL.md §5a).
#[test]
fn a_vanishing_free_edge_sends_one_of_its_cells_inside_and_only_then() {
    let threshold = 0.1 * (1.5 - 1.4);
    for (gap, fraction, leaves) in [(0.1, 0.3, true), (0.1, 0.0, false), (0.6, 0.3, false)] {
        let (mut t, li, pair, relative) = crowded(gap, fraction);
        let on_loop = |t: &Tissue, c: usize| t.loops[li].nodes.contains(&c);
        assert!(pair.iter().all(|&c| on_loop(&t, c)));
        for (k, &n) in t.loops[li].nodes.iter().enumerate() {
            assert!(
                t.side_ratio(li, k) > threshold,
                "cell {n} is below Eq (3)'s threshold"
            );
        }
        let before = t.loops[li].len();
        let report = t.remodel().unwrap();
        let left: Vec<usize> = pair.into_iter().filter(|&c| !on_loop(&t, c)).collect();
        println!(
            "gap {gap}, fraction {fraction}: relative distance {relative:.3}, {} \
             intercalation(s), left the edge: {left:?}",
            report.intercalations
        );
        assert_eq!(relative < fraction, leaves, "relative distance {relative}");
        if leaves {
            assert_eq!((left.len(), report.intercalations), (1, 1));
            assert_eq!(t.loops[li].len(), before - 1);
        } else {
            assert!(left.is_empty() && report.intercalations == 0, "{left:?}");
        }
    }
}

/// The protocol applies the topology rules to the tissue as built before its first step:
/// a free-edge cell already below Eq (3)'s threshold (a corner cell of a segmented image
/// can start at l/P = 0.007, docs/ROBUSTNESS.md, session 8) leaves the edge at t = 0,
/// and one above it stays.
#[test]
fn preconditioning_starts_from_a_tissue_that_obeys_eq3() {
    use epimech::protocol::{setup, Protocol, RecordLog};
    use std::sync::atomic::AtomicBool;
    for (shrink, leaves) in [(0.1, true), (1.0, false)] {
        let (t, li, k) = notched(shrink);
        let cell = t.loops[li].nodes[k];
        let mut c = Config::default();
        c.boundary.outer = OuterBoundary::Free;
        c.protocol.precondition_max = 0.0;
        let mut p = Protocol::new(setup(&c), t);
        p.precondition(&mut RecordLog::default(), &AtomicBool::new(false), &mut 0.0)
            .unwrap();
        let on_edge = p.tissue.loops[li].nodes.contains(&cell);
        assert_eq!(on_edge, !leaves, "free side scaled by {shrink}");
    }
}
