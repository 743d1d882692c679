//! Graded Delaunay triangulation (paper Eq (1)) by edge flips; the reading is in docs/MODEL.md, section 4.

use super::error::MeshError;
use super::quality::{aspect_ratio, in_circle, orient};
use super::triangulation::{key, Adjacency, Triangulation};
use nalgebra::Vector2;

/// One edge flip made by [`Triangulation::gdt`].
///
/// The quadrilateral of triangles `triangles[0]` and `triangles[1]` had diagonal
/// `removed` and now has diagonal `added` (both as sorted node pairs). The two triangle
/// indices (in increasing order) are reused in place for the new triangles, so every
/// other triangle keeps its index; both new triangles contain `added`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flip {
    pub removed: (usize, usize),
    pub added: (usize, usize),
    pub triangles: [usize; 2],
}

/// The quadrilateral around one interior edge: t = (i1, i2, i3) and u = (i4, i3, i2),
/// both counter-clockwise, sharing i2–i3.
struct Quad {
    t: usize,
    u: usize,
    i: [usize; 4],
}

impl Adjacency {
    fn quad(&self, a: usize, b: usize) -> Option<Quad> {
        let (t0, u0) = self.edge_map.get(&key(a, b)).copied()?;
        let u0 = u0?;
        // Take as t the triangle that runs a→b, so the quad is named independently of
        // which triangle has the lower index.
        let (t, u) = {
            let k = self.corner(t0, a)?;
            if self.triangles[t0][(k + 1) % 3] == b {
                (t0, u0)
            } else {
                (u0, t0)
            }
        };
        let kt = self.corner(t, a)?;
        let i1 = self.triangles[t][(kt + 2) % 3];
        let ku = self.corner(u, b)?;
        let i4 = self.triangles[u][(ku + 2) % 3];
        Some(Quad {
            t,
            u,
            i: [i1, a, b, i4],
        })
    }

    /// Flips the diagonal of `q` in place, keeping all adjacency up to date.
    fn flip(&mut self, q: &Quad) -> Flip {
        let [i1, i2, i3, i4] = q.i;
        let (t, u) = (q.t, q.u);
        // Outer neighbours before the flip: across i3–i1 (of t) and i2–i4 (of u).
        let across = |s: usize, x: usize, y: usize| {
            let (p, q) = self.edge_map[&key(x, y)];
            if p == s {
                q
            } else {
                Some(p)
            }
        };
        let n31 = across(t, i3, i1);
        let n12 = across(t, i1, i2);
        let n24 = across(u, i2, i4);
        let n43 = across(u, i4, i3);
        self.triangles[t] = [i1, i2, i4];
        self.triangles[u] = [i4, i3, i1];
        // Edge k is opposite corner k.
        self.neighbours[t] = [n24, Some(u), n12];
        self.neighbours[u] = [n31, Some(t), n43];
        self.replace_neighbour(n24, u, t);
        self.replace_neighbour(n31, t, u);
        self.edge_map.remove(&key(i2, i3));
        self.edge_map
            .insert(key(i1, i4), (t.min(u), Some(t.max(u))));
        self.replace_on_edge(i2, i4, u, t);
        self.replace_on_edge(i3, i1, t, u);
        self.incident[i2].retain(|&s| s != u);
        self.incident[i3].retain(|&s| s != t);
        insert_sorted(&mut self.incident[i1], u);
        insert_sorted(&mut self.incident[i4], t);
        Flip {
            removed: key(i2, i3),
            added: key(i1, i4),
            triangles: [t.min(u), t.max(u)],
        }
    }

    fn replace_neighbour(&mut self, of: Option<usize>, old: usize, new: usize) {
        if let Some(s) = of {
            for n in &mut self.neighbours[s] {
                if *n == Some(old) {
                    *n = Some(new);
                }
            }
        }
    }

    fn replace_on_edge(&mut self, a: usize, b: usize, old: usize, new: usize) {
        let e = self
            .edge_map
            .get_mut(&key(a, b))
            .expect("edge of a flipped quad");
        let (x, y) = *e;
        let (x, y) = if x == old {
            (new, y)
        } else {
            (x, y.map(|_| new))
        };
        *e = match y {
            Some(y) if y < x => (y, Some(x)),
            _ => (x, y),
        };
    }
}

