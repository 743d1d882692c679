//! Boundary loops of the cell-centre triangulation, and small planar helpers.

use super::BoundaryId;
use crate::elements::Vector2;
use std::collections::BTreeMap;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopKind {
    /// The tissue edge (counter-clockwise).
    Outer,
    /// A hole left by ablation (clockwise).
    Wound,
}

/// A boundary loop with its boundary vertices. `nodes` run with the tissue on the left;
/// edge k joins `nodes[k]` and `nodes[k+1]`. `primaries[k]` is the primary vertex of edge
/// k (Appendix A: the reflection of the vertex of the triangle on that edge), and `arcs[k]`
/// the secondary vertices of cell `nodes[k]`, from primary k−1 to primary k.
#[derive(Clone, Debug, PartialEq)]
pub struct Loop {
    pub kind: LoopKind,
    pub nodes: Vec<usize>,
    pub primaries: Vec<BoundaryId>,
    pub arcs: Vec<Vec<BoundaryId>>,
}

impl Loop {
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Boundary vertices of cell k in order: primary k−1, secondaries, primary k.
    pub fn side(&self, k: usize) -> Vec<BoundaryId> {
        let n = self.nodes.len();
        let mut v = vec![self.primaries[(k + n - 1) % n]];
        v.extend(&self.arcs[k]);
        v.push(self.primaries[k]);
        v
    }

    /// The loop's edges in the cell-centre mesh: consecutive nodes, each as (smaller,
    /// larger), the order the tissue keys its nodal bars by.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.nodes.len();
        (0..n).map(move |k| {
            let (a, b) = (self.nodes[k], self.nodes[(k + 1) % n]);
            (a.min(b), a.max(b))
        })
    }

    /// Every boundary vertex once, in loop order.
    pub fn polygon(&self) -> Vec<BoundaryId> {
        (0..self.nodes.len())
            .flat_map(|k| {
                let mut s = self.side(k);
                s.pop();
                s
            })
            .collect()
    }
}

/// Node cycles of the boundary of a triangulation whose triangles are counter-clockwise,
/// each oriented with the tissue on its left and started at its smallest node. The kind
/// is decided by the sign of the enclosed area. Returns an error message when a node is
/// on the boundary twice (a pinched mesh).
pub fn loops_of(
    triangles: &[[usize; 3]],
    centres: &[Vector2<f64>],
) -> Result<Vec<(LoopKind, Vec<usize>)>, String> {
    let mut directed = std::collections::BTreeSet::new();
    for t in triangles {
        for k in 0..3 {
            directed.insert((t[k], t[(k + 1) % 3]));
        }
    }
    let mut next: BTreeMap<usize, usize> = BTreeMap::new();
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) && next.insert(a, b).is_some() {
            return Err(format!("node {a} is on the boundary twice (pinched mesh)"));
        }
    }
    let mut loops = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for &start in next.keys() {
        if seen.contains(&start) {
            continue;
        }
        let mut cycle = vec![start];
        seen.insert(start);
        let mut cur = next[&start];
        while cur != start {
            if !seen.insert(cur) {
                return Err(format!("boundary walk from node {start} does not close"));
            }
            cycle.push(cur);
            cur = *next
                .get(&cur)
                .ok_or_else(|| format!("boundary breaks at node {cur}"))?;
        }
        let pts: Vec<Vector2<f64>> = cycle.iter().map(|&i| centres[i]).collect();
        let kind = if crate::elements::polygon_area(&pts) > 0.0 {
            LoopKind::Outer
        } else {
            LoopKind::Wound
        };
        loops.push((kind, cycle));
    }
    if loops.iter().filter(|l| l.0 == LoopKind::Outer).count() != 1 {
        return Err(format!(
            "expected one outer boundary, found {}",
            loops.iter().filter(|l| l.0 == LoopKind::Outer).count()
        ));
    }
    Ok(loops)
}

/// Reflection of `p` across the line through `a` and `b`.
pub fn reflect(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> Vector2<f64> {
    let t = (b - a).normalize();
    let q = p - a;
    a + t * (2.0 * q.dot(&t)) - q
}

/// Barycentre of a triangle.
pub fn barycentre(x: &[Vector2<f64>], t: [usize; 3]) -> Vector2<f64> {
    (x[t[0]] + x[t[1]] + x[t[2]]) / 3.0
}

/// `count` points strictly between `a` and `b` on the circular arc of sagitta `h`
/// (positive towards `outward`), equally spaced in angle; on the chord when h ≈ 0.
pub fn arc_points(
    a: Vector2<f64>,
    b: Vector2<f64>,
    h: f64,
    outward: Vector2<f64>,
    count: usize,
) -> Vec<Vector2<f64>> {
    let chord = b - a;
    let d = chord.norm();
    let tau = chord / d;
    let mut nu = Vector2::new(-tau.y, tau.x);
    if nu.dot(&outward) < 0.0 {
        nu = -nu;
    }
    let m = (a + b) * 0.5;
    let half = 0.5 * d;
    (1..=count)
        .map(|j| {
            let s = j as f64 / (count + 1) as f64;
            if h.abs() < 1e-12 * d {
                return a + chord * s;
            }
            // Signed radius: the same formula covers arcs bulging either way.
            let r = (half * half + h * h) / (2.0 * h);
            let o = m - nu * (r - h);
            let phi = (half / r).asin();
            let ang = -phi + 2.0 * phi * s;
            o + (nu * ang.cos() + tau * ang.sin()) * r
        })
        .collect()
}
