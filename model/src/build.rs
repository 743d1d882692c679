//! Element groups from the tissue's geometry, topology and keyed state.

use super::far_field::SupportKey;
use super::geometry::{Loop, LoopKind};
use super::law::BarLaw;
use super::OuterBoundary;
use super::{BoundaryId, ModelError, Params, Tissue};
use crate::assembly::{Assembler, Body, Group};
use crate::dofs::DofMap;
use crate::elements::{AreaCell, Bar, Drag, Interpolation, MaxwellSupport, PointRef, Vector2};
use crate::materials::{MaxwellBar, MaxwellState};
use std::collections::BTreeMap;

/// Identity of a vertex across topology changes: a triangle by its sorted nodes, or an
/// independent boundary vertex by its identifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum VertexKey {
    Tri([usize; 3]),
    Free(BoundaryId),
}

/// What a vertex bar represents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BarRole {
    /// Junction between two cells inside the tissue.
    Interior,
    /// Junction from the last interior vertex to a primary boundary vertex.
    Spoke,
    /// A piece of a boundary cell's free side; on the wound edge it carries the purse string.
    Arc { wound: bool, cell: usize },
}

/// The element groups of one topology, with the positions they act on.
#[derive(Clone)]
pub struct Built {
    pub n_cells: usize,
    /// DOF node of each boundary vertex.
    pub node_of: BTreeMap<BoundaryId, usize>,
    pub boundary_ids: Vec<BoundaryId>,
    pub interpolation: Interpolation,
    pub nodal: Group<Bar<BarLaw>>,
    pub nodal_keys: Vec<(usize, usize)>,
    pub vertex: Group<Bar<BarLaw>>,
    pub vertex_keys: Vec<(VertexKey, VertexKey)>,
    pub vertex_roles: Vec<BarRole>,
    pub cells: Group<AreaCell>,
    pub drag: Group<Drag>,
    /// The far field's supports, once attached (`boundary.outer = "far_field"`).
    pub support: Group<MaxwellSupport>,
    pub support_keys: Vec<SupportKey>,
    /// Constant loads that hold the cut open while ablation is released by continuation;
    /// empty otherwise.
    pub cut_loads: Group<MaxwellSupport>,
    pub assembler: Assembler,
    /// Positions of every DOF node: cell centres first, then boundary vertices.
    pub x: Vec<Vector2<f64>>,
    /// Boundary vertices that follow the centres: (DOF node, weights over centres). Their
    /// nodes are fixed, no element refers to them, and `x` keeps their positions for the
    /// keyed state and the outputs ([`Built::follow_rim`]).
    pub followers: Vec<(usize, [(usize, f64); 3])>,
    /// Bars that had no state to carry over (filled by the caller: ablation or EPM).
    pub new_nodal: Vec<usize>,
    pub new_vertex: Vec<usize>,
}

impl Built {
    /// An empty build, for a tissue under construction.
    pub(crate) fn placeholder() -> Self {
        let interpolation = Interpolation::new(0, &[]).expect("empty operator");
        let assembler = Assembler::new(DofMap::all_free(0), &[]).expect("empty pattern");
        Self {
            n_cells: 0,
            node_of: BTreeMap::new(),
            boundary_ids: Vec::new(),
            interpolation,
            nodal: Group::new(),
            nodal_keys: Vec::new(),
            vertex: Group::new(),
            vertex_keys: Vec::new(),
            vertex_roles: Vec::new(),
            cells: Group::new(),
            drag: Group::new(),
            support: Group::new(),
            support_keys: Vec::new(),
            cut_loads: Group::new(),
            assembler,
            x: Vec::new(),
            followers: Vec::new(),
            new_nodal: Vec::new(),
            new_vertex: Vec::new(),
        }
    }

    /// The assembler and the element groups it assembles, borrowed apart so that a
    /// solve can refill the assembler while it reads the groups.
    pub fn split(&mut self) -> (&mut Assembler, [&dyn Body; 6]) {
        (
            &mut self.assembler,
            [
                &self.nodal,
                &self.vertex,
                &self.cells,
                &self.drag,
                &self.support,
                &self.cut_loads,
            ],
        )
    }

