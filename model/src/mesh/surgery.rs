//! Topology changes of the wound model: ablation and closure of boundary nodes.

use super::error::MeshError;
use super::quality::{orient, signed_area};
use super::triangulation::{Adjacency, Triangulation};
use nalgebra::Vector2;

impl Triangulation {
    /// Ablation: removes the nodes with `remove[node] == true` and every triangle that
    /// touches one of them, then renumbers the remaining nodes in their old order.
    ///
    /// Returns the new triangulation (triangles keep their relative order and
    /// orientation) and the map old node → new node (`None` for a removed node); new
    /// positions are `points[old]` for each kept `old`, in order.
    ///
    /// Errors (nodes named in the old numbering): mask of the wrong length; nothing
    /// removed; a removed node on the outer boundary, or a kept outer-boundary node in a
    /// removed triangle (the wound would reach or touch the tissue edge); a kept node
    /// left without triangles, a remainder in several pieces, or two wound loops touching
    /// at a node (the remainder would not be one manifold piece).
    pub fn remove_nodes(
        &self,
        points: &[Vector2<f64>],
        remove: &[bool],
    ) -> Result<(Triangulation, Vec<Option<usize>>), MeshError> {
        self.check_removal_mask(points, remove)?;
        let lost_some = self.nodes_losing_triangles(points, remove)?;
        let mut map = vec![None; self.n_nodes];
        let mut old_of = Vec::with_capacity(self.n_nodes);
        for (v, m) in map.iter_mut().enumerate() {
            if !remove[v] {
                *m = Some(old_of.len());
                old_of.push(v);
            }
        }
        let triangles: Vec<[usize; 3]> = self
            .triangles
            .iter()
            .filter(|tri| tri.iter().all(|&v| !remove[v]))
            .map(|tri| tri.map(|v| map[v].unwrap()))
            .collect();
        let result = Adjacency::build(old_of.len(), triangles)?;
        check_remainder(&result, &old_of, &lost_some)?;
        Ok((result.to_triangulation(), map))
    }

    /// The removal mask and the points fit the triangulation, and the mask removes
    /// something.
    fn check_removal_mask(
        &self,
        points: &[Vector2<f64>],
        remove: &[bool],
    ) -> Result<(), MeshError> {
        if remove.len() != self.n_nodes {
            return Err(MeshError::MaskLength {
                expected: self.n_nodes,
                got: remove.len(),
            });
        }
        if points.len() != self.n_nodes {
            return Err(MeshError::PointCount {
                expected: self.n_nodes,
                got: points.len(),
            });
        }
        if !remove.iter().any(|&r| r) {
            return Err(MeshError::NothingRemoved);
        }
        Ok(())
    }

    /// The nodes of the triangles that the removal takes away; an error if the wound
    /// would reach the outer boundary (a removed node on it, or a kept one losing a
    /// triangle).
    fn nodes_losing_triangles(
        &self,
        points: &[Vector2<f64>],
        remove: &[bool],
    ) -> Result<Vec<bool>, MeshError> {
        let adj = self.adjacency()?;
        let (outer, _) = adj.outer_and_holes(points);
        let mut on_outer = vec![false; self.n_nodes];
        for &v in &outer {
            on_outer[v] = true;
            if remove[v] {
                return Err(MeshError::WoundReachesEdge {
                    node: v,
                    reason: "is marked for removal",
                });
            }
        }
        let mut lost_some = vec![false; self.n_nodes];
        for tri in &self.triangles {
            if tri.iter().any(|&v| remove[v]) {
                for &v in tri {
                    if on_outer[v] && !remove[v] {
                        return Err(MeshError::WoundReachesEdge {
                            node: v,
                            reason: "neighbours a removed node, so the wound would touch it",
                        });
                    }
                    lost_some[v] = true;
                }
            }
        }
        Ok(lost_some)
    }

    /// The boundary loop through `node` and the node's predecessor and successor on it.
    fn loop_of(adj: &Adjacency, node: usize) -> Result<(Vec<usize>, usize, usize), MeshError> {
        if node >= adj.n_nodes {
            return Err(MeshError::NoSuchNode {
                node,
                n_nodes: adj.n_nodes,
            });
        }
        for lp in adj.boundary_loops() {
            if let Some(k) = lp.iter().position(|&v| v == node) {
                let n = lp.len();
                let (prev, next) = (lp[(k + n - 1) % n], lp[(k + 1) % n]);
                return Ok((lp, prev, next));
            }
        }
        Err(MeshError::NotOnBoundary { node })
    }

