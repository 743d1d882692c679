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

/// The weights w_j of the triangles (v_{j−1}, v_j, v_{j+1}) of a chain of `bars` bars
/// whose sum Σ w_j · area(v_{j−1}, v_j, v_{j+1}) is the area between the smooth curve
/// through the chain's vertices and its chords (docs/MODEL.md §2d, session 11). A parabola through
/// three consecutive vertices leaves a sixth of their triangle between itself and each of
/// its two chords; a bar inside the chain lies under two such parabolas and takes the
/// mean, an end bar under one. For a circle of curvature κ cut into bars of length h this
/// is κh³/12 a bar, the circular segment, to leading order.
fn arc_weights(bars: usize) -> impl Iterator<Item = (usize, f64)> {
    let share = move |bar: usize| {
        if bar == 0 || bar + 1 == bars {
            1.0
        } else {
            0.5
        }
    };
    (1..bars).map(move |j| (j, (share(j - 1) + share(j)) / 6.0))
}

/// The signed area between a free side's arc and the chords of its bars: positive where
/// the chain, run in a counter-clockwise cell's order, bulges out of the cell. Zero for a
/// side of one bar (no vertex tells its curvature).
pub fn arc_segments(chain: &[Vector2<f64>]) -> f64 {
    if chain.len() < 3 {
        return 0.0;
    }
    arc_weights(chain.len() - 1)
        .map(|(j, w)| {
            let (a, b, c) = (chain[j - 1], chain[j], chain[j + 1]);
            w * 0.5 * ((b - a).perp(&(c - a)))
        })
        .sum()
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
    /// Runs of corners (first, bars) that are free sides whose area counts to their arc.
    arc_sides: Vec<(usize, usize)>,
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
            arc_sides: Vec::new(),
        })
    }

    /// The same cell with the corners `first..=first + bars` a free side whose area is
    /// counted to the smooth curve through them, [`arc_segments`], not to its chords.
    pub fn with_arc_side(mut self, first: usize, bars: usize) -> Result<Self, ElementError> {
        if bars == 0 || first + bars >= self.corners {
            return Err(ElementError::InvalidParameter {
                name: "arc side",
                value: (first + bars) as f64,
                expect: "a run of at least one bar inside the polygon's corners",
            });
        }
        self.arc_sides.push((first, bars));
        Ok(self)
    }

    /// The cell's area A: its polygon's, and its free sides' arcs where it has any.
    pub fn area(&self, points: &[Vector2<f64>]) -> f64 {
        polygon_area(points)
            + self
                .arc_sides
                .iter()
                .map(|&(first, bars)| arc_segments(&points[first..=first + bars]))
                .sum::<f64>()
    }

    /// (A − A₀)/A₀ at the given corners.
    pub fn relative_change(&self, points: &[Vector2<f64>]) -> f64 {
        (self.area(points) - self.reference_area) / self.reference_area
    }

    /// The cross products c·(p_a × p_b), as (a, b, c), whose sum is the arcs' area.
    fn arc_terms(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.arc_sides.iter().flat_map(|&(first, bars)| {
            arc_weights(bars).flat_map(move |(j, w)| {
                let (a, b, c) = (first + j - 1, first + j, first + j + 1);
                // area(a, b, c) = ½ (a × b + b × c + c × a)
                [(a, b, 0.5 * w), (b, c, 0.5 * w), (c, a, 0.5 * w)]
            })
        })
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
        for (a, b, c) in self.arc_terms() {
            let (pa, pb) = (points[a], points[b]);
            da[2 * a] += c * pb.y;
            da[2 * a + 1] -= c * pb.x;
            da[2 * b] -= c * pa.y;
            da[2 * b + 1] += c * pa.x;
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
        for (a, b, c) in self.arc_terms() {
            let (xa, ya, xb, yb) = (2 * a, 2 * a + 1, 2 * b, 2 * b + 1);
            out.hessian[xa * m + yb] += c * g;
            out.hessian[yb * m + xa] += c * g;
            out.hessian[ya * m + xb] -= c * g;
            out.hessian[xb * m + ya] -= c * g;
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
