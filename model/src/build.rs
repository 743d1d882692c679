//! Element groups from the tissue's geometry, topology and keyed state.

use super::far_field::SupportKey;
use super::geometry::LoopKind;
use super::law::{BarLaw, FreeSide};
use super::OuterBoundary;
use super::{BoundaryId, ModelError, Params, Tissue};
use crate::assembly::{Assembler, ElementSet, Group};
use crate::dofs::DofMap;
use crate::elements::{
    AreaCell, Bar, Drag, Interpolation, MaxwellSupport, PointRef, Stencil, Vector2,
};
use crate::materials::MaxwellBar;
use std::collections::BTreeMap;

mod bars;

use bars::{vertex_interpolation, BarGroups, DofNodes};

/// Identity of a vertex across topology changes: a triangle by its sorted nodes, or an
/// independent boundary vertex by its identifier.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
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

/// The tissue as a system of elements for one topology (`Tissue::system`): the element
/// groups with their keys, the DOF map, the assembler and the positions they act on.
#[derive(Clone)]
pub struct TissueSystem {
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
    /// keyed state and the outputs ([`TissueSystem::follow_rim`]).
    pub followers: Vec<(usize, Vec<(usize, f64)>)>,
    /// Bars that had no state to carry over (filled by the caller: ablation or EPM).
    pub new_nodal: Vec<usize>,
    pub new_vertex: Vec<usize>,
}

