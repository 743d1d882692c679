//! Elements of the hybrid cell-centre/vertex model, and the interpolation through which
//! they reach the unknowns.
//!
//! An [`Element`] is written over its own *local points* (the two ends of a bar, the
//! corners of a polygon) and knows nothing of where they come from. A [`Stencil`] says how
//! each local point is built from degrees of freedom: a cell centre x^i directly, a vertex
//! y^I = Σ N_i^I x^i through the interpolation operator of Eq (2), or an independent
//! boundary vertex y_b. The chain rule through N is done once, in [`Stencil`], for every
//! element type.

mod area;
mod bar;
mod curved_bar;
mod drag;
mod edge;
mod error;
mod interpolation;
mod stencil;
mod support;

pub use area::{arc_segments, polygon_area, AreaCell};
pub use bar::Bar;
pub use curved_bar::{CurveShape, Span};
pub use drag::Drag;
pub use edge::{LineTension, PerimeterCell};
pub use error::ElementError;
pub use interpolation::{Interpolation, PointRef};
pub use stencil::Stencil;
pub use support::{MaxwellSupport, SupportBranch};

pub use epimech_materials as materials;
pub use nalgebra::Vector2;

/// Energy, gradient and Hessian of one element with respect to its local point
/// coordinates, laid out as (x₀, y₀, x₁, y₁, …); the Hessian is row-major.
#[derive(Clone, Debug, Default)]
pub struct LocalEval {
    pub energy: f64,
    pub gradient: Vec<f64>,
    pub hessian: Vec<f64>,
}

impl LocalEval {
    /// Resizes for `n_points` points and zeroes every entry.
    pub fn reset(&mut self, n_points: usize) {
        let n = 2 * n_points;
        self.energy = 0.0;
        self.gradient.clear();
        self.gradient.resize(n, 0.0);
        self.hessian.clear();
        self.hessian.resize(n * n, 0.0);
    }

    /// Resizes the gradient for `n_points` points and zeroes it, and empties the Hessian:
    /// the buffer of [`Element::gradient`], which needs no n² zeroing.
    pub fn reset_gradient(&mut self, n_points: usize) {
        self.energy = 0.0;
        self.gradient.clear();
        self.gradient.resize(2 * n_points, 0.0);
        self.hessian.clear();
    }
}

/// A term of the total potential, evaluated at its local points.
///
/// Within a time step of length `dt` the energy must be a function of the point positions
/// alone (any internal state is advanced implicitly), so that `gradient` is the exact
/// derivative of `energy` and `hessian` that of `gradient` (so the Hessian is symmetric,
/// which the core's Cholesky factorisation relies on). [`Element::commit`] then stores
/// the state of the converged step.
pub trait Element: Send + Sync {
    /// Number of local points; fixed for the element's life.
    fn n_points(&self) -> usize;

    /// Energy alone: line searches and finite-difference checks call this often.
    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError>;

    /// Energy, gradient and Hessian into a buffer already reset to `n_points`.
    fn evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError>;

    /// Energy and gradient alone into `out`, whose Hessian is left unspecified: the
    /// residual evaluations of line searches call this. `out` must have been reset by
    /// [`LocalEval::reset_gradient`] or [`LocalEval::reset`]. The default does the whole
    /// [`Element::evaluate`]; an element whose Hessian costs more than its gradient
    /// overrides it, and must give `evaluate`'s energy and gradient bit for bit, so that a
    /// solve's iterates do not depend on which of the two computed a residual.
    fn gradient(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        out.reset(self.n_points());
        self.evaluate(points, dt, out)
    }

    /// Energy, gradient and a positive semidefinite approximation of the Hessian into a
    /// buffer already reset to `n_points`: the convexified tangent of the core's Newton
    /// (`NewtonOptions::convexify`). Energy and gradient must be [`Element::evaluate`]'s
    /// bit for bit, and the Hessian must equal `evaluate`'s wherever that is positive
    /// semidefinite. The default is `evaluate` itself: right for an element whose energy
    /// is convex, and for one with no cheap semidefinite form (the driver's shift then
    /// covers what it leaves indefinite).
    fn convex_evaluate(
        &self,
        points: &[Vector2<f64>],
        dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        self.evaluate(points, dt, out)
    }

    /// Stores the internal state reached at the end of a converged step.
    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError>;
}
