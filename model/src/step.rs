//! Construction, time steps with Δt cutting, commits and observables.

use super::build::TissueSystem;
use super::geometry::{loops_of, LoopKind};
use super::{BoundaryId, FreeSide, ModelError, Params, Tissue};
use crate::assembly::ElementSet;
use crate::element_system::ElementSystem;
use crate::elements::{arc_segments, polygon_area, Vector2};
use crate::linsolve::LinearSolver;
use crate::mesh::Triangulation;
use crate::newton::SystemError;
use crate::stepping::{self, Evolving, StepError, StepOptions};
use std::collections::BTreeMap;

fn keyed_rest<K: Ord + Copy>(
    keys: &[K],
    bars: &[crate::elements::Bar<super::BarLaw>],
) -> BTreeMap<K, f64> {
    keys.iter()
        .zip(bars)
        .map(|(&k, e)| (k, e.state.rest_length))
        .collect()
}

pub use crate::stepping::StepReport;

impl Evolving for Tissue {
    type Step<'a> = ElementSystem<'a>;
    type Remesh = super::RemodelReport;

    fn step_system(&mut self, dt: f64) -> Result<(ElementSystem<'_>, Vec<f64>), SystemError> {
        let x = self.system.x.clone();
        let (assembler, sets) = self.system.split();
        Ok(ElementSystem::starting_at(assembler, sets.to_vec(), x, dt))
    }

    fn accept(&mut self, u: &[f64], _dt: f64) -> Result<(), String> {
        let saved = self.system.x.clone();
        self.system.assembler.dofs().scatter(u, &mut self.system.x);
        self.system.follow_rim();
        match self.inversion() {
            Some(reason) => {
                self.system.x = saved;
                Err(reason)
            }
            None => Ok(()),
        }
    }

    fn commit(&mut self, dt: f64) -> Result<(), SystemError> {
        Ok(Tissue::commit(self, dt)?)
    }

    fn remesh(&mut self, _time: f64) -> Result<super::RemodelReport, SystemError> {
        Ok(self.remodel()?)
    }

    fn remesh_along(&mut self) -> Result<usize, SystemError> {
        Ok(self.flip_along_response()?.flips)
    }
}

impl Tissue {
    /// A tissue on the cell centres `centres` triangulated by `mesh`, with every bar
    /// stress-free, interior cells' reference areas equal to their areas, and boundary
    /// cells dressed with arcs so that their area is the mean interior area.
    pub fn new(
        params: Params,
        centres: Vec<Vector2<f64>>,
        mesh: Triangulation,
    ) -> Result<Self, ModelError> {
        Self::new_interruptible(params, centres, mesh, &|| false)
    }