/// The adjacency of the triangulation [`Triangulation::gdt_with`] last left, kept for
/// its next call. Holds no state of its own: it is used only when its triangles are the
/// triangulation's, so an edited triangulation (ablation, intercalation, closure) is
/// simply rebuilt.
#[derive(Debug, Clone, Default)]
pub struct AdjacencyCache(Option<Adjacency>);

impl AdjacencyCache {
    /// The cached adjacency if it is that of `tri`, else a new one (emptying the cache).
    fn take_for(&mut self, tri: &Triangulation) -> Result<Adjacency, MeshError> {
        match self.0.take() {
            Some(a) if a.n_nodes == tri.n_nodes && a.triangles == tri.triangles => Ok(a),
            _ => tri.adjacency(),
        }
    }
}

fn insert_sorted(v: &mut Vec<usize>, x: usize) {
    if let Err(pos) = v.binary_search(&x) {
        v.insert(pos, x);
    }
}

impl Triangulation {
    /// Graded Delaunay flips (paper Eq (1)) for the current positions, with
    /// intercalation restriction `delta >= 0`; returns the flips in the order made.
    ///
    /// An interior edge i2–i3 of triangles T1 = (i1, i2, i3) and T2 = (i4, i3, i2) is
    /// replaced by i1–i4 (triangles T1' = (i1, i2, i4), T2' = (i4, i3, i1)) when
    /// 1. the quadrilateral i1 i2 i4 i3 is strictly convex (exact `orient2d`),
    /// 2. i4 is strictly inside the circumcircle of T1 (exact `incircle`: the edge is not
    ///    locally Delaunay), and
    /// 3. for `delta > 0` only: (1+δ)·max(a(T1'), a(T2')) < max(a(T1), a(T2)), with a the
    ///    aspect ratio R/r.
    ///
    /// With δ = 0 this is Lawson's algorithm and yields the (constrained) Delaunay
    /// triangulation of the current domain. Boundary edges are never candidates, so no
    /// triangle is created across a hole or outside the tissue. Edges are visited in
    /// increasing sorted-pair order in sweeps; edges created by a flip are visited in the
    /// next sweep; sweeps repeat until one makes no flip. Every flip strictly lowers the
    /// lifted volume Σ_T area(T)·(|x₁|²+|x₂|²+|x₃|²)/3, so the process terminates; the
    /// sweep cap is a guard only.
    ///
    /// Errors: `delta` negative or not finite; wrong number of points; a triangle with
    /// non-positive area at `points` (flipping a tangled mesh is not defined); the cap of
    /// sweeps reached.
    pub fn gdt(&mut self, points: &[Vector2<f64>], delta: f64) -> Result<Vec<Flip>, MeshError> {
        self.gdt_with(points, delta, &mut AdjacencyCache::default())
    }

    /// [`gdt`](Self::gdt) that takes its adjacency from `cache` when the cache holds the
    /// adjacency of exactly these triangles, and leaves the adjacency of the result there.
    /// A remeshing step without a topology change then compares the triangles instead of
    /// rebuilding the adjacency (O(n log n) with allocations); the flips and the result
    /// are those of `gdt`, since an adjacency updated by flips is the rebuilt one.
    pub fn gdt_with(
        &mut self,
        points: &[Vector2<f64>],
        delta: f64,
        cache: &mut AdjacencyCache,
    ) -> Result<Vec<Flip>, MeshError> {
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(MeshError::InvalidParameter {
                name: "delta",
                value: delta.to_string(),
                expect: "a finite intercalation restriction >= 0",
            });
        }
        super::quality::check_orientation(self.n_nodes, &self.triangles, points)?;
        let mut adj = cache.take_for(self)?;
        let max_sweeps = 100 + self.triangles.len();
        let mut flips = Vec::new();
        for _ in 0..max_sweeps {
            let before = flips.len();
            for (a, b) in adj.interior_edges() {
                let Some(q) = adj.quad(a, b) else {
                    continue;
                };
                if should_flip(points, q.i, delta) && !adj.has_edge(q.i[0], q.i[3]) {
                    flips.push(adj.flip(&q));
                }
            }
            if flips.len() == before {
                self.triangles.clone_from(&adj.triangles);
                cache.0 = Some(adj);
                return Ok(flips);
            }
        }
        // Stop with the mesh as it is: every flip made is valid on its own.
        self.triangles = adj.triangles;
        Err(MeshError::GdtNotConverged {
            sweeps: max_sweeps,
            flips: flips.len(),
        })
    }
}

