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
use super::{anchored, BoundaryId, ModelError, Tissue, RIM_ANCHOR};
use crate::elements::Vector2;
use std::collections::BTreeMap;

/// Barycentric weights of `p` in the triangle (a, b, c) of the centres `x`.
fn barycentric(
    p: Vector2<f64>,
    x: &[Vector2<f64>],
    [a, b, c]: [usize; 3],
) -> Result<Vec<(usize, f64)>, ModelError> {
    let lambda = barycentric_in(p, [x[a], x[b], x[c]]).ok_or_else(|| {
        ModelError::Geometry(format!(
            "the rim triangle ({a}, {b}, {c}) is degenerate: no weights for its vertex"
        ))
    })?;
    Ok([a, b, c].into_iter().zip(lambda).collect())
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
    ) -> Result<BTreeMap<BoundaryId, Vec<(usize, f64)>>, ModelError> {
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
    /// sessions 16–17), set at ablation: their weights, and the anchor each keeps in its own
    /// fixed node's position.
    ///
    /// Beyond each rim edge (a, b) stands a ghost exterior centre g₀ = 3p₀ − a₀ − b₀, p the
    /// edge's primary vertex (the barycentre of a, b and g, Eq 2). The far field moves g as
    /// u ∝ 1/r does (both its radial and its rotational mode): by the mean displacement of
    /// a and b times s = |m₀|/|g₀| (m the edge's midpoint, radii from the rim's centroid).
    /// The rim centres and the ghosts make a band of triangles, one on each rim edge
    /// (a, b, g) and one between the two ghosts of each rim cell (c, g₋, g₊); every rim
    /// vertex, primary or secondary, moves with the band's piecewise-affine displacement
    /// at its place. A primary is its edge triangle's centroid, so y = y₀ + w (Δa + Δb),
    /// w = 1/3 + s/6; a secondary samples the same field, so a free side's image is one
    /// curve however many vertices it has. The weights do not sum to one: the exterior
    /// does not translate with the patch.
    pub(crate) fn set_ghost_rim(&mut self) -> Result<(), ModelError> {
        let outer = self
            .loops
            .iter()
            .find(|l| l.kind == LoopKind::Outer)
            .ok_or_else(|| ModelError::Geometry("the far field needs an outer boundary".into()))?
            .clone();
        let band = GhostBand::new(&outer, &self.system.x, &self.system.node_of)?;
        let n = outer.len();
        let mut rows = BTreeMap::new();
        for k in 0..n {
            let primary = outer.primaries[k];
            rows.insert(primary, band.row(self.system.node_of[&primary], &[k])?);
            let previous = (k + n - 1) % n;
            for id in &outer.arcs[k] {
                rows.insert(*id, band.row(self.system.node_of[id], &[previous, k])?);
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
            Some(w) => w.iter().map(|&(j, v)| b.x[anchored(j, own)] * v).sum(),
            None => b.x[own],
        }
    }
}

/// The band of triangles between the rim centres and their ghosts (`Tissue::set_ghost_rim`).
struct GhostBand<'a> {
    x: &'a [Vector2<f64>],
    /// The rim's cell centres in loop order.
    centres: Vec<usize>,
    /// Each rim edge's ghost centre, and how far the far field carries the edge's mean
    /// displacement out to it.
    ghosts: Vec<(Vector2<f64>, f64)>,
}

/// A rim vertex's row: its weights over cell centres (with [`RIM_ANCHOR`]) and the
/// constant its own node holds.
type GhostRow = (Vec<(usize, f64)>, Vector2<f64>);

/// A point of the band: a rim centre, or the ghost beyond rim edge k.
#[derive(Clone, Copy)]
enum BandPoint {
    Centre(usize),
    Ghost(usize),
}