impl TissueSystem {
    /// Cell i's area at the current positions, as its element counts it in Eq (8).
    pub fn cell_area(&self, i: usize) -> f64 {
        self.cells.elements[i].area(&self.cells.points(i, &self.x))
    }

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
    pub fn split(&mut self) -> (&mut Assembler, [&dyn ElementSet; 6]) {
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
    pub fn sets(&self) -> [&dyn ElementSet; 6] {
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

/// Where a support or a load keyed `key` acts: a centre, or a boundary vertex as the
/// elements find it ([`DofNodes::boundary`]).
fn key_point(key: SupportKey, nodes: &DofNodes) -> Result<PointRef, ModelError> {
    match key {
        SupportKey::Centre(i) => Ok(PointRef::Node(i)),
        SupportKey::Free(id) if nodes.node_of.contains_key(&id) => Ok(nodes.boundary(&id)),
        SupportKey::Free(id) => Err(ModelError::Geometry(format!(
            "a support or load on boundary vertex {id}, which is gone"
        ))),
    }
}

pub(crate) fn sorted3(t: [usize; 3]) -> [usize; 3] {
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
    let e = &t.params.effects;
    match t.wound {
        Some(w) if e.fluidisation != 1.0 => {
            let d = ((p - w.centre).norm() - w.radius).max(0.0);
            // The decay length is in cell sizes.
            let length = e.fluidisation_length * t.params.cell_size;
            1.0 + (e.fluidisation - 1.0) * (-d / length).exp()
        }
        _ => 1.0,
    }
}

pub(crate) fn nodal_law(p: &Params, factor: f64, contractility: f64) -> BarLaw {
    let m = &p.material;
    let maxwell = MaxwellBar {
        stiffness: m.k_d,
        rate: m.gamma_d * factor,
        contractility,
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

/// The cells: each the fan of its triangles' vertices, closed on a boundary by the
/// cell's free side.
fn cell_group(
    t: &Tissue,
    fans: &[Vec<(usize, usize, usize)>],
    on_loop: &BTreeMap<usize, (usize, usize)>,
    interpolation: &Interpolation,
    nodes: &DofNodes,
    interrupted: &dyn Fn() -> bool,
) -> Result<Group<AreaCell>, ModelError> {
    let mut cells = Group::new();
    for (i, fan) in fans.iter().enumerate() {
        if interrupted() {
            return Err(ModelError::Interrupted);
        }
        let side_of = on_loop.get(&i).map(|&(li, k)| (&t.loops[li], k));
        let start = side_of.map(|(l, k)| l.nodes[(k + 1) % l.len()]);
        let mut pts: Vec<PointRef> = order_fan(fan, start)
            .map_err(ModelError::Geometry)?
            .into_iter()
            .map(PointRef::Vertex)
            .collect();
        let first = pts.len();
        if let Some((l, k)) = side_of {
            pts.extend(l.side(k).iter().map(|id| nodes.boundary(id)));
        }
        let a0 = t.reference_area[i] * t.area_scale;
        let mut cell = AreaCell::new(t.params.material.lambda_a, a0, pts.len())?;
        if side_of.is_some() && t.params.material.free_side == FreeSide::Curves {
            cell = cell.with_arc_side(first, pts.len() - 1 - first)?;
        }
        cells.push(cell, interpolation.stencil(&pts)?);
    }
    Ok(cells)
}

/// The friction of every cell centre with the surroundings (none without drag).
fn drag_group(t: &Tissue) -> Result<Group<Drag>, ModelError> {
    let mut drag = Group::new();
    if t.params.effects.drag > 0.0 {
        for (i, &p) in t.centres.iter().enumerate() {
            drag.push(Drag::new(t.params.effects.drag, p)?, Stencil::direct(&[i]));
        }
    }
    Ok(drag)
}

/// The far field's supports, each at its point, with their keys.
fn support_group(
    t: &Tissue,
    nodes: &DofNodes,
    interpolation: &Interpolation,
) -> Result<(Group<MaxwellSupport>, Vec<SupportKey>), ModelError> {
    let mut support = Group::new();
    let mut support_keys = Vec::new();
    for (&key, s) in &t.far_field {
        support.push(s.clone(), interpolation.stencil(&[key_point(key, nodes)?])?);
        support_keys.push(key);
    }
    Ok((support, support_keys))
}

/// The loads that hold the cut open while it is released, at their current scale.
fn cut_load_group(
    t: &Tissue,
    nodes: &DofNodes,
    interpolation: &Interpolation,
) -> Result<Group<MaxwellSupport>, ModelError> {
    let mut cut_loads = Group::new();
    for (&key, &g) in &t.cut_loads {
        let stencil = interpolation.stencil(&[key_point(key, nodes)?])?;
        let mut load = MaxwellSupport::new(Vec::new(), g * t.cut_load_scale)?;
        let mut at = Vec::with_capacity(1);
        stencil.gather(&nodes.x, &mut at);
        load.origin = at[0];
        cut_loads.push(load, stencil);
    }
    Ok(cut_loads)
}

impl TissueSystem {
    /// Builds every element from `t`. Bars whose key has a stored rest length keep it; the
    /// others start stress-free and are listed in `new_nodal` / `new_vertex`.
    pub fn new(t: &Tissue) -> Result<Self, ModelError> {
        Self::new_interruptible(t, &|| false)
    }

    /// [`TissueSystem::new`] that asks `interrupted` once per nodal bar and once per cell, the
    /// two loops that grow with the tissue, and before the assembler's pattern is built.
    pub fn new_interruptible(
        t: &Tissue,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<Self, ModelError> {
        let nc = t.centres.len();
        let nodes = DofNodes::of(t);
        let interpolation = vertex_interpolation(t.mesh.triangles(), nc, &nodes)?;
        let mut bars = BarGroups::new(t, &interpolation, &nodes.x);
        bars.add_edge_bars(interrupted)?;
        let fans = fans(t.mesh.triangles(), nc);
        let on_loop = bars.add_boundary_bars(&fans, &nodes)?;
        let BarGroups {
            nodal,
            nodal_keys,
            new_nodal,
            vertex,
            vertex_keys,
            vertex_roles,
            new_vertex,
            ..
        } = bars;
        let cells = cell_group(t, &fans, &on_loop, &interpolation, &nodes, interrupted)?;
        let drag = drag_group(t)?;
        let (support, support_keys) = support_group(t, &nodes, &interpolation)?;
        let cut_loads = cut_load_group(t, &nodes, &interpolation)?;
        if interrupted() {
            return Err(ModelError::Interrupted);
        }
        let dofs = dof_map(t, &nodes.node_of, nodes.len())
            .map_err(|e| ModelError::Geometry(e.to_string()))?;
        let assembler = Assembler::new(
            dofs,
            &[&nodal, &vertex, &cells, &drag, &support, &cut_loads],
        )?;
        let followers = nodes
            .following
            .iter()
            .map(|(id, w)| {
                let own = nodes.node_of[id];
                let row = w.iter().map(|&(j, v)| (crate::anchored(j, own), v));
                (own, row.collect())
            })
            .collect();
        let mut built = Self {
            n_cells: nc,
            node_of: nodes.node_of,
            boundary_ids: nodes.boundary_ids,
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
            x: nodes.x,
            followers,
            new_nodal,
            new_vertex,
        };
        built.follow_rim();
        Ok(built)
    }

    /// Moves the rim vertices that follow the centres to where their weights put them.
    pub fn follow_rim(&mut self) {
        for (node, weights) in &self.followers {
            let node = *node;
            // An anchored vertex's own node keeps its constant; elements read the vertex
            // through its row of the interpolation.
            if weights.iter().any(|&(j, _)| j == node) {
                continue;
            }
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
    match (t.params.boundary.outer, t.far_field.is_empty()) {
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
