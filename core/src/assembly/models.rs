//! The element models of the element-wise step bound: per block, how far its energy
//! after a step leaves the quadratic model of the last exact tangent.

use super::{Assembler, AssemblyError, ElementSet};
use crate::elements::Vector2;

impl Assembler {
    /// Per block, how much its energy at `x` (the last tangent's positions moved by the
    /// increment `du` of the unknowns) exceeds what its quadratic model at the last
    /// tangent predicts: E_b(x) − E_b − g_bᵀdu_b − ½du_bᵀH_b du_b. Large where the
    /// step crosses a kink of an element (an edge through zero length), small where the
    /// element is smooth on the step's scale.
    pub fn model_errors(
        &self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<(), AssemblyError> {
        self.check_sets(sets)?;
        self.model_errors_of_checked(sets, x, dt, du, errors)
    }

    /// [`Assembler::model_errors`] for sets [`Assembler::check_sets`] accepted and that
    /// cannot have changed since (the caller has held them borrowed since).
    pub(crate) fn model_errors_of_checked(
        &self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<(), AssemblyError> {
        self.check_lengths(x, Some(du))?;
        if self.tangent_energies.len() != self.blocks.len() || errors.len() != self.blocks.len() {
            return Err(AssemblyError::Length {
                what: "the model errors (after a tangent)",
                expected: self.blocks.len(),
                found: errors.len().min(self.tangent_energies.len()),
            });
        }
        let (mut kg, mut kh) = (0, 0);
        let mut points = Vec::new();
        for (i, b) in self.blocks.iter().enumerate() {
            self.gathers.gather(i, x, &mut points);
            let e = sets[b.group]
                .element(b.index)
                .energy(&points, dt)
                .map_err(|source| AssemblyError::Element {
                    group: b.group,
                    index: b.index,
                    source,
                })?;
            let f = b.free.len();
            let g = &self.tangent_grads[kg..kg + f];
            let h = &self.values[kh..kh + f * f];
            let mut model = 0.0;
            for (c, &(_, ec)) in b.free.iter().enumerate() {
                let hd: f64 = b
                    .free
                    .iter()
                    .enumerate()
                    .map(|(r, &(_, er))| h[r * f + c] * du[er])
                    .sum();
                model += du[ec] * (g[c] + 0.5 * hd);
            }
            errors[i] = e - self.tangent_energies[i] - model;
            kg += f;
            kh += f * f;
        }
        Ok(())
    }
}
