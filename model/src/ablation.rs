//! Ablation (Fig 3): the cells inside a circle are removed, and the hole they leave
//! becomes the wound loop.

use super::build::{sorted3, VertexKey};
use super::geometry::{loops_of, LoopKind};
use super::{ModelError, Tissue, WoundSite};
use crate::elements::Vector2;
use crate::materials::MaxwellState;
use crate::mesh::{MeshError, Triangulation};

/// The circle of an ablation, to name it in its errors.
#[derive(Clone, Copy)]
struct Circle {
    centre: Vector2<f64>,
    radius: f64,
}

impl Circle {
    fn refuse(self, what: impl Into<String>) -> ModelError {
        ModelError::Wound {
            cx: self.centre.x,
            cy: self.centre.y,
            radius: self.radius,
            what: what.into(),
        }
    }
}

/// The tissue that is left: its triangulation, the old index of each new cell (`map`
/// maps old to new), its centres and the wound loop's cells.
struct Cut {
    mesh: Triangulation,
    map: Vec<Option<usize>>,
    centres: Vec<Vector2<f64>>,
    wound_nodes: Vec<usize>,
}

impl Tissue {
    /// Removes the cells whose centres lie inside the circle (Fig 3). The new wound-edge
    /// cells get boundary vertices that keep each cell's current area, and the new
    /// wound-edge bars start in the homeostatic state ε = ε_V (they replace junctions that
    /// were at that state), so that the wound recoils from the tension they lost.
    pub fn ablate(&mut self, centre: Vector2<f64>, radius: f64) -> Result<usize, ModelError> {
        self.ablate_interruptible(centre, radius, &|| false)
    }

    /// [`Tissue::ablate`] that asks `interrupted` while the wound edge is dressed and the
    /// groups are rebuilt (a trial ablation of a large tissue takes seconds). After
    /// [`ModelError::Interrupted`] the tissue is half cut: drop it.
    pub fn ablate_interruptible(
        &mut self,
        centre: Vector2<f64>,
        radius: f64,
        interrupted: &dyn Fn() -> bool,
    ) -> Result<usize, ModelError> {
        let circle = Circle { centre, radius };
        if !(radius.is_finite() && radius > 0.0 && centre.x.is_finite() && centre.y.is_finite()) {
            return Err(circle.refuse("is not a finite circle of positive radius"));
        }
        if self.wound.is_some() {
            return Err(circle.refuse("is a second ablation: one wound per tissue"));
        }
        self.sync_state();
        // The far field stands for intact tissue: its moduli come from the patch before the cut.
        let far_field = match self.params.boundary.outer {
            super::OuterBoundary::FarField => Some(self.far_field_moduli()?),
            _ => None,
        };
        let remove = self.cells_inside(circle)?;
        let n_removed = remove.iter().filter(|&&r| r).count();
        // Current areas, by old cell index, to be kept by the wound-edge cells.
        let areas: Vec<f64> = (0..self.centres.len())
            .map(|i| self.system.cell_area(i))
            .collect();
        let cut = self.cut(&remove, circle)?;
        self.renumber_keyed_state(&cut.map, &remove);
        let survivors: Vec<usize> = (0..remove.len()).filter(|&i| !remove[i]).collect();
        let Cut {
            mesh,
            centres,
            wound_nodes,
            ..
        } = cut;
        self.mesh = mesh;
        self.centres = centres;
        let wound_area = |c: usize| areas[survivors[c]];
        let (lp, _) = self.dress_loop(LoopKind::Wound, wound_nodes, &wound_area, interrupted)?;
        self.loops.push(lp);
        self.wound = Some(WoundSite { centre, radius });
        self.rebuild_interruptible(interrupted)?;
        self.start_wound_edge_homeostatic();
        if let Some(m) = far_field {
            self.attach_far_field(&m)?;
        }
        Ok(n_removed)
    }

