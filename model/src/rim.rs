//! Far-field rim vertices that follow the cell centres (`boundary.far_field_rim =
//! "follow"`, docs/MODEL.md §2b).
//!
//! Under a clamp the outer boundary vertices are fixed; on a free edge they are the
//! tissue's own free boundary. Under the far field they are neither: the junctions they
//! stand for are shared with the cells beyond the patch, and every such vertex is
//! interpolated from cell centres (Eq 2). Held instead by a support of their own, whose
//! persistent part is weak, a rim vertex drifts against the constant tensions of its
//! bars until a spoke or a whole free side collapses (docs/ROBUSTNESS.md, session 6).
//! Here each one keeps, from ablation on, the barycentric coordinates it has in a
//! boundary triangle of the cell-centre mesh: it moves with the rim's cells as an
//! exterior vertex moves with the exterior's affine motion (`"follow"`), or as the
//! barycentre of its rim centres and of ghost exterior centres carried by the far field's
//! own displacement field (`"ghost"`).

use super::geometry::{Loop, LoopKind};
use super::{BoundaryId, ModelError, Tissue, RIM_ANCHOR};
use crate::elements::Vector2;
use std::collections::BTreeMap;

/// Barycentric weights of `p` in the triangle (a, b, c) of the centres `x`.
fn barycentric(
    p: Vector2<f64>,
    x: &[Vector2<f64>],
    [a, b, c]: [usize; 3],
) -> Result<[(usize, f64); 3], ModelError> {
    let (e1, e2, d) = (x[b] - x[a], x[c] - x[a], p - x[a]);
    let det = e1.perp(&e2);
    if det == 0.0 || !det.is_finite() {
        return Err(ModelError::Geometry(format!(
            "the rim triangle ({a}, {b}, {c}) is degenerate: no weights for its vertex"
        )));
    }
    let (wb, wc) = (d.perp(&e2) / det, e1.perp(&d) / det);
    Ok([(a, 1.0 - wb - wc), (b, wb), (c, wc)])
}

/// The triangle of each edge of the cell-centre mesh with one triangle only, by its
/// sorted pair of nodes.
fn boundary_triangles(triangles: &[[usize; 3]]) -> BTreeMap<(usize, usize), [usize; 3]> {
    let mut count: BTreeMap<(usize, usize), (usize, [usize; 3])> = BTreeMap::new();
    for t in triangles {
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            let e = count.entry((i.min(j), i.max(j))).or_insert((0, *t));
            e.0 += 1;
        }
    }
    count
        .into_iter()
        .filter(|(_, (n, _))| *n == 1)
        .map(|(e, (_, t))| (e, t))
        .collect()
}

impl Tissue {
    /// The weights over three cell centres of every vertex of the outer loop at the current
    /// positions: a primary in the triangle of its own boundary edge, a secondary in the
    /// nearer (by barycentre) of the two boundary triangles its cell's side runs between.
    pub(crate) fn rim_weights_now(
        &self,
    ) -> Result<BTreeMap<BoundaryId, [(usize, f64); 3]>, ModelError> {
        let outer: &Loop = self
            .loops
            .iter()
            .find(|l| l.kind == LoopKind::Outer)
            .ok_or_else(|| ModelError::Geometry("the far field needs an outer boundary".into()))?;
        let x = &self.system.x;
        let on_edge = boundary_triangles(self.mesh.triangles());
        let n = outer.len();
        let edge_triangle = |k: usize| -> Result<[usize; 3], ModelError> {
            let (a, b) = (outer.nodes[k], outer.nodes[(k + 1) % n]);
            on_edge.get(&(a.min(b), a.max(b))).copied().ok_or_else(|| {
                ModelError::Geometry(format!("no triangle on the outer edge ({a}, {b})"))
            })
        };
        let position = |id: &BoundaryId| x[self.system.node_of[id]];
        let mut weights = BTreeMap::new();
        for k in 0..n {
            let here = edge_triangle(k)?;
            weights.insert(
                outer.primaries[k],
                barycentric(position(&outer.primaries[k]), x, here)?,
            );
            let before = edge_triangle((k + n - 1) % n)?;
            let centroid = |t: [usize; 3]| (x[t[0]] + x[t[1]] + x[t[2]]) / 3.0;
            for id in &outer.arcs[k] {
                let p = position(id);
                // A vertex as near to both (a regular disc's side has its middle vertex
                // there) follows its side's own triangle: left to round-off, the pick
                // would differ from side to side and break the lattice's symmetry.
                let (to_before, to_here) =
                    ((centroid(before) - p).norm(), (centroid(here) - p).norm());
                let nearer = if to_before < to_here * (1.0 - 1e-9) {
                    before
                } else {
                    here
                };
                weights.insert(*id, barycentric(p, x, nearer)?);
            }
        }
        Ok(weights)
    }

