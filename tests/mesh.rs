//! Cell-centre mesh: generation, graded Delaunay, ablation and boundary closure.
//! Run with `--nocapture` to see the measured figures.

use epimech::elements::Vector2;
use epimech::mesh::{
    hex_disc, hex_rectangle, parse_centres_csv, polygon_signed_area, read_centres_csv, MeshError,
    Triangulation,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;

type P = Vector2<f64>;

fn disc(rings: usize, jitter: f64, seed: u64) -> (Vec<P>, Triangulation) {
    let p = hex_disc(rings, 1.0, jitter, seed).unwrap();
    let mut t = Triangulation::delaunay(&p).unwrap();
    t.trim_hull(&p, 5.0).unwrap();
    (p, t)
}

fn edge_set(t: &Triangulation) -> BTreeSet<(usize, usize)> {
    t.edges().into_iter().collect()
}

/// Shear plus random displacement, halved until the mesh stays untangled: a stand-in
/// for the motion of one time step.
fn deform(p: &[P], t: &Triangulation, shear: f64, amp: f64, seed: u64) -> Vec<P> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d: Vec<P> = p
        .iter()
        .map(|_| P::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)))
        .collect();
    let mut a = amp;
    loop {
        let q: Vec<P> = p
            .iter()
            .zip(&d)
            .map(|(x, dx)| P::new(x.x + shear * x.y, x.y) + dx * a)
            .collect();
        if t.validate(&q).is_ok() || a < 1e-6 {
            return q;
        }
        a *= 0.5;
    }
}

#[test]
fn gdt_delta_zero_recovers_spade_delaunay() {
    let n_sets = 50;
    let mut identical = 0;
    let (mut agree, mut total) = (0usize, 0usize);
    let mut scrambled_edges = 0;
    for set in 0..n_sets {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + set);
        let p: Vec<P> = (0..80)
            .map(|_| P::new(rng.gen::<f64>(), rng.gen::<f64>()))
            .collect();
        let reference = Triangulation::delaunay(&p).unwrap();
        let want = edge_set(&reference);
        // Scramble: flip a random selection of convex interior edges, repeatedly.
        let mut t = reference.clone();
        for _ in 0..3 {
            for (a, b) in t.edges() {
                if rng.gen_bool(0.3) && t.is_interior_edge(a, b) {
                    let _ = t.flip_edge(&p, a, b);
                }
            }
        }
        t.validate(&p).unwrap();
        let before = edge_set(&t);
        scrambled_edges += want.difference(&before).count();
        assert_ne!(before, want, "set {set}: scrambling changed nothing");
        let flips = t.gdt(&p, 0.0).unwrap();
        assert!(!flips.is_empty());
        t.validate(&p).unwrap();
        let got = edge_set(&t);
        agree += want.intersection(&got).count();
        total += want.len();
        if got == want {
            identical += 1;
        }
    }
    println!(
        "δ=0 GDT vs spade Delaunay: {identical}/{n_sets} sets identical, edge agreement \
         {agree}/{total} = {:.4} ({scrambled_edges} edges scrambled in total)",
        agree as f64 / total as f64
    );
    assert_eq!(identical, n_sets);
}

