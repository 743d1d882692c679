use crate::edge::{edge, length_block, two_point_gradient};
use crate::error::{check_evaluation, check_gradient_buffer, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};
use epimech_materials::{Material, Response};
use nalgebra::Matrix4;

/// A two-point bar with a one-dimensional law: W(l), l = |p₁ − p₀|.
///
/// The same type is the nodal bar W_D^{ij} (points are cell centres) and the vertex bar
/// W_V^{IJ} (points are vertices, interpolated or independent): the difference lies only in
/// the [`crate::Stencil`] that feeds it.
#[derive(Clone, Debug)]
pub struct Bar<M: Material> {
    pub material: M,
    pub state: M::State,
}

impl<M: Material> Bar<M> {
    pub fn new(material: M, state: M::State) -> Result<Self, ElementError> {
        material.validate()?;
        Ok(Self { material, state })
    }

    /// A bar that is stress-free at length `l`.
    pub fn stress_free(material: M, l: f64) -> Result<Self, ElementError> {
        material.validate()?;
        if !(l.is_finite() && l > 0.0) {
            return Err(ElementError::ZeroLength(l));
        }
        let state = material.stress_free(l);
        Ok(Self { material, state })
    }

    /// Length, unit direction and the law's response at the current points.
    pub fn response(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
    ) -> Result<(f64, Vector2<f64>, Response<f64>), ElementError> {
        check_points(points, 2)?;
        let (l, n) = edge(points[0], points[1])?;
        let resp = self.material.response(&self.state, l, dt)?;
        Ok((l, n, resp))
    }

    /// Energy and gradient into `out`, and what the Hessian is built from: the length,
    /// the unit direction and the law's response.
    fn energy_gradient(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(f64, Vector2<f64>, Response<f64>), ElementError> {
        let (l, n, r) = self.response(points, dt)?;
        out.energy = r.energy;
        two_point_gradient(out, n * r.force);
        Ok((l, n, r))
    }
}

impl<M: Material> Element for Bar<M> {
    fn n_points(&self) -> usize {
        2
    }

    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        Ok(self.response(points, dt)?.2.energy)
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, 2, out)?;
        let (l, n, r) = self.energy_gradient(points, dt, out)?;
        let k = length_block(n, l, r.force, r.stiffness);
        let mut h = Matrix4::<f64>::zeros();
        h.fixed_view_mut::<2, 2>(0, 0).copy_from(&k);
        h.fixed_view_mut::<2, 2>(2, 2).copy_from(&k);
        h.fixed_view_mut::<2, 2>(0, 2).copy_from(&(-k));
        h.fixed_view_mut::<2, 2>(2, 0).copy_from(&(-k));
        for r in 0..4 {
            for c in 0..4 {
                out.hessian[r * 4 + c] = h[(r, c)];
            }
        }
        Ok(())
    }

    fn gradient(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_gradient_buffer(points, 2, out)?;
        self.energy_gradient(points, dt, out).map(|_| ())
    }

    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        check_points(points, 2)?;
        let l = (points[1] - points[0]).norm();
        self.state = self.material.advance(&self.state, l, dt)?;
        Ok(())
    }
}