impl Triangulation {
    /// Flips interior edge (a, b) unconditionally, if its quadrilateral is strictly
    /// convex at `points` (so both new triangles are counter-clockwise). Meant for tests
    /// and tools that need a non-Delaunay mesh; the model uses [`gdt`](Self::gdt).
    ///
    /// Errors: (a, b) not an interior edge, the quadrilateral not strictly convex, or the
    /// new diagonal already an edge.
    pub fn flip_edge(
        &mut self,
        points: &[Vector2<f64>],
        a: usize,
        b: usize,
    ) -> Result<Flip, MeshError> {
        let mut adj = self.adjacency()?;
        let not = |reason| MeshError::NotFlippable { a, b, reason };
        let q = adj.quad(a, b).ok_or(not("it is not an interior edge"))?;
        let [p1, p2, p3, p4] = q.i.map(|k| points[k]);
        if orient(&p1, &p2, &p4) <= 0.0 || orient(&p4, &p3, &p1) <= 0.0 {
            return Err(not("its quadrilateral is not strictly convex"));
        }
        if adj.has_edge(q.i[0], q.i[3]) {
            return Err(not("the other diagonal is already an edge"));
        }
        let flip = adj.flip(&q);
        self.triangles = adj.triangles;
        Ok(flip)
    }
}

/// The flip test of [`Triangulation::gdt`] for the quad i1 i2 i4 i3 with diagonal i2–i3.
pub(crate) fn should_flip(points: &[Vector2<f64>], i: [usize; 4], delta: f64) -> bool {
    let [p1, p2, p3, p4] = i.map(|k| points[k]);
    // Both new triangles strictly positive ⇔ strictly convex quad (old ones are positive).
    if orient(&p1, &p2, &p4) <= 0.0 || orient(&p4, &p3, &p1) <= 0.0 {
        return false;
    }
    if in_circle(&p1, &p2, &p3, &p4) <= 0.0 {
        return false;
    }
    if delta == 0.0 {
        return true;
    }
    let old = aspect_ratio(&p1, &p2, &p3).max(aspect_ratio(&p4, &p3, &p2));
    let new = aspect_ratio(&p1, &p2, &p4).max(aspect_ratio(&p4, &p3, &p1));
    (1.0 + delta) * new < old
}

