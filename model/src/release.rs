//! The instantaneous response to ablation, by continuation (`protocol.ablation_steps`,
//! docs/MODEL.md §7).
//!
//! The cut tissue's Δt = 0 equilibrium is not unique: on the Table 1 disc a clamped patch
//! has a state whose first ring is held taut (A(t_ab) 8.7) and one, 35 energy units lower,
//! whose first ring's radial junctions go slack (A(t_ab) 10.2), and one Newton solve from
//! the cut lands in either depending on the path (the clamp or a stiff support). Releasing
//! the ablated cells' forces in steps follows the equilibrium branch that starts at the
//! intact state, whatever the solver does within a step.

use super::far_field::SupportKey;
use super::{ModelError, StepReport, Tissue};
use crate::linsolve::LinearSolver;
use crate::nodal::nodal_gradient;
use crate::stepping::StepOptions;

impl Tissue {
    /// Solves the response to the cut just made: in one Δt = 0 solve for `steps` = 1 (the
    /// forces of the ablated cells vanish at once), else by releasing those forces in
    /// `steps` equal parts, each solved at Δt = 0.
    pub fn open_wound(
        &mut self,
        steps: usize,
        options: &StepOptions,
        linear: &mut LinearSolver,
    ) -> Result<StepReport, ModelError> {
        if steps <= 1 {
            return self.step(0.0, 0.0, options, linear);
        }
        self.hold_cut()?;
        let mut total = StepReport::default();
        for k in 1..=steps {
            self.scale_cut_loads(1.0 - k as f64 / steps as f64);
            let s = self.step(0.0, 0.0, options, linear)?;
            total.newton_iterations += s.newton_iterations;
            total.residual = s.residual;
            total.substeps += s.substeps;
            total.remeshes_along += s.remeshes_along;
        }
        self.sync_state();
        self.cut_loads.clear();
        self.rebuild()?;
        Ok(total)
    }

    /// Holds the cut tissue where it is by constant loads: on each node, the force the
    /// ablated cells exerted on it, which is the residual of the cut state.
    fn hold_cut(&mut self) -> Result<(), ModelError> {
        self.sync_state();
        let b = &self.system;
        let g = nodal_gradient(&b.sets(), &b.x, 0.0)?;
        let dofs = b.assembler.dofs();
        // A fixed node's residual is a reaction, not a load to hold: on the own node of a
        // ghost rim vertex it is the whole force on the vertex, which its centres carry.
        let free = |node: usize| (0..2).any(|c| dofs.equation(node, c).is_some());
        self.cut_loads = g
            .into_iter()
            .enumerate()
            .filter(|&(node, f)| (f.x != 0.0 || f.y != 0.0) && free(node))
            .map(|(node, f)| {
                let key = if node < b.n_cells {
                    SupportKey::Centre(node)
                } else {
                    SupportKey::Free(b.boundary_ids[node - b.n_cells])
                };
                (key, f)
            })
            .collect();
        self.cut_load_scale = 1.0;
        self.rebuild()
    }

    /// Applies the fraction `scale` of every cut load, in place.
    fn scale_cut_loads(&mut self, scale: f64) {
        self.cut_load_scale = scale;
        for (load, g) in self
            .system
            .cut_loads
            .elements
            .iter_mut()
            .zip(self.cut_loads.values())
        {
            load.load = g * scale;
        }
    }
}
