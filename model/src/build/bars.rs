//! The bar groups of a build: the DOF nodes, the vertices as interpolation rows, a nodal
//! bar on every edge and the junctions (interior, spokes, arcs) between the vertices.

use super::{nodal_law, pair, rate_factor, sorted3, vertex_law, BarRole, VertexKey};
use crate::assembly::Group;
use crate::elements::{Bar, CurveShape, Interpolation, PointRef, Span, Vector2};
use crate::geometry::{Loop, LoopKind};
use crate::law::{BarLaw, FreeSide};
use crate::materials::MaxwellState;
use crate::{anchored, BoundaryId, ModelError, Tissue};
use std::collections::BTreeMap;

/// The DOF nodes of a tissue: cell centres, then boundary vertices in loop order.
pub(super) struct DofNodes {
    pub(super) boundary_ids: Vec<BoundaryId>,
    pub(super) node_of: BTreeMap<BoundaryId, usize>,
    /// Positions of every node.
    pub(super) x: Vec<Vector2<f64>>,
    /// Rim vertices that follow the centres, with their weights (`Tissue::rim_weights`).
    pub(super) following: BTreeMap<BoundaryId, Vec<(usize, f64)>>,
    /// Cell centres, then triangles: where the rows of the boundary vertices begin.
    n_centres: usize,
    n_triangles: usize,
}

impl DofNodes {
    pub(super) fn of(t: &Tissue) -> Self {
        let nc = t.centres.len();
        let mut boundary_ids = Vec::new();
        for l in &t.loops {
            boundary_ids.extend(l.polygon());
        }
        let node_of = boundary_ids
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, nc + k))
            .collect();
        let mut x = t.centres.clone();
        for id in &boundary_ids {
            x.push(t.boundary_positions[id]);
        }
        Self {
            boundary_ids,
            node_of,
            x,
            following: t.rim_weights.clone(),
            n_centres: nc,
            n_triangles: t.mesh.triangles().len(),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.x.len()
    }

    /// Where elements find boundary vertex `id`: its own DOF node, or, for a rim vertex
    /// that follows the centres, its row of the interpolation.
    pub(super) fn boundary(&self, id: &BoundaryId) -> PointRef {
        let node = self.node_of[id];
        if self.following.contains_key(id) {
            PointRef::Vertex(self.n_triangles + node - self.n_centres)
        } else {
            PointRef::Node(node)
        }
    }
}

/// The vertices as rows of the interpolation: one barycentre per triangle, then one per
/// boundary vertex (the node itself, or the centres a following rim vertex is made of).
pub(super) fn vertex_interpolation(
    tris: &[[usize; 3]],
    nc: usize,
    nodes: &DofNodes,
) -> Result<Interpolation, ModelError> {
    let mut rows: Vec<Vec<(usize, f64)>> = tris
        .iter()
        .map(|tr| tr.iter().map(|&i| (i, 1.0 / 3.0)).collect())
        .collect();
    rows.extend(nodes.boundary_ids.iter().enumerate().map(
        |(k, id)| match nodes.following.get(id) {
            Some(w) => w.iter().map(|&(j, v)| (anchored(j, nc + k), v)).collect(),
            None => vec![(nc + k, 1.0)],
        },
    ));
    Ok(Interpolation::new(nodes.len(), &rows)?)
}

/// The triangles on each edge, by sorted node pair.
fn edge_triangles(tris: &[[usize; 3]]) -> BTreeMap<(usize, usize), Vec<usize>> {
    let mut edge_tris: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (ti, tr) in tris.iter().enumerate() {
        for k in 0..3 {
            edge_tris
                .entry(pair(tr[k], tr[(k + 1) % 3]))
                .or_default()
                .push(ti);
        }
    }
    edge_tris
}