#[test]
fn raising_delta_restricts_flips() {
    let deltas = [0.0, 0.5, 1.0, 2.0];
    let n_seeds = 10;
    let mut sum_aspect = [0.0; 4];
    let mut sum_flips = [0usize; 4];
    let mut start_aspect = 0.0;
    println!("seed  start-aspect  | mean aspect (flips) for δ = {deltas:?}");
    for seed in 0..n_seeds {
        let (p, t) = disc(6, 0.2, seed);
        let q = deform(&p, &t, 0.6, 0.15, 77 + seed);
        t.validate(&q).unwrap();
        let a0 = t.mean_aspect_ratio(&q);
        start_aspect += a0;
        let mut line = format!("{seed:4}  {a0:12.4}  |");
        for (k, &delta) in deltas.iter().enumerate() {
            let mut tk = t.clone();
            let flips = tk.gdt(&q, delta).unwrap();
            tk.validate(&q).unwrap();
            let a = tk.mean_aspect_ratio(&q);
            sum_aspect[k] += a;
            sum_flips[k] += flips.len();
            line += &format!(" {a:8.4} ({:3})", flips.len());
        }
        println!("{line}");
    }
    let n = n_seeds as f64;
    println!(
        "mean over {n_seeds} sheared discs (start mean aspect {:.4}):",
        start_aspect / n
    );
    for k in 0..4 {
        println!(
            "  δ = {:3}: mean aspect ratio {:.4}, flips per mesh {:.1}",
            deltas[k],
            sum_aspect[k] / n,
            sum_flips[k] as f64 / n
        );
    }
    for k in 1..4 {
        assert!(
            sum_aspect[k] >= sum_aspect[k - 1] - 1e-12,
            "mean aspect fell from δ={} to δ={}",
            deltas[k - 1],
            deltas[k]
        );
        assert!(sum_flips[k] <= sum_flips[k - 1]);
    }
    // The restriction must bite: δ = 2 keeps clearly more elongated triangles.
    assert!(sum_flips[3] < sum_flips[0]);
    assert!(sum_aspect[3] > sum_aspect[0]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn gdt_keeps_mesh_valid(
        rings in 2usize..=5,
        jitter in 0.0f64..0.45,
        seed in 0u64..1000,
        shear in -0.8f64..0.8,
        amp in 0.0f64..0.3,
        delta in prop_oneof![Just(0.0), 0.0f64..2.5],
    ) {
        let (p, t) = disc(rings, jitter, seed);
        prop_assert!(t.validate(&p).is_ok());
        let q = deform(&p, &t, shear, amp, seed + 1);
        prop_assume!(t.validate(&q).is_ok());
        let mut g = t.clone();
        let flips = g.gdt(&q, delta).unwrap();
        prop_assert!(g.validate(&q).is_ok(), "{:?}", g.validate(&q));
        for tri in &g.triangles {
            let [a, b, c] = tri.map(|i| q[i]);
            prop_assert!((b - a).perp(&(c - a)) > 0.0);
        }
        // Flips keep the node set, edge count and boundary.
        prop_assert_eq!(g.edges().len(), t.edges().len());
        prop_assert_eq!(g.boundary_loops().unwrap(), t.boundary_loops().unwrap());
        prop_assert!((g.area(&q) - t.area(&q)).abs() < 1e-9 * t.area(&q));
        for f in &flips {
            prop_assert!(f.removed.0 < f.removed.1 && f.added.0 < f.added.1);
        }
        // A second run at the same δ finds nothing to do.
        prop_assert!(g.gdt(&q, delta).unwrap().is_empty());
    }
}

#[test]
fn hex_disc_counts_and_determinism() {
    for r in 1..=7 {
        assert_eq!(hex_disc(r, 1.0, 0.1, 0).unwrap().len(), 1 + 3 * r * (r + 1));
    }
    assert_eq!(hex_rectangle(7, 5, 1.0, 0.2, 3).unwrap().len(), 35);
    let a = hex_disc(4, 2.0, 0.3, 42).unwrap();
    assert_eq!(a, hex_disc(4, 2.0, 0.3, 42).unwrap());
    assert_ne!(a, hex_disc(4, 2.0, 0.3, 43).unwrap());
    assert!(matches!(
        hex_disc(0, 1.0, 0.1, 0),
        Err(MeshError::InvalidParameter { name: "rings", .. })
    ));
    for bad in [0.5, -0.1, f64::NAN] {
        assert!(matches!(
            hex_disc(2, 1.0, bad, 0),
            Err(MeshError::InvalidParameter { name: "jitter", .. })
        ));
    }
    for bad in [0.0, -1.0, f64::INFINITY] {
        assert!(matches!(
            hex_disc(2, bad, 0.1, 0),
            Err(MeshError::InvalidParameter {
                name: "cell_size",
                ..
            })
        ));
    }
}

fn csv_err(text: &str) -> String {
    parse_centres_csv(text.as_bytes(), "c.csv")
        .unwrap_err()
        .to_string()
}

#[test]
fn csv_reading_and_errors_name_the_line() {
    let ok = parse_centres_csv("x,y\n0,0\n1.5, 2\n-1,3e-1\n".as_bytes(), "c.csv").unwrap();
    assert_eq!(
        ok,
        vec![P::new(0.0, 0.0), P::new(1.5, 2.0), P::new(-1.0, 0.3)]
    );
    let e = csv_err("x,y\n0,0\n1,abc\n");
    assert!(e.contains("line 3") && e.contains("abc"), "{e}");
    let e = csv_err("x,y\n0,0\n1,1\nNaN,2\n");
    assert!(e.contains("line 4") && e.contains("not finite"), "{e}");
    let e = csv_err("x,y\n0,0\n1,1\n2,2\n1,1\n");
    assert!(e.contains("line 5") && e.contains("line 3"), "{e}");
    let e = csv_err("x,y\n0,0\n1,2,3\n");
    assert!(e.contains("line 3") && e.contains("2 fields"), "{e}");
    let e = csv_err("a,b\n0,0\n");
    assert!(e.contains("header") && e.contains("a,b"), "{e}");
    assert!(csv_err("x,y\n").contains("no cell centres"));

    let dir = std::env::temp_dir().join(format!("epimech-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("centres.csv");
    std::fs::write(&path, "x,y\n0,0\n1,0\n0,1\n").unwrap();
    assert_eq!(read_centres_csv(&path).unwrap().len(), 3);
    let missing = read_centres_csv(dir.join("missing.csv")).unwrap_err();
    assert!(missing.to_string().contains("missing.csv"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fans_interior_and_boundary() {
    let (p, t) = disc(4, 0.2, 5);
    let adj = t.adjacency().unwrap();
    let outer = adj.boundary_loops().remove(0);
    assert!(polygon_signed_area(&p, &outer) > 0.0, "outer loop is CCW");
    for v in 0..t.n_nodes {
        let fan = adj.fan(v).unwrap();
        // Every fan triangle is (v, neighbours[i], neighbours[i+1]) in CCW order.
        let m = fan.neighbours.len();
        for (i, &tr) in fan.triangles.iter().enumerate() {
            let want = [v, fan.neighbours[i], fan.neighbours[(i + 1) % m]];
            let tri = t.triangles[tr];
            let r = tri.iter().position(|&x| x == v).unwrap();
            assert_eq!([tri[r], tri[(r + 1) % 3], tri[(r + 2) % 3]], want);
        }
        if let Some(k) = outer.iter().position(|&x| x == v) {
            let n = outer.len();
            assert!(!fan.closed);
            assert_eq!(fan.first_neighbour, outer[(k + 1) % n]);
            assert_eq!(fan.last_neighbour, outer[(k + n - 1) % n]);
            assert_eq!(fan.neighbours.len(), fan.triangles.len() + 1);
        } else {
            assert!(fan.closed);
            assert_eq!(fan.first_neighbour, fan.last_neighbour);
            assert_eq!(fan.neighbours.len(), fan.triangles.len());
        }
    }
    assert_eq!(adj.fan(0).unwrap().triangles.len(), 6);
}

#[test]
fn validate_reports_broken_meshes() {
    let p = vec![
        P::new(0.0, 0.0),
        P::new(1.0, 0.0),
        P::new(0.0, 1.0),
        P::new(-1.0, 0.0),
        P::new(0.0, -1.0),
        P::new(5.0, 5.0),
        P::new(6.0, 5.0),
        P::new(5.0, 6.0),
    ];
    let bowtie = Triangulation::from_triangles(8, vec![[0, 1, 2], [0, 3, 4]], &p).unwrap();
    assert!(matches!(
        bowtie.validate(&p),
        Err(MeshError::NonManifold { node: 0, .. })
    ));
    let apart = Triangulation::from_triangles(8, vec![[0, 1, 2], [5, 6, 7]], &p).unwrap();
    assert!(matches!(
        apart.validate(&p),
        Err(MeshError::IsolatedNode { .. })
    ));
    let three = Triangulation::from_triangles(8, vec![[0, 1, 2], [0, 2, 1], [0, 1, 4]], &p);
    assert!(matches!(
        three,
        Err(MeshError::EdgeOverShared { count: 3, .. })
    ));
    let q = &p[..3];
    let good = Triangulation::from_triangles(3, vec![[0, 2, 1]], q).unwrap();
    assert_eq!(good.triangles, vec![[0, 1, 2]], "re-oriented CCW");
    let flipped = [q[0], q[2], q[1]];
    let e = good.validate(&flipped).unwrap_err();
    assert!(
        matches!(e, MeshError::NonPositiveArea { triangle: 0, .. }),
        "{e}"
    );
    let two = Triangulation {
        n_nodes: 6,
        triangles: vec![[0, 1, 2], [3, 4, 5]],
    };
    let p2 = [p[0], p[1], p[2], p[5], p[6], p[7]];
    assert!(matches!(
        two.validate(&p2),
        Err(MeshError::Disconnected { pieces: 2 })
    ));
}

/// Disc of 6 rings with the 7 central cells ablated.
fn wounded() -> (Vec<P>, Triangulation, Vec<Option<usize>>) {
    let (p, t) = disc(6, 0.2, 1);
    let remove: Vec<bool> = p.iter().map(|x| x.norm() < 1.3).collect();
    assert_eq!(remove.iter().filter(|&&r| r).count(), 7);
    let (w, map) = t.remove_nodes(&p, &remove).unwrap();
    let q: Vec<P> = (0..p.len()).filter(|&i| !remove[i]).map(|i| p[i]).collect();
    (q, w, map)
}

#[test]
fn ablation_leaves_clockwise_interior_hole() {
    let (q, w, map) = wounded();
    assert_eq!(w.n_nodes, 127 - 7);
    assert_eq!(map.iter().filter(|m| m.is_none()).count(), 7);
    assert_eq!(map[7], Some(0), "kept nodes keep their order");
    w.validate(&q).unwrap();
    let loops = w.boundary_loops().unwrap();
    assert_eq!(loops.len(), 2);
    let oi = Triangulation::outer_loop_index(&q, &loops).unwrap();
    let (outer, hole) = (&loops[oi], &loops[1 - oi]);
    assert!(polygon_signed_area(&q, outer) > 0.0);
    assert!(
        polygon_signed_area(&q, hole) < 0.0,
        "hole loop is clockwise"
    );
    assert_eq!(hole.len(), 12, "the ring-2 cells line the wound");
    assert!(hole.iter().all(|v| !outer.contains(v)));
    assert!(hole.iter().all(|&v| q[v].norm() < 2.3));
    // The hole area is enclosed by the outer polygon minus the triangles.
    let gap = polygon_signed_area(&q, outer) - w.area(&q);
    assert!((gap + polygon_signed_area(&q, hole)).abs() < 1e-9);
}

#[test]
fn ablation_errors() {
    let (p, t) = disc(5, 0.2, 2);
    let n = p.len();
    assert!(matches!(
        t.remove_nodes(&p, &vec![false; n]),
        Err(MeshError::NothingRemoved)
    ));
    assert!(matches!(
        t.remove_nodes(&p, &[true]),
        Err(MeshError::MaskLength { .. })
    ));
    let outer = t.boundary_loops().unwrap().remove(0);
    let mut m = vec![false; n];
    m[outer[0]] = true;
    let e = t.remove_nodes(&p, &m).unwrap_err();
    assert!(matches!(e, MeshError::WoundReachesEdge { .. }), "{e}");
    // A node one ring in from the edge: its removal opens the wound onto the edge.
    let adj = t.adjacency().unwrap();
    let inner = adj
        .fan(outer[0])
        .unwrap()
        .neighbours
        .into_iter()
        .find(|v| !outer.contains(v))
        .unwrap();
    let mut m = vec![false; n];
    m[inner] = true;
    let e = t.remove_nodes(&p, &m).unwrap_err();
    assert!(matches!(e, MeshError::WoundReachesEdge { .. }), "{e}");
    assert!(e.to_string().contains("tissue edge"));
    // Cutting away ring 2 leaves the centre as an island.
    let ring2: Vec<bool> = (0..n).map(|i| (7..19).contains(&i)).collect();
    let e = t.remove_nodes(&p, &ring2).unwrap_err();
    assert!(matches!(e, MeshError::RemainderNotOnePiece { .. }), "{e}");
}

fn hole_of(w: &Triangulation, q: &[P]) -> Vec<usize> {
    let mut loops = w.boundary_loops().unwrap();
    let oi = Triangulation::outer_loop_index(q, &loops).unwrap();
    loops.remove(oi);
    loops.remove(0)
}

#[test]
fn closing_wound_nodes_shrinks_the_hole() {
    let (q, mut w, _) = wounded();
    let outer_area = {
        let loops = w.boundary_loops().unwrap();
        polygon_signed_area(
            &q,
            &loops[Triangulation::outer_loop_index(&q, &loops).unwrap()],
        )
    };
    let mut closed = 0;
    loop {
        let hole = hole_of(&w, &q);
        if hole.len() == 3 {
            let e = w.close_boundary_node(&q, hole[0]).unwrap_err();
            assert!(matches!(e, MeshError::LoopTooShort { .. }), "{e}");
            let t = w.close_hole(&q, &hole).unwrap();
            assert_eq!(t, w.n_triangles() - 1);
            break;
        }
        let before = w.n_triangles();
        let node = hole
            .iter()
            .copied()
            .find(|&v| w.clone().close_boundary_node(&q, v).is_ok())
            .expect("some wound-edge node can always leave a hole of > 3 nodes");
        let t = w.close_boundary_node(&q, node).unwrap();
        assert_eq!(t, before);
        closed += 1;
        w.validate(&q).unwrap();
        let after = hole_of(&w, &q);
        assert_eq!(after.len(), hole.len() - 1);
        assert!(!after.contains(&node));
        assert!(w.fan(node).unwrap().closed, "the node is now interior");
    }
    assert_eq!(closed, 12 - 3);
    w.validate(&q).unwrap();
    assert_eq!(w.boundary_loops().unwrap().len(), 1);
    assert!(
        (w.area(&q) - outer_area).abs() < 1e-9 * outer_area,
        "no overlap"
    );
}

#[test]
fn closure_errors() {
    let (q, mut w, _) = wounded();
    let outer = {
        let loops = w.boundary_loops().unwrap();
        loops[Triangulation::outer_loop_index(&q, &loops).unwrap()].clone()
    };
    // On a convex stretch of the outer boundary the triangle would lie on the tissue.
    let n = outer.len();
    let convex = (0..n)
        .find(|&k| {
            let (a, b, c) = (
                q[outer[(k + n - 1) % n]],
                q[outer[k]],
                q[outer[(k + 1) % n]],
            );
            (b - a).perp(&(c - a)) > 0.0
        })
        .unwrap();
    let e = w.close_boundary_node(&q, outer[convex]).unwrap_err();
    assert!(matches!(e, MeshError::ClosureNotConcave { .. }), "{e}");
    let interior = (0..w.n_nodes).find(|&v| w.fan(v).unwrap().closed).unwrap();
    assert!(matches!(
        w.close_boundary_node(&q, interior),
        Err(MeshError::NotOnBoundary { .. })
    ));
    let hole = hole_of(&w, &q);
    assert!(matches!(
        w.close_hole(&q, &hole),
        Err(MeshError::NotAThreeHole { .. })
    ));
    assert!(matches!(
        w.close_hole(&q, &hole[..3]),
        Err(MeshError::NotAThreeHole { .. })
    ));
    let before = w.clone();
    assert!(w.close_boundary_node(&q, w.n_nodes + 3).is_err());
    assert_eq!(w, before, "a refused closure changes nothing");
}