    /// Which cells the circle removes; an error if none, or if it reaches the outer edge.
    fn cells_inside(&self, circle: Circle) -> Result<Vec<bool>, ModelError> {
        let remove: Vec<bool> = self
            .centres
            .iter()
            .map(|p| (p - circle.centre).norm() < circle.radius)
            .collect();
        if !remove.contains(&true) {
            return Err(circle.refuse("contains no cell centre"));
        }
        let outer = self.loops.iter().find(|l| l.kind == LoopKind::Outer);
        if outer.is_some_and(|l| l.nodes.iter().any(|&n| remove[n])) {
            return Err(circle.refuse("reaches the tissue edge"));
        }
        Ok(remove)
    }

    /// The triangulation without the removed cells, which must leave exactly one interior
    /// hole and the outer edge as it was.
    fn cut(&self, remove: &[bool], circle: Circle) -> Result<Cut, ModelError> {
        let (mesh, map) = self
            .mesh
            .remove_nodes(&self.centres, remove)
            .map_err(|e| match e {
                MeshError::WoundReachesEdge { .. } => circle.refuse("reaches the tissue edge"),
                e => circle.refuse(format!("leaves {e}")),
            })?;
        let centres: Vec<Vector2<f64>> = (0..remove.len())
            .filter(|&i| !remove[i])
            .map(|i| self.centres[i])
            .collect();
        let new_loops = loops_of(mesh.triangles(), &centres)
            .map_err(|e| circle.refuse(format!("leaves {e}")))?;
        let n_wound = new_loops.iter().filter(|l| l.0 == LoopKind::Wound).count();
        if n_wound != 1 {
            return Err(circle.refuse(format!(
                "leaves {n_wound} holes: it must cut one interior hole"
            )));
        }
        let outer = self.loops.iter().find(|l| l.kind == LoopKind::Outer);
        let old_outer_len = outer.map_or(0, |l| l.len());
        let new_outer = new_loops.iter().find(|l| l.0 == LoopKind::Outer);
        if new_outer.map_or(0, |l| l.1.len()) != old_outer_len {
            return Err(circle.refuse("reaches the tissue edge"));
        }
        let wound_nodes = new_loops
            .into_iter()
            .find(|l| l.0 == LoopKind::Wound)
            .map(|l| l.1)
            .unwrap_or_default();
        Ok(Cut {
            mesh,
            map,
            centres,
            wound_nodes,
        })
    }

    /// Renumbers every state keyed by cell (rest lengths, reference areas, the loops'
    /// cells) from the old cells to the survivors (`map`), dropping the removed cells'.
    fn renumber_keyed_state(&mut self, map: &[Option<usize>], remove: &[bool]) {
        let m = |i: usize| map[i];
        let key = |v: VertexKey| match v {
            VertexKey::Tri(t) => Some(VertexKey::Tri(sorted3([m(t[0])?, m(t[1])?, m(t[2])?]))),
            f => Some(f),
        };
        self.nodal_rest = std::mem::take(&mut self.nodal_rest)
            .into_iter()
            .filter_map(|((i, j), l)| Some(((m(i)?, m(j)?), l)))
            .collect();
        self.vertex_rest = std::mem::take(&mut self.vertex_rest)
            .into_iter()
            .filter_map(|((a, b), l)| {
                let (a, b) = (key(a)?, key(b)?);
                Some((if a <= b { (a, b) } else { (b, a) }, l))
            })
            .collect();
        self.reference_area = (0..remove.len())
            .filter(|&i| !remove[i])
            .map(|i| self.reference_area[i])
            .collect();
        for l in &mut self.loops {
            for n in &mut l.nodes {
                *n = m(*n).expect("outer loop nodes survive");
            }
        }
    }

    /// The wound edge's new bars at ε = ε_V: they replace junctions that were at that
    /// state.
    fn start_wound_edge_homeostatic(&mut self) {
        let b = &mut self.system;
        for &i in &b.new_vertex {
            let p = b.vertex.points(i, &b.x);
            let bar = &mut b.vertex.elements[i];
            bar.state = MaxwellState {
                rest_length: bar.length_at(&p) / (1.0 + self.params.material.eps_v),
            };
        }
        b.new_vertex.clear();
        // Every later rebuild (the far field's attach, a release, a remodel) starts from
        // the keyed state: without this the new bars come back stress-free.
        self.sync_state();
    }

