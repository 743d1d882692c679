//! A bar of a curved cell side: its length is measured along the parabola through it and
//! its neighbours on the side, not along its chord (docs/MODEL.md §2d, session 11).
//!
//! A free side cut into a few chords is short of its arc by a second-order error in the
//! bar length, which moves every answer with the number of bars (issue 18 item 1). Along a
//! parabola through three consecutive vertices the error is of fourth order. The parabola
//! through (p₀, p₁, p₂) takes them at t = 0, ½, 1: x(t) = Σ Nᵢ(t) pᵢ, so x′(t) is linear in
//! the points and the length ∫|x′| dt, by Gauss quadrature, has exact derivatives.

use crate::error::{check_evaluation, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};
use epimech_materials::{Material, Response};

/// Which half of the parabola through three points a bar is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Span {
    /// From the first point to the middle one, t ∈ [0, ½].
    First,
    /// From the middle point to the last one, t ∈ [½, 1].
    Second,
}

/// How a curved bar's length is read from its points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveShape {
    /// Two points: the chord, as [`crate::Bar`].
    Chord,
    /// Three points (a, b, c): the bar is the given span of the parabola through them (a
    /// side's end bar, whose only neighbour lies on one side).
    Parabola(Span),
    /// Four points (a′, a, b, b′): the bar a → b, its length the mean of its spans on the
    /// parabolas through (a′, a, b) and (a, b, b′) (a bar inside a side).
    Mean,
}

impl CurveShape {
    pub fn n_points(self) -> usize {
        match self {
            CurveShape::Chord => 2,
            CurveShape::Parabola(_) => 3,
            CurveShape::Mean => 4,
        }
    }

    /// The local indices of the bar's two ends.
    pub fn ends(self) -> (usize, usize) {
        match self {
            CurveShape::Chord | CurveShape::Parabola(Span::First) => (0, 1),
            CurveShape::Parabola(Span::Second) | CurveShape::Mean => (1, 2),
        }
    }

    /// The spans whose weighted lengths make the bar's: (weight, first of three points).
    fn spans(self) -> &'static [(f64, usize, Span)] {
        match self {
            CurveShape::Chord => &[],
            CurveShape::Parabola(Span::First) => &[(1.0, 0, Span::First)],
            CurveShape::Parabola(Span::Second) => &[(1.0, 0, Span::Second)],
            CurveShape::Mean => &[(0.5, 0, Span::Second), (0.5, 1, Span::First)],
        }
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1], four points: the span's integrand
/// |x′(t)| is smooth, and four points make the length's own quadrature error of eighth
/// order in the bar, far below the parabola's.
const GAUSS: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// dNᵢ/dt of the quadratic through t = 0, ½, 1.
fn shape_slopes(t: f64) -> [f64; 3] {
    [4.0 * t - 3.0, 4.0 - 8.0 * t, 4.0 * t - 1.0]
}

/// `weight` times the length of a span, returned, with its gradient and Hessian with
/// respect to all the points accumulated into `grad` (2n) and `hess` (2n × 2n); the parabola through
/// points[first..first + 3], over `span`.
fn add_span(
    points: &[Vector2<f64>],
    first: usize,
    span: Span,
    weight: f64,
    grad: &mut [f64],
    hess: &mut [f64],
) -> Result<f64, ElementError> {
    let m = 2 * points.len();
    let (lo, hi) = match span {
        Span::First => (0.0, 0.5),
        Span::Second => (0.5, 1.0),
    };
    let half = 0.5 * (hi - lo);
    let mut length = 0.0;
    for &(node, w) in &GAUSS {
        let t = lo + half * (node + 1.0);
        let dn = shape_slopes(t);
        let d: Vector2<f64> = (0..3).map(|i| dn[i] * points[first + i]).sum();
        let speed = d.norm();
        if speed <= 0.0 {
            return Err(ElementError::ZeroLength(speed));
        }
        let u = d / speed;
        let c = weight * w * half;
        length += c * speed;
        // ∂|x′|/∂pᵢ = Nᵢ′ u;  ∂²|x′|/∂pᵢ∂pⱼ = Nᵢ′ Nⱼ′ (I − u uᵀ)/|x′|.
        let projector = [[1.0 - u.x * u.x, -u.x * u.y], [-u.y * u.x, 1.0 - u.y * u.y]];
        for i in 0..3 {
            let ri = 2 * (first + i);
            grad[ri] += c * dn[i] * u.x;
            grad[ri + 1] += c * dn[i] * u.y;
            for j in 0..3 {
                let cj = 2 * (first + j);
                let s = c * dn[i] * dn[j] / speed;
                for (a, row) in projector.iter().enumerate() {
                    for (b, p) in row.iter().enumerate() {
                        hess[(ri + a) * m + cj + b] += s * p;
                    }
                }
            }
        }
    }
    Ok(length)
}