    /// Boundary intercalation (paper Eq (3), Fig 2): takes `node` out of its boundary
    /// loop by adding the triangle (node, prev, next), counter-clockwise, where
    /// `prev → node → next` is the loop walked with the tissue on the left. Afterwards the
    /// loop runs `prev → next` and is one node shorter, and `node` is interior.
    ///
    /// The new triangle is appended: its index (the old triangle count) is returned; all
    /// other triangles keep their index.
    ///
    /// Errors: `node` not on a boundary; a loop of only 3 nodes (use
    /// [`close_hole`](Self::close_hole)); a new triangle of non-positive area (the
    /// boundary turns outwards at `node`, so the triangle would lie on the tissue);
    /// `prev`–`next` already an edge; another node inside or on the new triangle, or an
    /// edge crossing `prev`–`next` (the triangle would overlap the tissue).
    pub fn close_boundary_node(
        &mut self,
        points: &[Vector2<f64>],
        node: usize,
    ) -> Result<usize, MeshError> {
        if points.len() != self.n_nodes {
            return Err(MeshError::PointCount {
                expected: self.n_nodes,
                got: points.len(),
            });
        }
        let adj = self.adjacency()?;
        let (lp, prev, next) = Self::loop_of(&adj, node)?;
        if lp.len() <= 3 {
            return Err(MeshError::LoopTooShort {
                node,
                loop_nodes: lp,
            });
        }
        let (pp, pn, pv) = (&points[prev], &points[next], &points[node]);
        if orient(pp, pn, pv) <= 0.0 {
            return Err(MeshError::ClosureNotConcave {
                prev,
                node,
                next,
                area: signed_area(pp, pn, pv),
            });
        }
        if adj.has_edge(prev, next) {
            return Err(MeshError::EdgeExists { a: prev, b: next });
        }
        let overlap = |what: String| MeshError::Overlap {
            prev,
            node,
            next,
            what,
        };
        for (w, pw) in points.iter().enumerate() {
            if w == prev || w == next || w == node || adj.incident[w].is_empty() {
                continue;
            }
            if orient(pp, pn, pw) >= 0.0 && orient(pn, pv, pw) >= 0.0 && orient(pv, pp, pw) >= 0.0 {
                return Err(overlap(format!("node {w} lies inside or on it")));
            }
        }
        for (a, b) in adj.edges() {
            if [a, b].iter().any(|&x| x == prev || x == next) {
                continue;
            }
            let (pa, pb) = (&points[a], &points[b]);
            let cross_ab = orient(pa, pb, pp) * orient(pa, pb, pn) < 0.0;
            let cross_pn = orient(pp, pn, pa) * orient(pp, pn, pb) < 0.0;
            if cross_ab && cross_pn {
                return Err(overlap(format!("edge ({a}, {b}) crosses {prev}–{next}")));
            }
        }
        Ok(self.append_triangle([node, prev, next]))
    }

    /// Closes a hole bounded by exactly three nodes with one triangle, returning its
    /// index (appended at the end). `hole` lists the three nodes in either cyclic order.
    ///
    /// Errors: not 3 nodes; the three pairs are not boundary edges of one loop; the loop
    /// is the outer boundary (the triangle would be clockwise, i.e. outside the tissue
    /// on the wrong side); another node inside the triangle.
    pub fn close_hole(
        &mut self,
        points: &[Vector2<f64>],
        hole: &[usize],
    ) -> Result<usize, MeshError> {
        let err = |reason| MeshError::NotAThreeHole {
            nodes: hole.to_vec(),
            reason,
        };
        if hole.len() != 3 {
            return Err(err("a hole closed by one triangle has exactly 3 nodes"));
        }
        if points.len() != self.n_nodes {
            return Err(MeshError::PointCount {
                expected: self.n_nodes,
                got: points.len(),
            });
        }
        if hole.iter().any(|&v| v >= self.n_nodes) {
            return Err(err("a node is out of range"));
        }
        let adj = self.adjacency()?;
        let directed_boundary = |a: usize, b: usize| match adj.edge_triangles(a, b) {
            Some((t, None)) => {
                let k = adj.corner(t, a).unwrap();
                adj.triangles[t][(k + 1) % 3] == b
            }
            _ => false,
        };
        let [a, b, c] = [hole[0], hole[1], hole[2]];
        // The loop runs with the tissue on its left; the new triangle runs the other way.
        let tri = if directed_boundary(a, b) && directed_boundary(b, c) && directed_boundary(c, a) {
            [a, c, b]
        } else if directed_boundary(a, c) && directed_boundary(c, b) && directed_boundary(b, a) {
            [a, b, c]
        } else {
            return Err(err(
                "its three edges are not the boundary edges of one loop",
            ));
        };
        let [p0, p1, p2] = tri.map(|v| points[v]);
        if orient(&p0, &p1, &p2) <= 0.0 {
            return Err(err(
                "the triangle would not be counter-clockwise: this is the outer boundary",
            ));
        }
        for (w, pw) in points.iter().enumerate() {
            if tri.contains(&w) || adj.incident[w].is_empty() {
                continue;
            }
            if orient(&p0, &p1, pw) > 0.0
                && orient(&p1, &p2, pw) > 0.0
                && orient(&p2, &p0, pw) > 0.0
            {
                return Err(err("another node lies inside the hole"));
            }
        }
        Ok(self.append_triangle(tri))
    }

    fn append_triangle(&mut self, tri: [usize; 3]) -> usize {
        self.triangles.push(tri);
        self.triangles.len() - 1
    }
}

/// The triangulation left by a removal is one manifold piece: every kept node (`old_of`:
/// its number before) keeps a triangle, the triangles hang together, and each node that
/// lost a triangle (`lost_some`, old numbering) has one fan. Errors name old nodes.
fn check_remainder(
    result: &Adjacency,
    old_of: &[usize],
    lost_some: &[bool],
) -> Result<(), MeshError> {
    for (new, &old) in old_of.iter().enumerate() {
        if result.incident[new].is_empty() {
            return Err(MeshError::RemainderNotOnePiece {
                reason: format!("node {old} loses all its triangles and would float free"),
            });
        }
    }
    let pieces = result.n_pieces();
    if pieces != 1 {
        return Err(MeshError::RemainderNotOnePiece {
            reason: format!("the triangles fall apart into {pieces} pieces"),
        });
    }
    for (new, &old) in old_of.iter().enumerate() {
        if !lost_some[old] {
            continue;
        }
        let n_triangles = result.incident[new].len();
        if result.fan(new)?.triangles.len() != n_triangles {
            return Err(MeshError::NonManifold {
                node: old,
                n_triangles,
                chains: result.count_chains(new),
            });
        }
    }
    Ok(())
}