    /// Ghost-following rim vertices (`boundary.far_field_rim = "ghost"`, docs/MODEL.md §2b,
    /// session 16), set at ablation: their weights, and the anchor each keeps in its own
    /// fixed node's position.
    ///
    /// A primary vertex of the rim edge (a, b) stands for the barycentre of a, b and the
    /// exterior centre g beyond the edge, g₀ = 3y₀ − a₀ − b₀. The far field moves g as
    /// u ∝ 1/r does (both its radial and its rotational mode): by the mean displacement of
    /// a and b times s = |m₀|/|g₀| (m the edge's midpoint, radii from the rim's centroid).
    /// So y = y₀ + w (Δa + Δb) with w = 1/3 + s/6. A secondary vertex on cell c's side
    /// stands for the barycentre of c and two exterior centres (3y₀ − c₀)/2 on average,
    /// carried the same way by c alone: y = y₀ + (1/3 + 2s/3) Δc. The weights do not sum
    /// to one: the exterior does not translate with the patch.
    pub(crate) fn set_ghost_rim(&mut self) -> Result<(), ModelError> {
        let outer = self
            .loops
            .iter()
            .find(|l| l.kind == LoopKind::Outer)
            .ok_or_else(|| ModelError::Geometry("the far field needs an outer boundary".into()))?
            .clone();
        let x = &self.system.x;
        let centroid =
            outer.nodes.iter().map(|&c| x[c]).sum::<Vector2<f64>>() / outer.nodes.len() as f64;
        let carried = |from: Vector2<f64>, to: Vector2<f64>| -> Result<f64, ModelError> {
            let s = (from - centroid).norm() / (to - centroid).norm();
            if s.is_finite() && s > 0.0 {
                Ok(s)
            } else {
                Err(ModelError::Geometry(format!(
                    "a ghost centre of the rim sits at the rim's centroid ({}, {})",
                    to.x, to.y
                )))
            }
        };
        let n = outer.len();
        let mut rows = BTreeMap::new();
        for k in 0..n {
            let (a, b) = (outer.nodes[k], outer.nodes[(k + 1) % n]);
            let id = outer.primaries[k];
            let y0 = x[self.system.node_of[&id]];
            let s = carried((x[a] + x[b]) / 2.0, 3.0 * y0 - x[a] - x[b])?;
            let w = 1.0 / 3.0 + s / 6.0;
            rows.insert(
                id,
                ([(a, w), (b, w), (RIM_ANCHOR, 1.0)], y0 - w * (x[a] + x[b])),
            );
            let cell = a; // arcs[k] is the free side of cell nodes[k]
            for id in &outer.arcs[k] {
                let y0 = x[self.system.node_of[id]];
                let s = carried(x[cell], (3.0 * y0 - x[cell]) / 2.0)?;
                let w = 1.0 / 3.0 + 2.0 * s / 3.0;
                // Rows have three entries; the third carries nothing.
                let weights = [(cell, w), (RIM_ANCHOR, 1.0), (cell, 0.0)];
                rows.insert(*id, (weights, y0 - w * x[cell]));
            }
        }
        for (id, (weights, anchor)) in rows {
            self.rim_weights.insert(id, weights);
            self.boundary_positions.insert(id, anchor);
        }
        Ok(())
    }

    /// Where boundary vertex `id` is now: its own node's position, or, for a rim vertex
    /// that follows the centres, where its weights put it (an anchored vertex's own node
    /// holds its constant, not its position).
    pub fn boundary_vertex_position(&self, id: &BoundaryId) -> Vector2<f64> {
        let b = &self.system;
        let own = b.node_of[id];
        match self.rim_weights.get(id) {
            Some(w) => w
                .iter()
                .map(|&(j, v)| b.x[if j == RIM_ANCHOR { own } else { j }] * v)
                .sum(),
            None => b.x[own],
        }
    }
}
