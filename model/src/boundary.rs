//! Boundary vertices (Appendix A): primaries by reflection, secondaries on an arc whose
//! sagitta gives the cell a prescribed area.

use super::geometry::{arc_points, barycentre, reflect, Loop, LoopKind};
use super::{BoundaryId, FreeSide, ModelError, Tissue};
use crate::elements::{arc_segments, polygon_area, Vector2};

/// Corner positions of the triangles around `node`, counter-clockwise, starting at the
/// triangle whose next corner is `from` (for a boundary cell) or anywhere (interior).
/// Scans every triangle: the definition [`Fans`] is tested against (it finds each fan
/// without the scan, which made building a tissue quadratic).
#[cfg(test)]
fn fan_vertices(
    tris: &[[usize; 3]],
    x: &[Vector2<f64>],
    node: usize,
    from: Option<usize>,
) -> Result<Vec<Vector2<f64>>, ModelError> {
    let items: Vec<Corner> = tris
        .iter()
        .enumerate()
        .filter_map(|(ti, t)| corner(ti, t, node))
        .collect();
    walk_fan(&items, tris, x, node, from)
}

/// A triangle `0` around a node, with its corners after the node counter-clockwise: the
/// next (`1`) and the one after (`2`).
type Corner = (usize, usize, usize);

fn corner(ti: usize, t: &[usize; 3], node: usize) -> Option<Corner> {
    (0..3)
        .find(|&k| t[k] == node)
        .map(|k| (ti, t[(k + 1) % 3], t[(k + 2) % 3]))
}

/// The barycentres of the triangles `items` around `node` (in triangle order), chained
/// counter-clockwise from the one whose next corner is `from`, or from the first.
fn walk_fan(
    items: &[Corner],
    tris: &[[usize; 3]],
    x: &[Vector2<f64>],
    node: usize,
    from: Option<usize>,
) -> Result<Vec<Vector2<f64>>, ModelError> {
    let start = match from {
        Some(f) => items.iter().position(|it| it.1 == f),
        None => (!items.is_empty()).then_some(0),
    }
    .ok_or_else(|| ModelError::Geometry(format!("cell {node} has no triangle to start from")))?;
    let mut out = vec![items[start]];
    while out.len() < items.len() {
        let to = out[out.len() - 1].2;
        match items.iter().find(|it| it.1 == to) {
            Some(&it) => out.push(it),
            None => break,
        }
    }
    Ok(out.iter().map(|it| barycentre(x, tris[it.0])).collect())
}

/// The triangles around every node of a mesh, in triangle order, built in one pass: the
/// fans of [`fan_vertices`] without scanning the whole mesh per node (that scan made
/// building a tissue quadratic: 65 s at 120 601 cells).
pub(crate) struct Fans {
    /// Node n's corners are `corners[start[n]..start[n + 1]]`.
    start: Vec<usize>,
    corners: Vec<Corner>,
}

impl Fans {
    pub(crate) fn new(tris: &[[usize; 3]]) -> Self {
        let nodes = tris.iter().flatten().map(|&n| n + 1).max().unwrap_or(0);
        let mut start = vec![0usize; nodes + 1];
        for &n in tris.iter().flatten() {
            start[n + 1] += 1;
        }
        for n in 0..nodes {
            start[n + 1] += start[n];
        }
        let mut fill = start.clone();
        let mut corners = vec![(0, 0, 0); start[nodes]];
        for (ti, t) in tris.iter().enumerate() {
            for &n in t {
                corners[fill[n]] = corner(ti, t, n).expect("n is a corner of t");
                fill[n] += 1;
            }
        }
        Self { start, corners }
    }

    /// The triangles around `node` (none for a node of no triangle).
    fn around(&self, node: usize) -> &[Corner] {
        match (self.start.get(node), self.start.get(node + 1)) {
            (Some(&a), Some(&b)) => &self.corners[a..b],
            _ => &[],
        }
    }

    /// What [`fan_vertices`] returns for `node` of the mesh `tris` these fans were built on.
    pub(crate) fn vertices(
        &self,
        tris: &[[usize; 3]],
        x: &[Vector2<f64>],
        node: usize,
        from: Option<usize>,
    ) -> Result<Vec<Vector2<f64>>, ModelError> {
        walk_fan(self.around(node), tris, x, node, from)
    }

