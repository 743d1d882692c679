use crate::error::{check_evaluation, check_gradient_buffer, check_non_negative, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};

/// Signed area of a polygon by the shoelace formula (Appendix B), positive when the corners
/// run counter-clockwise.
pub fn polygon_area(points: &[Vector2<f64>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|k| {
            let (a, b) = (points[k], points[(k + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        * 0.5
}

/// Area penalty of one cell, Eq (8): W = ½ λ_A ((A − A₀)/A₀)², over a polygon whose corners
/// run counter-clockwise.
#[derive(Clone, Debug)]
pub struct AreaCell {
    /// λ_A: penalty coefficient, units of work.
    pub penalty: f64,
    /// A₀: the reference area. Public so that a protocol may let it change between steps.
    pub reference_area: f64,
    corners: usize,
}

impl AreaCell {
    pub fn new(penalty: f64, reference_area: f64, corners: usize) -> Result<Self, ElementError> {
        if corners < 3 {
            return Err(ElementError::TooFewCorners(corners));
        }
        if !(reference_area.is_finite() && reference_area > 0.0) {
            return Err(ElementError::BadReferenceArea(reference_area));
        }
        check_non_negative("area penalty", penalty)?;
        Ok(Self {
            penalty,
            reference_area,
            corners,
        })
    }

    /// (A − A₀)/A₀ at the given corners.
    pub fn relative_change(&self, points: &[Vector2<f64>]) -> f64 {
        (polygon_area(points) - self.reference_area) / self.reference_area
    }

    /// Energy and gradient into `out`; ∇A and the factor g = λ_A s/A₀ of the gradient
    /// g∇A, for the Hessian.
    fn energy_gradient(&self, points: &[Vector2<f64>], out: &mut LocalEval) -> (Vec<f64>, f64) {
        let n = self.corners;
        let s = self.relative_change(points);
        out.energy = 0.5 * self.penalty * s * s;
        // ∂A/∂x_k = ½(y_{k+1} − y_{k−1}), ∂A/∂y_k = ½(x_{k−1} − x_{k+1}).
        let mut da = vec![0.0; 2 * n];
        for k in 0..n {
            let (prev, next) = (points[(k + n - 1) % n], points[(k + 1) % n]);
            da[2 * k] = 0.5 * (next.y - prev.y);
            da[2 * k + 1] = 0.5 * (prev.x - next.x);
        }
        let g = self.penalty * s / self.reference_area;
        for (o, &d) in out.gradient.iter_mut().zip(&da) {
            *o = g * d;
        }
        (da, g)
    }
}

impl Element for AreaCell {
    fn n_points(&self) -> usize {
        self.corners
    }

    fn energy(&self, points: &[Vector2<f64>], _dt: f64) -> Result<f64, ElementError> {
        check_points(points, self.corners)?;
        let s = self.relative_change(points);
        Ok(0.5 * self.penalty * s * s)
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, self.corners, out)?;
        let n = self.corners;
        let m = 2 * n;
        let (da, g) = self.energy_gradient(points, out);
        let a0 = self.reference_area;
        let c = self.penalty / (a0 * a0);
        for r in 0..m {
            for col in 0..m {
                out.hessian[r * m + col] = c * da[r] * da[col];
            }
        }
        // ∇²A is constant: ±½ between x_k and y_{k±1}.
        for k in 0..n {
            let next = (k + 1) % n;
            let (xk, yk, xn, yn) = (2 * k, 2 * k + 1, 2 * next, 2 * next + 1);
            out.hessian[xk * m + yn] += 0.5 * g;
            out.hessian[yn * m + xk] += 0.5 * g;
            out.hessian[yk * m + xn] -= 0.5 * g;
            out.hessian[xn * m + yk] -= 0.5 * g;
        }
        Ok(())
    }

    fn gradient(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_gradient_buffer(points, self.corners, out)?;
        self.energy_gradient(points, out);
        Ok(())
    }

    fn commit(&mut self, points: &[Vector2<f64>], _dt: f64) -> Result<(), ElementError> {
        check_points(points, self.corners)
    }
}