/// The two bar groups as they are filled, with their keys, the vertex bars' roles and
/// the bars that had no stored rest length.
pub(super) struct BarGroups<'a> {
    pub(super) t: &'a Tissue,
    pub(super) interpolation: &'a Interpolation,
    pub(super) x: &'a [Vector2<f64>],
    pub(super) tri_key: Vec<VertexKey>,
    pub(super) nodal: Group<Bar<BarLaw>>,
    pub(super) nodal_keys: Vec<(usize, usize)>,
    pub(super) new_nodal: Vec<usize>,
    pub(super) vertex: Group<Bar<BarLaw>>,
    pub(super) vertex_keys: Vec<(VertexKey, VertexKey)>,
    pub(super) vertex_roles: Vec<BarRole>,
    pub(super) new_vertex: Vec<usize>,
}

impl<'a> BarGroups<'a> {
    pub(super) fn new(
        t: &'a Tissue,
        interpolation: &'a Interpolation,
        x: &'a [Vector2<f64>],
    ) -> Self {
        let tris = t.mesh.triangles();
        Self {
            t,
            interpolation,
            x,
            tri_key: tris.iter().map(|&tr| VertexKey::Tri(sorted3(tr))).collect(),
            nodal: Group::new(),
            nodal_keys: Vec::new(),
            new_nodal: Vec::new(),
            vertex: Group::new(),
            vertex_keys: Vec::new(),
            vertex_roles: Vec::new(),
            new_vertex: Vec::new(),
        }
    }

    /// Triangle `k`'s vertex with its identity.
    fn tri_vertex(&self, k: usize) -> (VertexKey, PointRef) {
        (self.tri_key[k], PointRef::Vertex(k))
    }

    /// A vertex bar from `a` to `b`, with its stored rest length or stress-free.
    fn add_vertex_bar(
        &mut self,
        a: (VertexKey, PointRef),
        b: (VertexKey, PointRef),
        role: BarRole,
        contractility: f64,
    ) -> Result<(), ModelError> {
        let key = pair(a.0, b.0);
        self.add_shaped_vertex_bar(key, &[a.1, b.1], CurveShape::Chord, role, contractility)
    }

    /// A vertex bar keyed `key` whose length `shape` reads from `points` (its ends at
    /// `shape.ends()`), with its stored rest length or stress-free.
    fn add_shaped_vertex_bar(
        &mut self,
        key: (VertexKey, VertexKey),
        points: &[PointRef],
        shape: CurveShape,
        role: BarRole,
        contractility: f64,
    ) -> Result<(), ModelError> {
        let t = self.t;
        let stencil = self.interpolation.stencil(points)?;
        let mut pts = Vec::new();
        stencil.gather(self.x, &mut pts);
        let (ea, eb) = shape.ends();
        let factor = rate_factor(t, (pts[ea] + pts[eb]) * 0.5);
        let law = vertex_law(&t.params, factor, contractility);
        let bar = match t.vertex_rest.get(&key) {
            Some(&rest_length) => Bar::curved(law, MaxwellState { rest_length }, shape)?,
            None => {
                self.new_vertex.push(self.vertex.elements.len());
                Bar::stress_free_curved(law, shape.length(&pts)?, shape)?
            }
        };
        self.vertex.push(bar, stencil);
        self.vertex_keys.push(key);
        self.vertex_roles.push(role);
        Ok(())
    }

    /// The bars of free side k of loop `l`: chords, or under `material.free_side =
    /// "curves"` each read along the parabolas through its neighbours on the side.
    fn add_side_bars(
        &mut self,
        l: &Loop,
        k: usize,
        nodes: &DofNodes,
        role: BarRole,
        contractility: f64,
    ) -> Result<(), ModelError> {
        let ids = l.side(k);
        let bars = ids.len() - 1;
        let curved = self.t.params.material.free_side == FreeSide::Curves && bars >= 2;
        for j in 0..bars {
            let (first, shape) = match (curved, j) {
                (false, _) => (j, CurveShape::Chord),
                (true, 0) => (0, CurveShape::Parabola(Span::First)),
                (true, j) if j + 1 == bars => (j - 1, CurveShape::Parabola(Span::Second)),
                (true, j) => (j - 1, CurveShape::Mean),
            };
            let points: Vec<PointRef> = ids[first..first + shape.n_points()]
                .iter()
                .map(|id| nodes.boundary(id))
                .collect();
            let key = pair(VertexKey::Free(ids[j]), VertexKey::Free(ids[j + 1]));
            self.add_shaped_vertex_bar(key, &points, shape, role, contractility)?;
        }
        Ok(())
    }