    /// The first triangle (in triangle order) with the directed edge a → b.
    fn with_edge(&self, a: usize, b: usize) -> Option<usize> {
        self.around(a).iter().find(|c| c.1 == b).map(|c| c.0)
    }
}

/// Sagitta in (−0.95, 0.95)·half-chord that gives `fixed ++ [a, arc, b]` the area
/// `target`, by bisection (the area grows monotonically with an outward bulge). Returns
/// the points and the area reached, which differs from `target` only if it is out of reach.
fn fit_arc(
    fixed: &[Vector2<f64>],
    a: Vector2<f64>,
    b: Vector2<f64>,
    outward: Vector2<f64>,
    count: usize,
    target: f64,
    cell_area: &dyn Fn(&[Vector2<f64>], usize) -> f64,
) -> (Vec<Vector2<f64>>, f64) {
    let area = |h: f64| {
        let arc = arc_points(a, b, h, outward, count);
        let mut poly = fixed.to_vec();
        poly.push(a);
        poly.extend(&arc);
        poly.push(b);
        (arc, cell_area(&poly, fixed.len()))
    };
    let half = 0.5 * (b - a).norm();
    let (mut lo, mut hi) = (-0.95 * half, 0.95 * half);
    let (alo, ahi) = (area(lo).1, area(hi).1);
    if target <= alo {
        let (p, a) = area(lo);
        return (p, a);
    }
    if target >= ahi {
        let (p, a) = area(hi);
        return (p, a);
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if area(mid).1 < target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * half {
            break;
        }
    }
    area(0.5 * (lo + hi))
}

impl Tissue {
    /// Builds the boundary vertices of a loop of cells whose areas should be `target(cell)`,
    /// registers them, and returns the loop and the area each cell reached. Asks
    /// `interrupted` once per cell (a tissue's outer loop has thousands).
    /// The secondary vertices of a free side from `a` to `b` whose cell, with its other
    /// vertices `fixed`, then has area `want` (or as near as an arc reaches), and that area.
    fn dress_side(
        &self,
        fixed: &[Vector2<f64>],
        a: Vector2<f64>,
        b: Vector2<f64>,
        want: f64,
    ) -> (Vec<Vector2<f64>>, f64) {
        // At least one secondary vertex, so that the arc can carry the area target, and
        // more where α gives too few to reach it (a hexagonal disc's corner cells).
        let mut count = ((self.params.arc_density * (b - a).norm()).round() as usize).max(1);
        // The cell polygon is counter-clockwise and runs a → b along the arc, so the
        // outside is to the right of the chord. The chord midpoint minus the centre is
        // no substitute: at a corner cell it vanishes and its sign is round-off.
        let outward = Vector2::new(b.y - a.y, a.x - b.x);
        let area = |poly: &[Vector2<f64>], first: usize| self.side_cell_area(poly, first);
        let (mut pts, mut reached) = fit_arc(fixed, a, b, outward, count, want, &area);
        // Only a clipped sagitta leaves a visible gap; bisection's own error is ~1e-15.
        while (reached - want).abs() > 1e-6 * want.abs() && count < 16 {
            count += 1;
            (pts, reached) = fit_arc(fixed, a, b, outward, count, want, &area);
        }
        (pts, reached)
    }

    /// The area a cell whose free side is `poly[first..]` has in Eq (8), under the
    /// configured reading: what its element will count once built.
    fn side_cell_area(&self, poly: &[Vector2<f64>], first: usize) -> f64 {
        let arcs = match self.params.material.free_side {
            FreeSide::Chords => 0.0,
            FreeSide::Curves => arc_segments(&poly[first..]),
        };
        polygon_area(poly) + arcs
    }

    /// Boundary vertices at `points`, with fresh identities, in order.
    fn new_boundary_vertices(&mut self, points: Vec<Vector2<f64>>) -> Vec<BoundaryId> {
        points
            .into_iter()
            .map(|p| {
                let id = self.fresh_boundary_id();
                self.boundary_positions.insert(id, p);
                id
            })
            .collect()
    }