/// A bar with a one-dimensional law W(l), l its length along the curve of [`CurveShape`].
#[derive(Clone, Debug)]
pub struct CurvedBar<M: Material> {
    pub material: M,
    pub state: M::State,
    pub shape: CurveShape,
}

impl<M: Material> CurvedBar<M> {
    pub fn new(material: M, state: M::State, shape: CurveShape) -> Result<Self, ElementError> {
        material.validate()?;
        Ok(Self {
            material,
            state,
            shape,
        })
    }

    /// The bar's length with its gradient and Hessian with respect to its points.
    pub fn length(
        &self,
        points: &[Vector2<f64>],
    ) -> Result<(f64, Vec<f64>, Vec<f64>), ElementError> {
        check_points(points, self.shape.n_points())?;
        let m = 2 * points.len();
        let (mut grad, mut hess) = (vec![0.0; m], vec![0.0; m * m]);
        if self.shape == CurveShape::Chord {
            let d = points[1] - points[0];
            let l = d.norm();
            if l <= 0.0 {
                return Err(ElementError::ZeroLength(l));
            }
            let n = d / l;
            let projector = [[1.0 - n.x * n.x, -n.x * n.y], [-n.y * n.x, 1.0 - n.y * n.y]];
            for (e, sign) in [(0, -1.0), (1, 1.0)] {
                grad[2 * e] = sign * n.x;
                grad[2 * e + 1] = sign * n.y;
                for f in 0..2 {
                    let s = if e == f { 1.0 / l } else { -1.0 / l };
                    for (a, row) in projector.iter().enumerate() {
                        for (b, p) in row.iter().enumerate() {
                            hess[(2 * e + a) * m + 2 * f + b] = s * p;
                        }
                    }
                }
            }
            return Ok((l, grad, hess));
        }
        let mut l = 0.0;
        for &(w, first, span) in self.shape.spans() {
            l += add_span(points, first, span, w, &mut grad, &mut hess)?;
        }
        Ok((l, grad, hess))
    }

    /// Length and the law's response at the current points.
    pub fn response(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
    ) -> Result<(f64, Response<f64>), ElementError> {
        let (l, _, _) = self.length(points)?;
        Ok((l, self.material.response(&self.state, l, dt)?))
    }
}

impl<M: Material> Element for CurvedBar<M> {
    fn n_points(&self) -> usize {
        self.shape.n_points()
    }

    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        Ok(self.response(points, dt)?.1.energy)
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, self.shape.n_points(), out)?;
        let (l, grad, hess) = self.length(points)?;
        let r = self.material.response(&self.state, l, dt)?;
        out.energy = r.energy;
        let m = grad.len();
        for i in 0..m {
            out.gradient[i] = r.force * grad[i];
            for j in 0..m {
                out.hessian[i * m + j] =
                    r.stiffness * grad[i] * grad[j] + r.force * hess[i * m + j];
            }
        }
        Ok(())
    }

    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        let (l, _, _) = self.length(points)?;
        self.state = self.material.advance(&self.state, l, dt)?;
        Ok(())
    }
}