    /// [`Tissue::new`] that asks `interrupted` between its stages, once per cell while the
    /// reference areas are computed and the boundary is dressed, and in the element groups
    /// ([`TissueSystem::new_interruptible`]): `true` ends it with [`ModelError::Interrupted`].
    pub fn new_interruptible(
        params: Params,
        centres: Vec<Vector2<f64>>,
        mesh: Triangulation,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<Self, ModelError> {
        let loops = loops_of(mesh.triangles(), &centres).map_err(ModelError::Geometry)?;
        if interrupted() {
            return Err(ModelError::Interrupted);
        }
        let nc = centres.len();
        let mut t = Self {
            params,
            centres,
            mesh,
            loops: Vec::new(),
            boundary_positions: BTreeMap::new(),
            next_boundary_id: 0,
            nodal_rest: BTreeMap::new(),
            vertex_rest: BTreeMap::new(),
            reference_area: vec![0.0; nc],
            area_scale: 1.0,
            purse_contractility: None,
            edge_nodal_contractility: None,
            wound: None,
            n_remodel: 0,
            far_field: BTreeMap::new(),
            rim_weights: BTreeMap::new(),
            cut_loads: BTreeMap::new(),
            cut_load_scale: 0.0,
            system: TissueSystem::placeholder(),
            gdt_adjacency: Default::default(),
        };
        let on_boundary: std::collections::BTreeSet<usize> =
            loops.iter().flat_map(|l| l.1.iter().copied()).collect();
        let mut interior = Vec::new();
        let fans = super::boundary::Fans::new(t.mesh.triangles());
        for i in 0..nc {
            if interrupted() {
                return Err(ModelError::Interrupted);
            }
            if !on_boundary.contains(&i) {
                let v = fans.vertices(t.mesh.triangles(), &t.centres, i, None)?;
                t.reference_area[i] = polygon_area(&v);
                interior.push(t.reference_area[i]);
            }
        }
        if interior.is_empty() {
            return Err(ModelError::Geometry(
                "the tissue has no interior cell".into(),
            ));
        }
        let mean = interior.iter().sum::<f64>() / interior.len() as f64;
        for (kind, nodes) in loops {
            let (lp, reached) = t.dress_loop(kind, nodes, &|_| mean, interrupted)?;
            for (k, &n) in lp.nodes.iter().enumerate() {
                t.reference_area[n] = reached[k];
            }
            t.loops.push(lp);
        }
        t.system = TissueSystem::new_interruptible(&t, interrupted)?;
        Ok(t)
    }

    /// Copies positions and internal states from the element groups into the keyed state,
    /// before a topology change.
    pub(crate) fn sync_state(&mut self) {
        let b = &self.system;
        self.centres.copy_from_slice(&b.x[..b.n_cells]);
        for (k, id) in b.boundary_ids.iter().enumerate() {
            self.boundary_positions.insert(*id, b.x[b.n_cells + k]);
        }
        self.nodal_rest = keyed_rest(&b.nodal_keys, &b.nodal.elements);
        self.vertex_rest = keyed_rest(&b.vertex_keys, &b.vertex.elements);
        for (key, s) in b.support_keys.iter().zip(&b.support.elements) {
            self.far_field.insert(*key, s.clone());
        }
    }

    /// A copy rebuilt from its keyed state alone ([`Tissue::keyed_state`], with every
    /// bar's rate): what a checkpoint that stores the keyed state restores, and it steps
    /// on bit for bit, also with fluidisation (docs/PERFORMANCE.md, resumable runs).
    pub fn rebuilt_from_keyed_state(&self) -> Result<Tissue, ModelError> {
        Tissue::from_keyed_state(self.params.clone(), self.keyed_state())
    }

    /// Rebuilds the groups after the keyed state or topology changed.
    pub(crate) fn rebuild(&mut self) -> Result<(), ModelError> {
        self.rebuild_interruptible(&|| false)
    }

    /// [`Tissue::rebuild`] asking `interrupted` as [`TissueSystem::new_interruptible`] does.
    pub(crate) fn rebuild_interruptible(
        &mut self,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<(), ModelError> {
        self.system = TissueSystem::new_interruptible(self, interrupted)?;
        self.apply_edge_nodal_contractility()?;
        Ok(())
    }

    /// Sets the contractility of the purse-string bars (wound-edge arcs, and with
    /// `purse_string.network = "junctions_and_cytoplasm"` the nodal bars along the wound),
    /// in place.
    pub fn set_purse_contractility(&mut self, c: Option<f64>) {
        self.purse_contractility = c;
        let eps = c.unwrap_or(self.params.material.eps_v);
        for (bar, role) in self
            .system
            .vertex
            .elements
            .iter_mut()
            .zip(&self.system.vertex_roles)
        {
            if let super::BarRole::Arc { wound: true, .. } = role {
                bar.material.maxwell_mut().contractility = eps;
            }
        }
        let front = self.purse_nodal_edges();
        if front.is_empty() {
            return;
        }
        let on_front = self.nodal_contractility(true);
        for (bar, key) in self
            .system
            .nodal
            .elements
            .iter_mut()
            .zip(&self.system.nodal_keys)
        {
            if front.contains(key) {
                bar.material.maxwell_mut().contractility = on_front;
            }
        }
    }

    /// The nodal edges that carry the purse string: consecutive cells of the wound's
    /// edge, each as (smaller, larger) node; none unless the configuration puts the purse
    /// string on the cytoplasm network too.
    pub(crate) fn purse_nodal_edges(&self) -> std::collections::BTreeSet<(usize, usize)> {
        if self.params.purse_string.network != crate::PurseNetwork::JunctionsAndCytoplasm {
            return Default::default();
        }
        self.wound_loop()
            .map(|l| l.edges().collect())
            .unwrap_or_default()
    }

    /// A nodal bar's contractility: the purse string's once it acts, on the wound front;
    /// ε_D otherwise. One value for the whole front, junctions and cytoplasm alike: the
    /// paper gives "the edges at the wound front" one ε_w.
    pub(crate) fn nodal_contractility(&self, on_front: bool) -> f64 {
        match (on_front, self.purse_contractility) {
            (true, Some(c)) => c,
            _ => self.params.material.eps_d,
        }
    }

    /// Sets the multiplier on every reference area, in place.
    pub fn set_area_scale(&mut self, s: f64) {
        self.area_scale = s;
        for (i, c) in self.system.cells.elements.iter_mut().enumerate() {
            c.reference_area = self.reference_area[i] * s;
        }
    }

    fn commit(&mut self, dt: f64) -> Result<(), ModelError> {
        let b = &mut self.system;
        b.nodal.commit(&b.x, dt)?;
        b.vertex.commit(&b.x, dt)?;
        b.cells.commit(&b.x, dt)?;
        b.drag.commit(&b.x, dt)?;
        b.support.commit(&b.x, dt)?;
        b.cut_loads.commit(&b.x, dt)?;
        Ok(())
    }

    /// Advances by `dt`: solve equilibrium (Eq 5), then commit the rest lengths. A failed
    /// solve restores the positions and is retried as two half steps, at most
    /// `options.max_cuts` halvings deep (the core's [`stepping::step`]).
    pub fn step(
        &mut self,
        time: f64,
        dt: f64,
        options: &StepOptions,
        linear: &mut LinearSolver,
    ) -> Result<StepReport, ModelError> {
        stepping::step(self, time, dt, options, linear).map_err(|e| match e {
            StepError::Failed {
                time,
                dt,
                cuts,
                reason,
            } => ModelError::Step {
                time,
                dt,
                cuts,
                reason,
            },
            // A commit error is the model's own (`Tissue::commit`), passed through as it
            // was raised.
            StepError::Commit { source, .. } => match source.downcast::<ModelError>() {
                Ok(e) => *e,
                Err(e) => ModelError::Geometry(e.to_string()),
            },
            e => ModelError::Geometry(e.to_string()),
        })
    }

    /// Why the positions `x` are refused although they solve the step: a converged step
    /// that turns a cell-centre triangle inside out is as unusable as a diverged one, the
    /// triangulation would no longer describe the tissue.
    fn inversion(&self) -> Option<String> {
        let t = self.inverted_triangle()?;
        let tri = self.mesh.triangles()[t];
        let on_wound_edge = self
            .wound_loop()
            .is_some_and(|l| tri.iter().all(|n| l.nodes.contains(n)));
        Some(format!(
            "cell-centre triangle {tri:?} turned inside out{}",
            if on_wound_edge {
                " (all three of its cells are on the wound edge)"
            } else {
                ""
            }
        ))
    }

    /// The first cell-centre triangle with non-positive area at the current positions.
    pub fn inverted_triangle(&self) -> Option<usize> {
        let x = &self.system.x[..self.system.n_cells];
        match crate::mesh::check_orientation(self.mesh.n_nodes, self.mesh.triangles(), x) {
            Err(crate::mesh::MeshError::NonPositiveArea { triangle, .. }) => Some(triangle),
            _ => None,
        }
    }

    /// Area enclosed by the wound's boundary vertices, A(t); zero once closed.
    pub fn wound_area(&self) -> f64 {
        let Some(l) = self.wound_loop() else {
            return 0.0;
        };
        let at = |ids: &[BoundaryId]| -> Vec<Vector2<f64>> {
            ids.iter()
                .map(|id| self.system.x[self.system.node_of[id]])
                .collect()
        };
        let polygon = polygon_area(&at(&l.polygon())).abs();
        if self.params.material.free_side == FreeSide::Chords {
            return polygon;
        }
        // What a cell's arc adds to the cell it takes from the wound.
        let arcs: f64 = (0..l.len()).map(|k| arc_segments(&at(&l.side(k)))).sum();
        polygon - arcs
    }

    /// Whether a cell-centre triangle joins a cell of the wound edge to a cell of the outer
    /// edge: the wound has grown through the patch to its rim, so there is no intact tissue
    /// left between the two that the outer boundary condition could stand for.
    pub fn wound_meets_rim(&self) -> bool {
        let on = |kind: LoopKind| -> std::collections::BTreeSet<usize> {
            self.loops
                .iter()
                .filter(|l| l.kind == kind)
                .flat_map(|l| l.nodes.iter().copied())
                .collect()
        };
        let (wound, outer) = (on(LoopKind::Wound), on(LoopKind::Outer));
        !wound.is_empty()
            && self
                .mesh
                .triangles()
                .iter()
                .any(|t| t.iter().any(|n| wound.contains(n)) && t.iter().any(|n| outer.contains(n)))
    }

    /// (elastic W_E = W_D + W_V, area W_A) at the committed state.
    pub fn energies(&self) -> Result<(f64, f64), ModelError> {
        let b = &self.system;
        let sum = |g: &dyn ElementSet| -> Result<f64, ModelError> {
            let mut s = 0.0;
            for i in 0..g.len() {
                s += g.stencil(i).energy(g.element(i), &b.x, 0.0)?;
            }
            Ok(s)
        };
        Ok((sum(&b.nodal)? + sum(&b.vertex)?, sum(&b.cells)?))
    }

    /// Elastic energy of the bars whose midpoints lie within `radius` of `centre`, at
    /// Δt = 0: the energy of a fixed region of the plane (a control volume), so that
    /// the wound's neighbourhood can be told from the whole patch.
    pub fn elastic_energy_within(
        &self,
        centre: Vector2<f64>,
        radius: f64,
    ) -> Result<f64, ModelError> {
        let b = &self.system;
        let mut total = 0.0;
        for g in [&b.nodal, &b.vertex] {
            for i in 0..g.elements.len() {
                let (a, z) = g.elements[i].end_points(&g.points(i, &b.x));
                if (0.5 * (a + z) - centre).norm() < radius {
                    total += g.stencil(i).energy(g.element(i), &b.x, 0.0)?;
                }
            }
        }
        Ok(total)
    }

    /// max |A − A₀|/A₀ over the cells.
    pub fn max_area_change(&self) -> f64 {
        let b = &self.system;
        (0..b.cells.elements.len())
            .map(|i| {
                b.cells.elements[i]
                    .relative_change(&b.cells.points(i, &b.x))
                    .abs()
            })
            .fold(0.0, f64::max)
    }

    /// max |ε − ε_c| / ε_c over all bars at the committed state: the distance from the
    /// homeostatic state that ends preconditioning.
    pub fn max_strain_deviation(&self) -> f64 {
        let b = &self.system;
        let mut worst: f64 = 0.0;
        for g in [&b.nodal, &b.vertex] {
            for (i, bar) in g.elements.iter().enumerate() {
                let p = g.points(i, &b.x);
                let strain = bar.length_at(&p) / bar.state.rest_length - 1.0;
                let c = bar.material.maxwell().contractility;
                worst = worst.max((strain - c).abs() / c.abs().max(1e-12));
            }
        }
        worst
    }
}