    /// Places the secondary vertices of side `k` of loop `li` anew on the arc between its
    /// primaries that keeps its cell's current area (as [`Tissue::dress_loop`] places
    /// them), with new identities.
    pub(crate) fn redress_side(&mut self, li: usize, k: usize) -> Result<(), ModelError> {
        let l = &self.loops[li];
        let n = l.len();
        let (cell, next) = (l.nodes[k], l.nodes[(k + 1) % n]);
        let side: Vec<Vector2<f64>> = l
            .side(k)
            .iter()
            .map(|id| self.boundary_positions[id])
            .collect();
        let (a, b) = (side[0], side[side.len() - 1]);
        let tris = self.mesh.triangles().to_vec();
        let fans = Fans::new(&tris);
        let fixed = fans.vertices(&tris, &self.centres, cell, Some(next))?;
        let mut poly = fixed.clone();
        poly.extend(&side);
        let (pts, _) = self.dress_side(&fixed, a, b, self.side_cell_area(&poly, fixed.len()));
        let ids = self.new_boundary_vertices(pts);
        let old = std::mem::replace(&mut self.loops[li].arcs[k], ids);
        for id in old {
            self.boundary_positions.remove(&id);
        }
        Ok(())
    }

    pub(crate) fn dress_loop(
        &mut self,
        kind: LoopKind,
        nodes: Vec<usize>,
        target: &dyn Fn(usize) -> f64,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<(Loop, Vec<f64>), ModelError> {
        let n = nodes.len();
        let x = self.centres.clone();
        let tris = self.mesh.triangles().to_vec();
        let fans = Fans::new(&tris);
        let mut primaries = Vec::with_capacity(n);
        let mut prim_pos = Vec::with_capacity(n);
        for k in 0..n {
            let (a, b) = (nodes[k], nodes[(k + 1) % n]);
            let t = fans
                .with_edge(a, b)
                .ok_or_else(|| ModelError::Geometry(format!("no triangle on edge ({a}, {b})")))?;
            let p = reflect(barycentre(&x, tris[t]), x[a], x[b]);
            let id = self.fresh_boundary_id();
            self.boundary_positions.insert(id, p);
            primaries.push(id);
            prim_pos.push(p);
        }
        let mut arcs = Vec::with_capacity(n);
        let mut reached = Vec::with_capacity(n);
        for k in 0..n {
            if interrupted() {
                return Err(ModelError::Interrupted);
            }
            let cell = nodes[k];
            let (a, b) = (prim_pos[(k + n - 1) % n], prim_pos[k]);
            let fixed = fans.vertices(&tris, &x, cell, Some(nodes[(k + 1) % n]))?;
            let (pts, area) = self.dress_side(&fixed, a, b, target(cell));
            let ids = self.new_boundary_vertices(pts);
            arcs.push(ids);
            reached.push(area);
        }
        Ok((
            Loop {
                kind,
                nodes,
                primaries,
                arcs,
            },
            reached,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a jittered grid of triangles (with a repeated node order in some), the fans from
    /// the index are exactly the scans', for every node, with and without a start corner.
    #[test]
    fn fans_from_the_index_equal_the_scans() {
        let (nx, ny) = (7, 5);
        let x: Vec<Vector2<f64>> = (0..nx * ny)
            .map(|i| {
                let (c, r) = ((i % nx) as f64, (i / nx) as f64);
                Vector2::new(c + 0.1 * (3.0 * r).sin(), r + 0.1 * (2.0 * c).cos())
            })
            .collect();
        let mut tris = Vec::new();
        for r in 0..ny - 1 {
            for c in 0..nx - 1 {
                let (a, b, d, e) = (
                    r * nx + c,
                    r * nx + c + 1,
                    (r + 1) * nx + c,
                    (r + 1) * nx + c + 1,
                );
                tris.push([a, b, e]);
                tris.push([e, d, a]);
            }
        }
        let fans = Fans::new(&tris);
        for node in 0..x.len() + 2 {
            let mut froms = vec![None];
            froms.extend(tris.iter().flatten().map(|&n| Some(n)));
            for from in froms {
                let scan = fan_vertices(&tris, &x, node, from);
                let index = fans.vertices(&tris, &x, node, from);
                match (scan, index) {
                    (Ok(s), Ok(i)) => assert_eq!(s, i, "node {node} from {from:?}"),
                    (Err(_), Err(_)) => {}
                    (s, i) => panic!("node {node} from {from:?}: {s:?} vs {i:?}"),
                }
            }
            for b in 0..x.len() {
                let scan = tris
                    .iter()
                    .position(|t| (0..3).any(|j| t[j] == node && t[(j + 1) % 3] == b));
                assert_eq!(fans.with_edge(node, b), scan, "edge {node} → {b}");
            }
        }
    }
}