    /// Every element group, in the order the assembler sees them.
    pub fn bodies(&self) -> [&dyn Body; 6] {
        [
            &self.nodal,
            &self.vertex,
            &self.cells,
            &self.drag,
            &self.support,
            &self.cut_loads,
        ]
    }
}

/// Where elements find boundary vertex `id`: its own DOF node, or, for a rim vertex that
/// follows the centres, its row of the interpolation (after the `n_triangles` rows of the
/// triangles' vertices).
fn boundary_point(
    t: &Tissue,
    node_of: &BTreeMap<BoundaryId, usize>,
    n_triangles: usize,
    id: &BoundaryId,
) -> PointRef {
    let node = node_of[id];
    if t.rim_weights.contains_key(id) {
        PointRef::Vertex(n_triangles + node - t.centres.len())
    } else {
        PointRef::Node(node)
    }
}

/// The single point of a one-point stencil at positions `x`.
fn stencil_point(stencil: &crate::elements::Stencil, x: &[Vector2<f64>]) -> Vector2<f64> {
    let mut p = Vec::with_capacity(1);
    stencil.gather(x, &mut p);
    p[0]
}

fn sorted3(t: [usize; 3]) -> [usize; 3] {
    let mut s = t;
    s.sort_unstable();
    s
}

fn pair<T: Ord>(a: T, b: T) -> (T, T) {
    if a <= b {
        (a, b)
    } else {
        (b, a)
    }
}

/// Triangles around `node`, counter-clockwise, each with the corner that follows and
/// precedes the node.
fn fans(triangles: &[[usize; 3]], n: usize) -> Vec<Vec<(usize, usize, usize)>> {
    let mut inc = vec![Vec::new(); n];
    for (ti, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            inc[t[k]].push((ti, t[(k + 1) % 3], t[(k + 2) % 3]));
        }
    }
    inc
}

fn order_fan(
    items: &[(usize, usize, usize)],
    start_from: Option<usize>,
) -> Result<Vec<usize>, String> {
    let first = match start_from {
        Some(f) => items.iter().position(|it| it.1 == f),
        None => (!items.is_empty()).then_some(0),
    }
    .ok_or("a boundary cell has no triangle on its boundary edge")?;
    let mut out = vec![items[first].0];
    let mut to = items[first].2;
    while out.len() < items.len() {
        let Some(nx) = items.iter().find(|it| it.1 == to) else {
            break;
        };
        out.push(nx.0);
        to = nx.2;
    }
    if out.len() != items.len() {
        return Err("a cell's triangles do not form one fan".into());
    }
    Ok(out)
}

/// Effective rate factor for fluidisation at point `p`.
pub(crate) fn rate_factor(t: &Tissue, p: Vector2<f64>) -> f64 {
    match t.wound {
        Some(w) if t.params.fluidisation != 1.0 => {
            let d = ((p - w.centre).norm() - w.radius).max(0.0);
            1.0 + (t.params.fluidisation - 1.0) * (-d / t.params.fluidisation_length).exp()
        }
        _ => 1.0,
    }
}

pub(crate) fn nodal_law(p: &Params, factor: f64) -> BarLaw {
    let m = &p.material;
    let maxwell = MaxwellBar {
        stiffness: m.k_d,
        rate: m.gamma_d * factor,
        contractility: m.eps_d,
    };
    BarLaw::new(
        m.bar_energy,
        m.step_force,
        maxwell,
        p.reference_lengths().nodal,
    )
}

pub(crate) fn vertex_law(p: &Params, factor: f64, contractility: f64) -> BarLaw {
    let m = &p.material;
    let maxwell = MaxwellBar {
        stiffness: m.k_v,
        rate: m.gamma_v * factor,
        contractility,
    };
    BarLaw::new(
        m.bar_energy,
        m.step_force,
        maxwell,
        p.reference_lengths().vertex,
    )
}