/// Whether flip test 3 alone, applied at δ = 0, would accept this flip; used to show
/// why the aspect test is switched off at δ = 0 (see docs/MODEL.md, section 4).
pub fn max_aspect_improves(points: &[Vector2<f64>], i: [usize; 4]) -> bool {
    let [p1, p2, p3, p4] = i.map(|k| points[k]);
    let old = aspect_ratio(&p1, &p2, &p3).max(aspect_ratio(&p4, &p3, &p2));
    let new = aspect_ratio(&p1, &p2, &p4).max(aspect_ratio(&p4, &p3, &p1));
    new < old
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incremental_flip_matches_rebuild() {
        let p = crate::mesh::hex_disc(4, 1.0, 0.3, 5).unwrap();
        let tri = Triangulation::delaunay(&p).unwrap();
        let mut adj = tri.adjacency().unwrap();
        let q: Vec<_> = p
            .iter()
            .map(|v| Vector2::new(v.x + 0.8 * v.y, v.y))
            .collect();
        let mut n = 0;
        for (a, b) in adj.interior_edges() {
            if let Some(quad) = adj.quad(a, b) {
                if should_flip(&q, quad.i, 0.0) && !adj.has_edge(quad.i[0], quad.i[3]) {
                    adj.flip(&quad);
                    n += 1;
                }
            }
        }
        assert!(n > 10, "{n} flips");
        adjacency_matches_rebuild(&adj);
    }

    #[test]
    fn a_kept_adjacency_gives_the_flips_of_a_fresh_one_and_follows_edits() {
        let p = crate::mesh::hex_disc(5, 1.0, 0.3, 7).unwrap();
        let (mut fresh, mut kept) = (
            Triangulation::delaunay(&p).unwrap(),
            Triangulation::delaunay(&p).unwrap(),
        );
        let mut cache = AdjacencyCache::default();
        let mut total = 0;
        // A shear growing step by step, as positions do between remodels; some steps make
        // no flip (the cache is reused as is), some several (it is updated by them).
        for step in 0..12 {
            let s = 0.1 * step as f64;
            let q: Vec<_> = p.iter().map(|v| Vector2::new(v.x + s * v.y, v.y)).collect();
            let a = fresh.gdt(&q, 0.5).unwrap();
            let b = kept.gdt_with(&q, 0.5, &mut cache).unwrap();
            assert_eq!(a, b, "step {step}");
            assert_eq!(fresh, kept, "step {step}");
            let held = cache.0.as_ref().expect("kept after a converged gdt");
            assert_eq!(held.triangles, kept.triangles);
            adjacency_matches_rebuild(held);
            total += a.len();
            // An edit the cache did not see: it must not be used for the edited mesh.
            if step == 6 {
                let (x, y) = fresh.adjacency().unwrap().interior_edges()[3];
                for t in [&mut fresh, &mut kept] {
                    t.flip_edge(&q, x, y).unwrap();
                }
            }
        }
        assert!(total > 10, "{total} flips");
    }

    fn adjacency_matches_rebuild(t: &Adjacency) {
        let r = t.to_triangulation().adjacency().unwrap();
        assert_eq!(t.neighbours, r.neighbours);
        assert_eq!(t.edge_map, r.edge_map);
        assert_eq!(t.incident, r.incident);
    }

    #[test]
    fn flips_bad_diagonal_of_a_square() {
        // Nearly square quad whose diagonal 0–2 is the long one: not locally Delaunay.
        let p = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, -0.1),
            Vector2::new(2.0, 0.0),
            Vector2::new(1.0, 0.1),
        ];
        let mut t = Triangulation::from_triangles(4, vec![[0, 1, 2], [0, 2, 3]], &p).unwrap();
        let flips = t.gdt(&p, 0.0).unwrap();
        assert_eq!(
            flips,
            vec![Flip {
                removed: (0, 2),
                added: (1, 3),
                triangles: [0, 1]
            }]
        );
        t.validate(&p).unwrap();
        // A second pass finds nothing to do.
        assert!(t.gdt(&p, 0.0).unwrap().is_empty());
    }

    #[test]
    fn sheared_disc_converges_to_locally_delaunay() {
        let p = crate::mesh::hex_disc(4, 1.0, 0.3, 5).unwrap();
        let mut t = Triangulation::delaunay(&p).unwrap();
        // Shear strongly so many edges become non-Delaunay.
        let q: Vec<_> = p
            .iter()
            .map(|v| Vector2::new(v.x + 0.8 * v.y, v.y))
            .collect();
        let flips = t.gdt(&q, 0.0).unwrap();
        assert!(flips.len() > 10, "{} flips", flips.len());
        t.validate(&q).unwrap();
        // Converged: δ = 0 leaves no illegal interior edge.
        let adj = t.adjacency().unwrap();
        for (a, b) in adj.interior_edges() {
            assert!(!should_flip(&q, adj.quad(a, b).unwrap().i, 0.0));
        }
    }

    #[test]
    fn cocircular_and_legal_edges_are_kept() {
        // Unit square: all four corners on one circle, so neither diagonal is preferred.
        let p = [
            Vector2::new(0.0, 1.0),
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(1.0, 0.0),
        ];
        for delta in [0.0, 0.5] {
            assert!(!should_flip(&p, [0, 1, 2, 3], delta));
        }
        // Moving i4 outward makes i2–i3 locally Delaunay.
        let mut q = p;
        q[3] = Vector2::new(1.2, -0.2);
        assert!(!should_flip(&q, [0, 1, 2, 3], 0.0));
        // And inward makes it illegal.
        q[3] = Vector2::new(0.9, 0.1);
        assert!(should_flip(&q, [0, 1, 2, 3], 0.0));
    }

    #[test]
    fn strict_aspect_reading_fails_to_be_delaunay_at_zero() {
        // Quad with an illegal diagonal whose Delaunay flip raises the worst R/r: a
        // reading that always applies the aspect test could not recover Delaunay.
        let p = [
            Vector2::new(-0.6, -0.1), // i1
            Vector2::new(0.5, -0.9),  // i2
            Vector2::new(-0.8, 0.5),  // i3
            Vector2::new(0.8, -0.9),  // i4
        ];
        assert!(in_circle(&p[0], &p[1], &p[2], &p[3]) > 0.0);
        assert!(should_flip(&p, [0, 1, 2, 3], 0.0));
        assert!(!max_aspect_improves(&p, [0, 1, 2, 3]));
    }
}
