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

/// The first row of |C|, C = ½(P − Pᵀ) for the cyclic shift P of `n` corners: the
/// polygon's area is A = ½ zᵀMz with M = [[0, C], [Cᵀ, 0]] over z = (x, y), and since C
/// is normal, |M| = (M²)^½ = diag(|C|, |C|). C is circulant with eigenvalues
/// i sin(2πk/n), so |C| is the symmetric circulant of the |sin(2πk/n)|:
/// |C|_ij = (1/n) Σ_k |sin(2πk/n)| cos(2πk(i − j)/n).
fn abs_shoelace_row(n: usize) -> Vec<f64> {
    let w = 2.0 * std::f64::consts::PI / n as f64;
    (0..n)
        .map(|d| {
            (0..n)
                .map(|k| (w * k as f64).sin().abs() * (w * (k * d) as f64).cos())
                .sum::<f64>()
                / n as f64
        })
        .collect()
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
    /// The first row of the circulant |C| (`abs_shoelace_row`), for the convexified
    /// Hessian.
    abs_row: Vec<f64>,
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
            abs_row: abs_shoelace_row(corners),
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

    /// Energy and gradient into `out`, and the Hessian's rank-one part c∇A∇Aᵀ
    /// (c = λ_A/A₀²); returns g = λ_A s/A₀, the factor of ∇²A in the Hessian.
    fn gauss_newton(&self, points: &[Vector2<f64>], out: &mut LocalEval) -> f64 {
        let m = 2 * self.corners;
        let (da, g) = self.energy_gradient(points, out);
        let a0 = self.reference_area;
        let c = self.penalty / (a0 * a0);
        for r in 0..m {
            for col in 0..m {
                out.hessian[r * m + col] = c * da[r] * da[col];
            }
        }
        g
    }

    /// Adds g_poly times the polygon's ∇²A and g_arc times the arcs' to the Hessian.
    fn add_area_curvature(&self, g_poly: f64, g_arc: f64, out: &mut LocalEval) {
        let n = self.corners;
        let m = 2 * n;
        // ∇²A is constant: ±½ between x_k and y_{k±1}.
        for k in 0..n {
            let next = (k + 1) % n;
            let (xk, yk, xn, yn) = (2 * k, 2 * k + 1, 2 * next, 2 * next + 1);
            out.hessian[xk * m + yn] += 0.5 * g_poly;
            out.hessian[yn * m + xk] += 0.5 * g_poly;
            out.hessian[yk * m + xn] -= 0.5 * g_poly;
            out.hessian[xn * m + yk] -= 0.5 * g_poly;
        }
        for (a, b, c) in self.arc_terms() {
            let (xa, ya, xb, yb) = (2 * a, 2 * a + 1, 2 * b, 2 * b + 1);
            out.hessian[xa * m + yb] += c * g_arc;
            out.hessian[yb * m + xa] += c * g_arc;
            out.hessian[ya * m + xb] -= c * g_arc;
            out.hessian[xb * m + ya] -= c * g_arc;
        }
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
        let g = self.gauss_newton(points, out);
        self.add_area_curvature(g, g, out);
        Ok(())
    }

    /// The Hessian c∇A∇Aᵀ + g∇²A made positive semidefinite in closed form (c = λ_A/A₀²,
    /// g = λ_A s/A₀): the polygon's g∇²A = gM is replaced by its positive part
    /// (gM)₊ = ½(|g||M| + gM) (`abs_shoelace_row`), which differs from gM by the
    /// semidefinite ½(|g||M| − gM); so the result is semidefinite, at least the exact
    /// Hessian in the Loewner order, and equal to it at g = 0 (A = A₀), the only state
    /// where the exact one is semidefinite (gM has at least two negative eigenvalues
    /// otherwise, and the rank-one term lifts at most one). With arc sides, whose
    /// curvature is not circulant, the whole g∇²A is dropped (Gauss–Newton).
    fn convex_evaluate(
        &self,
        points: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        check_evaluation(points, self.corners, out)?;
        let g = self.gauss_newton(points, out);
        if !self.arc_sides.is_empty() {
            return Ok(());
        }
        self.add_area_curvature(0.5 * g, 0.0, out);
        let n = self.corners;
        let m = 2 * n;
        let h = 0.5 * g.abs();
        for i in 0..n {
            for j in 0..n {
                let v = h * self.abs_row[(j + n - i) % n];
                out.hessian[2 * i * m + 2 * j] += v;
                out.hessian[(2 * i + 1) * m + 2 * j + 1] += v;
            }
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
