//! Elements built on edge lengths alone: a constant line tension Λl on one edge, and the
//! perimeter term ½ΓP² of a polygon (P the sum of its edge lengths), as in the vertex models
//! of Farhadifar et al. (2007).

use crate::error::{check_evaluation, check_gradient_buffer, check_non_negative, check_points};
use crate::{Element, ElementError, LocalEval, Vector2};
use nalgebra::Matrix2;

/// Length and unit direction of the edge from `a` to `b`; a zero length is an error since
/// the direction, and with it the gradient of l, is undefined there.
pub(crate) fn edge(a: Vector2<f64>, b: Vector2<f64>) -> Result<(f64, Vector2<f64>), ElementError> {
    let d = b - a;
    let l = d.norm();
    if l.is_nan() || l <= f64::MIN_POSITIVE {
        return Err(ElementError::ZeroLength(l));
    }
    Ok((l, d / l))
}

/// The 2 × 2 block K of d²W/dp² for W(l), p = p₁ − p₀: K = W″ n nᵀ + (W′/l)(I − n nᵀ).
/// The Hessian over both ends is [K −K; −K K]. Shared by every element whose energy is a
/// function of one edge length.
pub(crate) fn length_block(n: Vector2<f64>, l: f64, force: f64, stiffness: f64) -> Matrix2<f64> {
    let nn = n * n.transpose();
    nn * stiffness + (Matrix2::identity() - nn) * (force / l)
}

/// The gradient (−f, f) of an energy of one edge's length, `f` = W′(l) n, into the first
/// four entries of `out`'s gradient.
pub(crate) fn two_point_gradient(out: &mut LocalEval, f: Vector2<f64>) {
    out.gradient[..4].copy_from_slice(&[-f.x, -f.y, f.x, f.y]);
}

/// Adds `scale`·[K −K; −K K] into the rows and columns of points `i` and `j` of a row-major
/// Hessian of side `m`.
fn add_pair(hessian: &mut [f64], m: usize, i: usize, j: usize, k: &Matrix2<f64>, scale: f64) {
    for (p, q, sign) in [(i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)] {
        for r in 0..2 {
            for c in 0..2 {
                hessian[(2 * p + r) * m + 2 * q + c] += sign * scale * k[(r, c)];
            }
        }
    }
}

/// A constant line tension on one edge: W = Λ l. Unlike a [`crate::Bar`] it has no rest
/// length and no state; Λ may be of either sign (a negative tension favours long edges).
#[derive(Clone, Debug, PartialEq)]
pub struct LineTension {
    /// Λ: tension, units of work per length.
    pub tension: f64,
}

impl LineTension {
    pub fn new(tension: f64) -> Result<Self, ElementError> {
        if !tension.is_finite() {
            return Err(ElementError::InvalidParameter {
                name: "line tension",
                value: tension,
                expect: "a finite number",
            });
        }
        Ok(Self { tension })
    }

    /// Energy and gradient into `out`; the edge's length and direction for the Hessian.
    fn energy_gradient(
        &self,
        points: &[Vector2<f64>],
        out: &mut LocalEval,
    ) -> Result<(f64, Vector2<f64>), ElementError> {
        let (l, n) = edge(points[0], points[1])?;
        out.energy = self.tension * l;
        two_point_gradient(out, n * self.tension);
        Ok((l, n))
    }
}

impl Element for LineTension {
    fn n_points(&self) -> usize {
        2
    }

    fn energy(&self, points: &[Vector2<f64>], _dt: f64) -> Result<f64, ElementError> {
        check_points(points, 2)?;
        Ok(self.tension * edge(points[0], points[1])?.0)
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, 2, out)?;
        let (l, n) = self.energy_gradient(points, out)?;
        add_pair(
            &mut out.hessian,
            4,
            0,
            1,
            &length_block(n, l, self.tension, 0.0),
            1.0,
        );
        Ok(())
    }

    fn gradient(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_gradient_buffer(points, 2, out)?;
        self.energy_gradient(points, out).map(|_| ())
    }

    fn commit(&mut self, points: &[Vector2<f64>], _dt: f64) -> Result<(), ElementError> {
        check_points(points, 2)
    }
}

/// The perimeter term of one polygon: W = ½ Γ P², P = Σ_k |p_{k+1} − p_k| over its closed
/// outline (no preferred perimeter).
#[derive(Clone, Debug, PartialEq)]
pub struct PerimeterCell {
    /// Γ: perimeter contractility, units of work per area.
    pub contractility: f64,
    corners: usize,
}

impl PerimeterCell {
    pub fn new(contractility: f64, corners: usize) -> Result<Self, ElementError> {
        if corners < 3 {
            return Err(ElementError::TooFewCorners(corners));
        }
        check_non_negative("perimeter contractility", contractility)?;
        Ok(Self {
            contractility,
            corners,
        })
    }

    /// P at the given corners.
    pub fn perimeter(&self, points: &[Vector2<f64>]) -> Result<f64, ElementError> {
        check_points(points, self.corners)?;
        let n = points.len();
        (0..n).try_fold(0.0, |p, k| Ok(p + edge(points[k], points[(k + 1) % n])?.0))
    }

    /// Energy and gradient into `out`, and what the Hessian is built from.
    fn energy_gradient(
        &self,
        points: &[Vector2<f64>],
        out: &mut LocalEval,
    ) -> Result<Outline, ElementError> {
        let n = self.corners;
        // dP/dp over all corners, and P itself.
        let mut dp = vec![0.0; 2 * n];
        let mut p = 0.0;
        let mut edges = Vec::with_capacity(n);
        for k in 0..n {
            let next = (k + 1) % n;
            let (l, t) = edge(points[k], points[next])?;
            p += l;
            dp[2 * k] -= t.x;
            dp[2 * k + 1] -= t.y;
            dp[2 * next] += t.x;
            dp[2 * next + 1] += t.y;
            edges.push((k, next, l, t));
        }
        let g = self.contractility * p;
        out.energy = 0.5 * g * p;
        for (o, &d) in out.gradient.iter_mut().zip(&dp) {
            *o = g * d;
        }
        Ok(Outline { dp, edges, g })
    }
}

/// A polygon's outline as the perimeter term's Hessian needs it.
struct Outline {
    /// ∇P over all corners.
    dp: Vec<f64>,
    /// Per edge: its corner, the next corner, its length and unit direction.
    edges: Vec<(usize, usize, f64, Vector2<f64>)>,
    /// ΓP, the factor of ∇P in the gradient.
    g: f64,
}

impl Element for PerimeterCell {
    fn n_points(&self) -> usize {
        self.corners
    }

    fn energy(&self, points: &[Vector2<f64>], _dt: f64) -> Result<f64, ElementError> {
        let p = self.perimeter(points)?;
        Ok(0.5 * self.contractility * p * p)
    }

    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, self.corners, out)?;
        let m = 2 * self.corners;
        let Outline { dp, edges, g } = self.energy_gradient(points, out)?;
        // d²W = Γ (∇P ∇Pᵀ + P ∇²P), ∇²P the sum of each edge's d²l.
        for r in 0..m {
            for c in 0..m {
                out.hessian[r * m + c] = self.contractility * dp[r] * dp[c];
            }
        }
        for (k, next, l, t) in edges {
            add_pair(
                &mut out.hessian,
                m,
                k,
                next,
                &length_block(t, l, 1.0, 0.0),
                g,
            );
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
        self.energy_gradient(points, out).map(|_| ())
    }

    fn commit(&mut self, points: &[Vector2<f64>], _dt: f64) -> Result<(), ElementError> {
        check_points(points, self.corners)
    }
}
