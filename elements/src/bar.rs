use crate::curved_bar::{curve_length, CurveShape};
use crate::edge::{edge, length_block, two_point_gradient};
use crate::error::{check_evaluation, check_gradient_buffer, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};
use epimech_materials::{Material, Response};
use nalgebra::Matrix4;

/// A bar with a one-dimensional law: W(l), l = |p₁ − p₀| for a two-point bar, or l along
/// the curve through the bar and its neighbours on a curved side ([`Bar::curved`]).
///
/// The same type is the nodal bar W_D^{ij} (points are cell centres) and the vertex bar
/// W_V^{IJ} (points are vertices, interpolated or independent): the difference lies only in
/// the [`crate::Stencil`] that feeds it.
#[derive(Clone, Debug)]
pub struct Bar<M: Material> {
    pub material: M,
    pub state: M::State,
    shape: CurveShape,
}

impl<M: Material> Bar<M> {
    /// A two-point bar.
    pub fn new(material: M, state: M::State) -> Result<Self, ElementError> {
        Self::curved(material, state, CurveShape::Chord)
    }

    /// A bar whose length is read as `shape` says from its points (its stencil then has
    /// `shape.n_points()` of them, the bar's own two at `shape.ends()`).
    pub fn curved(material: M, state: M::State, shape: CurveShape) -> Result<Self, ElementError> {
        material.validate()?;
        Ok(Self {
            material,
            state,
            shape,
        })
    }

    pub fn shape(&self) -> CurveShape {
        self.shape
    }

    /// The bar's two end points among its points.
    pub fn end_points(&self, points: &[Vector2<f64>]) -> (Vector2<f64>, Vector2<f64>) {
        let (a, b) = self.shape.ends();
        (points[a], points[b])
    }

    /// The bar's length at its points: its chord's for a two-point bar, NaN where a curved
    /// bar's curve degenerates (its points coincide), which its evaluation reports.
    pub fn length_at(&self, points: &[Vector2<f64>]) -> f64 {
        self.shape.length(points).unwrap_or(f64::NAN)
    }

    /// The bar's length at its points, with its gradient and Hessian with respect to them.
    pub fn length(
        &self,
        points: &[Vector2<f64>],
    ) -> Result<(f64, Vec<f64>, Vec<f64>), ElementError> {
        check_points(points, self.shape.n_points())?;
        if self.shape == CurveShape::Chord {
            let (l, n) = edge(points[0], points[1])?;
            let k = length_block(n, l, 1.0, 0.0);
            let mut hess = vec![0.0; 16];
            for (r, c, sign) in [(0, 0, 1.0), (1, 1, 1.0), (0, 1, -1.0), (1, 0, -1.0)] {
                for a in 0..2 {
                    for b in 0..2 {
                        hess[(2 * r + a) * 4 + 2 * c + b] = sign * k[(a, b)];
                    }
                }
            }
            return Ok((l, vec![-n.x, -n.y, n.x, n.y], hess));
        }
        curve_length(self.shape, points)
    }

    /// A bar that is stress-free at length `l`.
    pub fn stress_free(material: M, l: f64) -> Result<Self, ElementError> {
        Self::stress_free_curved(material, l, CurveShape::Chord)
    }

    /// A bar of `shape` that is stress-free at length `l`.
    pub fn stress_free_curved(
        material: M,
        l: f64,
        shape: CurveShape,
    ) -> Result<Self, ElementError> {
        material.validate()?;
        if !(l.is_finite() && l > 0.0) {
            return Err(ElementError::ZeroLength(l));
        }
        let state = material.stress_free(l);
        Self::curved(material, state, shape)
    }

    /// Length, unit direction of the chord between the bar's ends, and the law's response
    /// at the current points.
    pub fn response(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
    ) -> Result<(f64, Vector2<f64>, Response<f64>), ElementError> {
        check_points(points, self.shape.n_points())?;
        let (a, b) = self.shape.ends();
        let (chord, n) = edge(points[a], points[b])?;
        let l = match self.shape {
            CurveShape::Chord => chord,
            shape => shape.length(points)?,
        };
        let resp = self.material.response(&self.state, l, dt)?;
        Ok((l, n, resp))
    }

    /// The law's energy and gradient of a curved bar into `out`, and its Hessian if
    /// `with_hessian`, from its length's.
    fn evaluate_curved(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
        with_hessian: bool,
    ) -> Result<(), ElementError> {
        let (l, grad, hess) = curve_length(self.shape, points)?;
        let r = self.material.response(&self.state, l, dt)?;
        out.energy = r.energy;
        let m = grad.len();
        for i in 0..m {
            out.gradient[i] = r.force * grad[i];
            if with_hessian {
                for j in 0..m {
                    out.hessian[i * m + j] =
                        r.stiffness * grad[i] * grad[j] + r.force * hess[i * m + j];
                }
            }
        }
        Ok(())
    }

    /// Energy and gradient of a two-point bar into `out`, and what the Hessian is built
    /// from: the length, the unit direction and the law's response.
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
        self.shape.n_points()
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
        check_evaluation(points, self.shape.n_points(), out)?;
        if self.shape != CurveShape::Chord {
            return self.evaluate_curved(points, dt, out, true);
        }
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
        check_gradient_buffer(points, self.shape.n_points(), out)?;
        if self.shape != CurveShape::Chord {
            return self.evaluate_curved(points, dt, out, false);
        }
        self.energy_gradient(points, dt, out).map(|_| ())
    }

    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        check_points(points, self.shape.n_points())?;
        let l = self.shape.length(points)?;
        self.state = self.material.advance(&self.state, l, dt)?;
        Ok(())
    }
}