    /// Sets the contractility of the nodal bars from a wound-edge cell to a cell off the
    /// edge (`wound.edge_cytoplasm = "relaxed_contractility"`, docs/MODEL.md §7), in place,
    /// and keeps it for every later rebuild, which applies it to the wound edge of the
    /// moment: a cell that joins the edge has its outward bars set, one that leaves it
    /// gets ε_D back. None: ε_D again. The chords between two edge cells are not touched.
    /// A contractility the law refuses (ε_c ≤ −1, not finite) is an error naming it, and
    /// leaves the tissue as it was.
    pub fn set_edge_nodal_contractility(&mut self, c: Option<f64>) -> Result<(), ModelError> {
        let eps_d = self.params.material.eps_d;
        // Checked on every bar before any is changed: a refused value changes nothing.
        self.outward_edge_nodal(c.unwrap_or(eps_d), false)?;
        self.edge_nodal_contractility = c;
        self.outward_edge_nodal(c.unwrap_or(eps_d), true)?;
        Ok(())
    }

    /// After a rebuild: gives the nodal bars from a wound-edge cell to a cell off the edge
    /// the contractility `edge_nodal_contractility`, if it is set (the build gave them
    /// ε_D); returns how many bars that is.
    pub(crate) fn apply_edge_nodal_contractility(&mut self) -> Result<usize, ModelError> {
        match self.edge_nodal_contractility {
            None => Ok(0),
            Some(c) => self.outward_edge_nodal(c, true),
        }
    }

    /// The nodal bars with exactly one end on the wound loop: each one's law with
    /// contractility `c` is checked, and with `set` becomes the bar's. Returns how many.
    fn outward_edge_nodal(&mut self, c: f64, set: bool) -> Result<usize, ModelError> {
        use crate::materials::Material;
        let Some(wound) = self.loops.iter().find(|l| l.kind == LoopKind::Wound) else {
            return Ok(0);
        };
        let edge: std::collections::BTreeSet<usize> = wound.nodes.iter().copied().collect();
        let b = &mut self.system;
        let mut n = 0;
        for (bar, &(i, j)) in b.nodal.elements.iter_mut().zip(&b.nodal_keys) {
            if edge.contains(&i) != edge.contains(&j) {
                let mut law = bar.material;
                law.maxwell_mut().contractility = c;
                law.validate()
                    .map_err(crate::elements::ElementError::from)?;
                if set {
                    bar.material = law;
                }
                n += 1;
            }
        }
        Ok(n)
    }

    /// Sets every nodal bar with an end in a wound-edge cell stress-free, L = l, in the
    /// current configuration (`wound.edge_cytoplasm = "stress_free"`, docs/MODEL.md §7):
    /// called right after [`Tissue::ablate`], before the instantaneous response, it takes
    /// the cytoplasm's homeostatic pull off the wound edge at the cut. Returns how many
    /// bars it set (none without a wound).
    pub fn relax_wound_edge_nodal(&mut self) -> usize {
        let Some(wound) = self.loops.iter().find(|l| l.kind == LoopKind::Wound) else {
            return 0;
        };
        let edge: std::collections::BTreeSet<usize> = wound.nodes.iter().copied().collect();
        let b = &mut self.system;
        let mut n = 0;
        for (k, &(i, j)) in b.nodal_keys.iter().enumerate() {
            if edge.contains(&i) || edge.contains(&j) {
                let p = b.nodal.points(k, &b.x);
                let bar = &mut b.nodal.elements[k];
                bar.state = MaxwellState {
                    rest_length: bar.length_at(&p),
                };
                n += 1;
            }
        }
        // The keyed state is what every later rebuild starts from.
        self.sync_state();
        n
    }
}
