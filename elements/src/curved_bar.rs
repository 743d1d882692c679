//! The length of a bar of a curved cell side, read along the parabola through it and its
//! neighbours on the side instead of along its chord ([`crate::Bar::curved`]; docs/MODEL.md
//! §2d, session 11).
//!
//! A free side cut into a few chords is short of its arc by a second-order error in the
//! bar length, which moves every answer with the number of bars (issue 18 item 1). Along a
//! parabola through three consecutive vertices the error is of fourth order. The parabola
//! through (p₀, p₁, p₂) takes them at t = 0, ½, 1: x(t) = Σ Nᵢ(t) pᵢ, so x′(t) is linear in
//! the points and the length ∫|x′| dt, by Gauss quadrature, has exact derivatives.

use crate::{ElementError, Vector2};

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

    /// The length a bar of this shape has at `points`: its chord's for a two-point bar.
    pub fn length(self, points: &[Vector2<f64>]) -> Result<f64, ElementError> {
        match self {
            CurveShape::Chord => Ok((points[1] - points[0]).norm()),
            _ => curve_length(self, points).map(|c| c.0),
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

/// The length of a bar of `shape` at `points` (already checked: as many as the shape has,
/// all finite), with its gradient and Hessian with respect to them.
pub(crate) fn curve_length(
    shape: CurveShape,
    points: &[Vector2<f64>],
) -> Result<(f64, Vec<f64>, Vec<f64>), ElementError> {
    let m = 2 * points.len();
    let (mut grad, mut hess) = (vec![0.0; m], vec![0.0; m * m]);
    let mut l = 0.0;
    for &(w, first, span) in shape.spans() {
        l += add_span(points, first, span, w, &mut grad, &mut hess)?;
    }
    Ok((l, grad, hess))
}
