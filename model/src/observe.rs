//! Pictures-and-files view of the tissue: a plain [`Snapshot`].

use super::build::BarRole;
use super::Tissue;
use crate::materials::Material;
use crate::snapshot::{BarKind, BarSample, Snapshot};

impl Tissue {
    /// Geometry and per-bar tension and strain at the committed state (Δt = 0).
    pub fn snapshot(&self, time_s: f64, phase: &str) -> Snapshot {
        let b = &self.system;
        let xy = |p: crate::elements::Vector2<f64>| [p.x, p.y];
        let mut bars = Vec::with_capacity(b.nodal.elements.len() + b.vertex.elements.len());
        for (g, nodal) in [(&b.nodal, true), (&b.vertex, false)] {
            for (i, bar) in g.elements.iter().enumerate() {
                let p = g.points(i, &b.x);
                let l = bar.length_at(&p);
                let (a, z) = bar.end_points(&p);
                let (tension, strain) = bar
                    .material
                    .response(&bar.state, l, 0.0)
                    .map_or((f64::NAN, f64::NAN), |r| (r.force, r.strain));
                let kind = if nodal {
                    BarKind::Nodal
                } else if let BarRole::Arc { wound: true, .. } = b.vertex_roles[i] {
                    BarKind::WoundEdge
                } else {
                    BarKind::Vertex
                };
                bars.push(BarSample {
                    a: xy(a),
                    b: xy(z),
                    kind,
                    tension,
                    strain,
                });
            }
        }
        let mut cells = Vec::with_capacity(b.cells.elements.len());
        let mut ratio = Vec::with_capacity(b.cells.elements.len());
        for (i, c) in b.cells.elements.iter().enumerate() {
            let p = b.cells.points(i, &b.x);
            ratio.push(c.area(&p) / c.reference_area);
            cells.push(p.into_iter().map(xy).collect());
        }
        let wound = self.wound_loop().map(|l| {
            l.polygon()
                .iter()
                .map(|id| xy(b.x[b.node_of[id]]))
                .collect()
        });
        Snapshot {
            time_s,
            phase: phase.to_owned(),
            centres: b.x[..b.n_cells].iter().map(|&p| xy(p)).collect(),
            triangles: self.mesh.triangles().to_vec(),
            cells,
            cell_area_ratio: ratio,
            bars,
            wound,
        }
    }
}