impl Built {
    /// Builds every element from `t`. Bars whose key has a stored rest length keep it; the
    /// others start stress-free and are listed in `new_nodal` / `new_vertex`.
    pub fn new(t: &Tissue) -> Result<Self, ModelError> {
        Self::new_interruptible(t, &|| false)
    }

    /// [`Built::new`] that asks `interrupted` once per nodal bar and once per cell, the
    /// two loops that grow with the tissue, and before the assembler's pattern is built.
    pub fn new_interruptible(
        t: &Tissue,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<Self, ModelError> {
        let nc = t.centres.len();
        let tris = t.mesh.triangles();
        let geo = |m: String| ModelError::Geometry(m);
        // DOF nodes: centres, then boundary vertices in loop order.
        let mut boundary_ids = Vec::new();
        for l in &t.loops {
            boundary_ids.extend(l.polygon());
        }
        let node_of: BTreeMap<BoundaryId, usize> = boundary_ids
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, nc + k))
            .collect();
        let n_nodes = nc + boundary_ids.len();
        let mut x = t.centres.clone();
        for id in &boundary_ids {
            x.push(t.boundary_positions[id]);
        }
        // Vertices: one per triangle, then one per boundary vertex.
        let mut rows: Vec<Vec<(usize, f64)>> = tris
            .iter()
            .map(|tr| tr.iter().map(|&i| (i, 1.0 / 3.0)).collect())
            .collect();
        rows.extend(
            boundary_ids
                .iter()
                .enumerate()
                .map(|(k, id)| match t.rim_weights.get(id) {
                    Some(w) => w.to_vec(),
                    None => vec![(nc + k, 1.0)],
                }),
        );
        let interpolation = Interpolation::new(n_nodes, &rows)?;
        let tri_key: Vec<VertexKey> = tris.iter().map(|&tr| VertexKey::Tri(sorted3(tr))).collect();
        let point_of = |id: &BoundaryId| boundary_point(t, &node_of, tris.len(), id);
        let bnode = |id: &BoundaryId| point_of(id);

