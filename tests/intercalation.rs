//! Eq (3) directly, on a free outer edge: a boundary cell whose free side is below the
//! threshold 0.1 (1.5 − δ) of its perimeter leaves the boundary; one above it stays.

use epimech::config::Config;
use epimech::elements::Vector2;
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
    p.outer = OuterBoundary::Free;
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
        .map(|id| t.built.node_of[id])
        .collect();
    let mid = nodes.iter().map(|&n| t.built.x[n]).sum::<Vector2<f64>>() / nodes.len() as f64;
    for n in nodes {
        t.built.x[n] = mid + (t.built.x[n] - mid) * shrink;
    }
    // Eq (3) reads the committed state, which remodelling syncs from the positions.
    for (k, id) in t.built.boundary_ids.iter().enumerate() {
        t.boundary_positions
            .insert(*id, t.built.x[t.built.n_cells + k]);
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