impl<'a> GhostBand<'a> {
    fn new(
        outer: &Loop,
        x: &'a [Vector2<f64>],
        node_of: &BTreeMap<BoundaryId, usize>,
    ) -> Result<Self, ModelError> {
        let centres = outer.nodes.clone();
        let n = centres.len();
        let centroid = centres.iter().map(|&c| x[c]).sum::<Vector2<f64>>() / n as f64;
        let ghosts = (0..n)
            .map(|k| {
                let (a, b) = (x[centres[k]], x[centres[(k + 1) % n]]);
                let g = 3.0 * x[node_of[&outer.primaries[k]]] - a - b;
                let s = ((a + b) / 2.0 - centroid).norm() / (g - centroid).norm();
                if s.is_finite() && s > 0.0 {
                    Ok((g, s))
                } else {
                    Err(ModelError::Geometry(format!(
                        "a ghost centre of the rim sits at the rim's centroid ({}, {})",
                        g.x, g.y
                    )))
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { x, centres, ghosts })
    }

    fn position(&self, p: BandPoint) -> Vector2<f64> {
        match p {
            BandPoint::Centre(k) => self.x[self.centres[k]],
            BandPoint::Ghost(k) => self.ghosts[k].0,
        }
    }

    /// The triangles a vertex near rim edges `edges` can lie in: those edges' triangles
    /// and the one between consecutive edges' ghosts, unless that one is flat or turned
    /// over. At a concave rim cell of the lattice (a missing neighbour) both ghosts are
    /// the same exterior centre, and the edge triangles then meet along their shared
    /// side: the band there has no fan.
    fn triangles_near(&self, edges: &[usize]) -> Vec<[BandPoint; 3]> {
        let n = self.centres.len();
        let mut out: Vec<[BandPoint; 3]> = edges
            .iter()
            .map(|&k| {
                let b = (k + 1) % n;
                [
                    BandPoint::Centre(k),
                    BandPoint::Centre(b),
                    BandPoint::Ghost(k),
                ]
            })
            .collect();
        if let [before, after] = *edges {
            let fan = [
                BandPoint::Centre(after),
                BandPoint::Ghost(after),
                BandPoint::Ghost(before),
            ];
            let (edge, fan_area) = (self.signed_area(out[1]), self.signed_area(fan));
            let scale = (self.position(fan[1]) - self.position(fan[0])).norm_squared();
            if fan_area.abs() > 1e-9 * scale && fan_area.signum() == edge.signum() {
                out.push(fan);
            }
        }
        out
    }

    fn signed_area(&self, t: [BandPoint; 3]) -> f64 {
        let [a, b, c] = t.map(|q| self.position(q));
        (b - a).perp(&(c - a)) / 2.0
    }

    /// Node `node`'s row: its weights over cell centres (the ghosts' shares spread over
    /// their edges' centres) with [`RIM_ANCHOR`] at one, and the anchor's constant. The
    /// vertex is placed in the band triangle it lies deepest inside; one just outside the
    /// band (a bulging free side beyond its ghosts) takes the affine continuation of the
    /// triangle it is least outside, which is continuous with that triangle's field.
    fn row(&self, node: usize, edges: &[usize]) -> Result<GhostRow, ModelError> {
        let p = self.x[node];
        let mut best: Option<(f64, [BandPoint; 3], [f64; 3])> = None;
        for tri in self.triangles_near(edges) {
            let lambda = barycentric_in(p, tri.map(|q| self.position(q))).ok_or_else(|| {
                ModelError::Geometry(format!(
                    "a triangle of the rim's ghost band is degenerate near ({}, {})",
                    p.x, p.y
                ))
            })?;
            let depth = lambda.iter().copied().fold(f64::INFINITY, f64::min);
            // Ties (a vertex on a shared side) keep the first: both give the same row.
            if best.as_ref().is_none_or(|b| depth > b.0 + 1e-12) {
                best = Some((depth, tri, lambda));
            }
        }
        let (_, tri, lambda) = best.ok_or_else(|| {
            ModelError::Geometry(format!("no ghost band triangle near ({}, {})", p.x, p.y))
        })?;
        let n = self.centres.len();
        let mut by_centre: BTreeMap<usize, f64> = BTreeMap::new();
        for (q, l) in tri.into_iter().zip(lambda) {
            match q {
                BandPoint::Centre(k) => *by_centre.entry(self.centres[k]).or_default() += l,
                BandPoint::Ghost(k) => {
                    let half = l * self.ghosts[k].1 / 2.0;
                    for c in [self.centres[k], self.centres[(k + 1) % n]] {
                        *by_centre.entry(c).or_default() += half;
                    }
                }
            }
        }
        let anchor = by_centre.iter().fold(p, |y, (&c, &w)| y - w * self.x[c]);
        let mut weights: Vec<(usize, f64)> = by_centre.into_iter().collect();
        weights.push((RIM_ANCHOR, 1.0));
        Ok((weights, anchor))
    }
}

/// Barycentric coordinates of `p` in the triangle `t`; none if it is degenerate.
fn barycentric_in(p: Vector2<f64>, t: [Vector2<f64>; 3]) -> Option<[f64; 3]> {
    let (e1, e2, d) = (t[1] - t[0], t[2] - t[0], p - t[0]);
    let det = e1.perp(&e2);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let (wb, wc) = (d.perp(&e2) / det, e1.perp(&d) / det);
    Some([1.0 - wb - wc, wb, wc])
}

#[cfg(test)]
mod tests {
    use crate::elements::Vector2;
    use crate::mesh::{hex_rectangle, Triangulation};
    use crate::{FarFieldRim, Params, Tissue};

    /// An unjittered rectangle has concave rim cells, whose two ghosts are one exterior
    /// centre: the band has no fan there, and the ablation goes on (it failed on a flat
    /// fan, found in review). Every rim vertex's row then puts it where it is.
    #[test]
    fn a_lattice_rectangles_concave_rim_cells_have_no_fan() {
        for (nx, ny) in [(10, 9), (7, 6), (8, 11)] {
            let centres = hex_rectangle(nx, ny, 1.0, 0.0, 0).unwrap();
            let mut tri = Triangulation::delaunay(&centres).unwrap();
            tri.trim_hull(&centres, 4.0).unwrap();
            let mut params = Params::default();
            params.boundary.far_field_rim = FarFieldRim::Ghost;
            let mut t = Tissue::new(params, centres, tri).unwrap();
            let before: Vec<_> = t.system.node_of.keys().copied().collect();
            let placed: Vec<Vector2<f64>> = before
                .iter()
                .map(|id| t.boundary_vertex_position(id))
                .collect();
            t.ablate(Vector2::zeros(), 0.6)
                .unwrap_or_else(|e| panic!("{nx} × {ny}: {e}"));
            assert!(!t.rim_weights.is_empty(), "{nx} × {ny}: no ghost rows");
            for (id, p) in before.iter().zip(&placed) {
                if t.rim_weights.contains_key(id) {
                    let now = t.boundary_vertex_position(id);
                    assert!(
                        (now - p).norm() < 1e-9,
                        "{nx} × {ny}, vertex {id}: {now} vs {p}"
                    );
                }
            }
        }
    }
}