        // Nodal bars on every edge; vertex bars across every interior edge.
        let mut edge_tris: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
        for (ti, tr) in tris.iter().enumerate() {
            for k in 0..3 {
                edge_tris
                    .entry(pair(tr[k], tr[(k + 1) % 3]))
                    .or_default()
                    .push(ti);
            }
        }
        let mut nodal = Group::new();
        let mut nodal_keys = Vec::new();
        let mut new_nodal = Vec::new();
        let mut vertex = Group::new();
        let mut vertex_keys = Vec::new();
        let mut vertex_roles = Vec::new();
        let mut new_vertex = Vec::new();
        let mut add_vertex_bar = |a: (VertexKey, PointRef),
                                  b: (VertexKey, PointRef),
                                  role: BarRole,
                                  contractility: f64|
         -> Result<(), ModelError> {
            let stencil = interpolation.stencil(&[a.1, b.1])?;
            let key = pair(a.0, b.0);
            let pts = {
                let mut p = Vec::new();
                stencil.gather(&x, &mut p);
                p
            };
            let law = vertex_law(
                &t.params,
                rate_factor(t, (pts[0] + pts[1]) * 0.5),
                contractility,
            );
            let bar = match t.vertex_rest.get(&key) {
                Some(&rest_length) => Bar::new(law, MaxwellState { rest_length })?,
                None => {
                    new_vertex.push(vertex.elements.len());
                    Bar::stress_free(law, (pts[1] - pts[0]).norm())?
                }
            };
            vertex.push(bar, stencil);
            vertex_keys.push(key);
            vertex_roles.push(role);
            Ok(())
        };
        for (&(i, j), ts) in &edge_tris {
            if interrupted() {
                return Err(ModelError::Interrupted);
            }
            let stencil = interpolation.stencil(&[PointRef::Node(i), PointRef::Node(j)])?;
            let mid = (x[i] + x[j]) * 0.5;
            let law = nodal_law(&t.params, rate_factor(t, mid));
            let bar = match t.nodal_rest.get(&(i, j)) {
                Some(&rest_length) => Bar::new(law, MaxwellState { rest_length })?,
                None => {
                    new_nodal.push(nodal.elements.len());
                    Bar::stress_free(law, (x[j] - x[i]).norm())?
                }
            };
            nodal.push(bar, stencil);
            nodal_keys.push((i, j));
            match ts.as_slice() {
                [a, b] => add_vertex_bar(
                    (tri_key[*a], PointRef::Vertex(*a)),
                    (tri_key[*b], PointRef::Vertex(*b)),
                    BarRole::Interior,
                    t.params.material.eps_v,
                )?,
                [_] => {}
                _ => return Err(geo(format!("edge ({i}, {j}) has {} triangles", ts.len()))),
            }
        }
        // Boundary: spokes to primaries and arcs along each boundary cell.
        let inc = fans(tris, nc);
        let mut on_loop: BTreeMap<usize, (usize, usize)> = BTreeMap::new();
        for (li, l) in t.loops.iter().enumerate() {
            let n = l.len();
            let wound = l.kind == LoopKind::Wound;
            for k in 0..n {
                if on_loop.insert(l.nodes[k], (li, k)).is_some() {
                    return Err(geo(format!("cell {} is on two boundaries", l.nodes[k])));
                }
                let (a, b) = (l.nodes[k], l.nodes[(k + 1) % n]);
                let tk = inc[a]
                    .iter()
                    .find(|it| it.1 == b)
                    .ok_or_else(|| geo(format!("no triangle on boundary edge ({a}, {b})")))?
                    .0;
                let pk = l.primaries[k];
                add_vertex_bar(
                    (tri_key[tk], PointRef::Vertex(tk)),
                    (VertexKey::Free(pk), bnode(&pk)),
                    BarRole::Spoke,
                    t.params.material.eps_v,
                )?;
                let side = l.side(k);
                let c = if wound {
                    t.purse_contractility.unwrap_or(t.params.material.eps_v)
                } else {
                    t.params.material.eps_v
                };
                for w in side.windows(2) {
                    add_vertex_bar(
                        (VertexKey::Free(w[0]), bnode(&w[0])),
                        (VertexKey::Free(w[1]), bnode(&w[1])),
                        BarRole::Arc { wound, cell: a },
                        c,
                    )?;
                }
            }
        }
        // Cells: the fan of vertices, closed by the boundary side on a boundary.
        let mut cells = Group::new();
        for (i, fan) in inc.iter().enumerate() {
            if interrupted() {
                return Err(ModelError::Interrupted);
            }
            let mut pts: Vec<PointRef> = match on_loop.get(&i) {
                None => order_fan(fan, None).map_err(geo)?,
                Some(&(li, k)) => {
                    let l: &Loop = &t.loops[li];
                    order_fan(fan, Some(l.nodes[(k + 1) % l.len()])).map_err(geo)?
                }
            }
            .into_iter()
            .map(PointRef::Vertex)
            .collect();
            if let Some(&(li, k)) = on_loop.get(&i) {
                pts.extend(t.loops[li].side(k).iter().map(bnode));
            }
            let a0 = t.reference_area[i] * t.area_scale;
            let cell = AreaCell::new(t.params.material.lambda_a, a0, pts.len())?;
            cells.push(cell, interpolation.stencil(&pts)?);
        }
        let mut drag = Group::new();
        if t.params.drag > 0.0 {
            for (i, &p) in t.centres.iter().enumerate() {
                drag.push(
                    Drag::new(t.params.drag, p)?,
                    crate::elements::Stencil::direct(&[i]),
                );
            }
        }
        let mut support = Group::new();
        let mut support_keys = Vec::new();
        let key_point = |key: SupportKey| match key {
            SupportKey::Centre(i) => Ok(PointRef::Node(i)),
            SupportKey::Free(id) if node_of.contains_key(&id) => Ok(point_of(&id)),
            SupportKey::Free(id) => Err(geo(format!(
                "a support or load on boundary vertex {id}, which is gone"
            ))),
        };
        for (&key, s) in &t.far_field {
            support.push(s.clone(), interpolation.stencil(&[key_point(key)?])?);
            support_keys.push(key);
        }
        let mut cut_loads = Group::new();
        for (&key, &g) in &t.cut_loads {
            let mut load = MaxwellSupport::new(Vec::new(), g * t.cut_load_scale)?;
            let stencil = interpolation.stencil(&[key_point(key)?])?;
            load.origin = stencil_point(&stencil, &x);
            cut_loads.push(load, stencil);
        }
        if interrupted() {
            return Err(ModelError::Interrupted);
        }
        let dofs = dof_map(t, &node_of, n_nodes).map_err(|e| geo(e.to_string()))?;
        let assembler = Assembler::new(
            dofs,
            &[&nodal, &vertex, &cells, &drag, &support, &cut_loads],
        )?;
        let followers = boundary_ids
            .iter()
            .filter_map(|id| Some((node_of[id], *t.rim_weights.get(id)?)))
            .collect();
        let mut built = Self {
            n_cells: nc,
            node_of,
            boundary_ids,
            interpolation,
            nodal,
            nodal_keys,
            vertex,
            vertex_keys,
            vertex_roles,
            cells,
            drag,
            support,
            support_keys,
            cut_loads,
            assembler,
            x,
            followers,
            new_nodal,
            new_vertex,
        };
        built.follow_rim();
        Ok(built)
    }

    /// Moves the rim vertices that follow the centres to where their weights put them.
    pub fn follow_rim(&mut self) {
        for &(node, weights) in &self.followers {
            self.x[node] = weights.iter().map(|&(j, w)| self.x[j] * w).sum();
        }
    }
}