    /// The nodal bar on edge (i, j), with its stored rest length or stress-free.
    fn add_nodal_bar(&mut self, i: usize, j: usize, contractility: f64) -> Result<(), ModelError> {
        let (t, x) = (self.t, self.x);
        let stencil = self
            .interpolation
            .stencil(&[PointRef::Node(i), PointRef::Node(j)])?;
        let factor = rate_factor(t, (x[i] + x[j]) * 0.5);
        let law = nodal_law(&t.params, factor, contractility);
        let bar = match t.nodal_rest.get(&(i, j)) {
            Some(&rest_length) => Bar::new(law, MaxwellState { rest_length })?,
            None => {
                self.new_nodal.push(self.nodal.elements.len());
                Bar::stress_free(law, (x[j] - x[i]).norm())?
            }
        };
        self.nodal.push(bar, stencil);
        self.nodal_keys.push((i, j));
        Ok(())
    }

    /// A nodal bar on every edge and, across every interior edge, the junction between
    /// its two triangles' vertices.
    pub(super) fn add_edge_bars(
        &mut self,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<(), ModelError> {
        let eps_v = self.t.params.material.eps_v;
        let front = self.t.purse_nodal_edges();
        for (&(i, j), ts) in &edge_triangles(self.t.mesh.triangles()) {
            if interrupted() {
                return Err(ModelError::Interrupted);
            }
            let contractility = self.t.nodal_contractility(front.contains(&pair(i, j)));
            self.add_nodal_bar(i, j, contractility)?;
            match ts.as_slice() {
                [a, b] => self.add_vertex_bar(
                    self.tri_vertex(*a),
                    self.tri_vertex(*b),
                    BarRole::Interior,
                    eps_v,
                )?,
                [_] => {}
                _ => {
                    let what = format!("edge ({i}, {j}) has {} triangles", ts.len());
                    return Err(ModelError::Geometry(what));
                }
            }
        }
        Ok(())
    }

    /// On each boundary loop: a spoke from each boundary cell's last interior vertex to
    /// its primary, and the arcs along its free side (the purse string's on the wound).
    /// Returns the loop and position of every boundary cell.
    pub(super) fn add_boundary_bars(
        &mut self,
        fans: &[Vec<(usize, usize, usize)>],
        nodes: &DofNodes,
    ) -> Result<BTreeMap<usize, (usize, usize)>, ModelError> {
        let t = self.t;
        let geo = ModelError::Geometry;
        let eps_v = t.params.material.eps_v;
        let mut on_loop: BTreeMap<usize, (usize, usize)> = BTreeMap::new();
        for (li, l) in t.loops.iter().enumerate() {
            let n = l.len();
            let wound = l.kind == LoopKind::Wound;
            let arc_contractility = match wound {
                true => t.purse_contractility.unwrap_or(eps_v),
                false => eps_v,
            };
            for k in 0..n {
                if on_loop.insert(l.nodes[k], (li, k)).is_some() {
                    return Err(geo(format!("cell {} is on two boundaries", l.nodes[k])));
                }
                let (a, b) = (l.nodes[k], l.nodes[(k + 1) % n]);
                let tk = fans[a]
                    .iter()
                    .find(|it| it.1 == b)
                    .ok_or_else(|| geo(format!("no triangle on boundary edge ({a}, {b})")))?
                    .0;
                let pk = l.primaries[k];
                let primary = (VertexKey::Free(pk), nodes.boundary(&pk));
                self.add_vertex_bar(self.tri_vertex(tk), primary, BarRole::Spoke, eps_v)?;
                let role = BarRole::Arc { wound, cell: a };
                self.add_side_bars(l, k, nodes, role, arc_contractility)?;
            }
        }
        Ok(on_loop)
    }
}
