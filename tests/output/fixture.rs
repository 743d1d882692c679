//! Synthetic snapshot used by the output tests.

use std::collections::HashMap;

use epimech::output::{BarKind, BarSample, Snapshot};

/// A hexagonal patch of `rings` rings around a central cell that has been ablated;
/// the wound is the central hexagon. Tension decays away from the wound.
pub fn hex_patch(rings: i32) -> Snapshot {
    let s3 = 3f64.sqrt();
    let centre_of = |q: i32, r: i32| [s3 * (q as f64 + 0.5 * r as f64), 1.5 * r as f64];
    let hexagon = |c: [f64; 2]| -> Vec<[f64; 2]> {
        (0..6)
            .map(|k| {
                let a = std::f64::consts::PI / 180.0 * (30.0 + 60.0 * k as f64);
                [c[0] + a.cos(), c[1] + a.sin()]
            })
            .collect()
    };
    let key = |p: [f64; 2]| ((p[0] * 1e6).round() as i64, (p[1] * 1e6).round() as i64);
    let mut s = Snapshot {
        time_s: 372.0,
        phase: "closure".into(),
        ..Default::default()
    };
    let wound = hexagon([0.0, 0.0]);
    let mut wound_edges: HashMap<_, ()> = HashMap::new();
    for k in 0..6 {
        let (a, b) = (wound[k], wound[(k + 1) % 6]);
        wound_edges.insert(key([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]), ());
    }
    let mut edges: HashMap<(i64, i64), ([f64; 2], [f64; 2])> = HashMap::new();
    for q in -rings..=rings {
        for r in -rings..=rings {
            let ring = q.abs().max(r.abs()).max((q + r).abs());
            if ring == 0 || ring > rings {
                continue;
            }
            let c = centre_of(q, r);
            let poly = hexagon(c);
            for k in 0..6 {
                let (a, b) = (poly[k], poly[(k + 1) % 6]);
                edges.insert(key([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]), (a, b));
            }
            let d = (c[0].hypot(c[1]) / s3).max(1.0);
            s.cell_area_ratio
                .push(1.0 + 0.6 * (1.0 - d).exp() - 0.15 * (d - 1.0) / rings as f64);
            s.centres.push(c);
            s.cells.push(poly);
        }
    }
    let mut edges: Vec<_> = edges.into_iter().collect();
    edges.sort_by_key(|(k, _)| *k);
    for (k, (a, b)) in edges {
        let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let kind = if wound_edges.contains_key(&k) {
            BarKind::WoundEdge
        } else {
            BarKind::Vertex
        };
        let d = m[0].hypot(m[1]);
        let tension = 0.2 + 2.0 * (-(d - 0.9) / 1.5).exp();
        s.bars.push(BarSample {
            a,
            b,
            kind,
            tension,
            strain: 0.1 * tension,
        });
    }
    let n = s.centres.len();
    let near = |i: usize, j: usize| {
        let (a, b) = (s.centres[i], s.centres[j]);
        ((a[0] - b[0]).hypot(a[1] - b[1]) - s3).abs() < 1e-6
    };
    let mut nodal = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if near(i, j) {
                nodal.push(BarSample {
                    a: s.centres[i],
                    b: s.centres[j],
                    kind: BarKind::Nodal,
                    tension: 0.1,
                    strain: 0.0,
                });
                for k in j + 1..n {
                    if near(i, k) && near(j, k) {
                        s.triangles.push([i, j, k]);
                    }
                }
            }
        }
    }
    s.bars.extend(nodal);
    s.wound = Some(wound);
    s
}