/// Clamped (and far field before its supports are attached, at ablation): the outer
/// loop's cells and boundary vertices are fixed. Free: three components are pinned (two of
/// one outer cell, one of the outer cell farthest from it) to remove the rigid-body modes
/// and nothing else. Far field with supports: nothing is fixed, the supports hold.
fn dof_map(
    t: &Tissue,
    node_of: &BTreeMap<BoundaryId, usize>,
    n_nodes: usize,
) -> Result<DofMap, crate::dofs::DofError> {
    let mut fixed = vec![false; 2 * n_nodes];
    let outer = t.loops.iter().find(|l| l.kind == LoopKind::Outer);
    let Some(l) = outer else {
        return DofMap::new(n_nodes, &fixed);
    };
    match (t.params.outer, t.far_field.is_empty()) {
        (OuterBoundary::Clamped, _) | (OuterBoundary::FarField, true) => {
            let fix = |f: &mut Vec<bool>, n: usize| {
                f[2 * n] = true;
                f[2 * n + 1] = true;
            };
            for &n in &l.nodes {
                fix(&mut fixed, n);
            }
            for id in l.polygon() {
                fix(&mut fixed, node_of[&id]);
            }
        }
        (OuterBoundary::Free, _) => {
            let a = l.nodes[0];
            let b = *l
                .nodes
                .iter()
                .max_by(|&&p, &&q| {
                    let dp = (t.centres[p] - t.centres[a]).norm();
                    let dq = (t.centres[q] - t.centres[a]).norm();
                    dp.total_cmp(&dq)
                })
                .unwrap_or(&a);
            fixed[2 * a] = true;
            fixed[2 * a + 1] = true;
            let d = t.centres[b] - t.centres[a];
            fixed[2 * b + usize::from(d.x.abs() >= d.y.abs())] = true;
        }
        (OuterBoundary::FarField, false) => {
            for id in l
                .polygon()
                .iter()
                .filter(|id| t.rim_weights.contains_key(id))
            {
                fixed[2 * node_of[id]] = true;
                fixed[2 * node_of[id] + 1] = true;
            }
        }
    }
    DofMap::new(n_nodes, &fixed)
}
