//! One-dimensional bar laws with internal state.
//!
//! A [`Material`] turns the current length `l` of a bar into an energy and its first two
//! derivatives *within one time step*: the internal state (e.g. the rest length) is
//! eliminated through the step's update rule, so the element sees a function of `l` alone.
//! This is what makes the incremental problem a minimisation with a symmetric tangent
//! (Appendix B of Mosaffa et al.).
//!
//! The laws are generic over the scalar type (`num_traits::Float`), so that users can
//! evaluate them in `f32` or in their own dual-number type.

mod error;
mod line;
mod maxwell;
mod spring;
mod tension;

pub use error::MaterialError;
pub use line::MaxwellLine;
pub use maxwell::{MaxwellBar, MaxwellState};
pub use spring::LinearSpring;
pub use tension::StepTension;

use num_traits::Float;

/// Energy of a bar and its derivatives with respect to the current length, at fixed
/// committed state and time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Response<T> {
    /// Stored energy W.
    pub energy: T,
    /// dW/dl: the bar's tension.
    pub force: T,
    /// d²W/dl², including the dependence of the trial internal state on `l`.
    pub stiffness: T,
    /// The elastic strain ε that the law reports (for output and contractility studies).
    pub strain: T,
}

/// A one-dimensional bar law with an internal state that is committed once a step has
/// converged. `response` must be a pure function of (state, l, dt) so that Newton
/// iterations and line searches can call it freely.
pub trait Material<T: Float = f64>: Clone + Send + Sync + std::fmt::Debug {
    /// The committed internal state (e.g. rest length L_n).
    type State: Copy + Send + Sync + std::fmt::Debug;

    /// Checks the parameters once, so that evaluation need not.
    fn validate(&self) -> Result<(), MaterialError>;

    /// Energy and derivatives at current length `l`, starting from the committed `state`
    /// and advancing by `dt`. `dt = 0` freezes the state.
    fn response(&self, state: &Self::State, l: T, dt: T) -> Result<Response<T>, MaterialError>;

    /// The state at the end of a converged step of length `dt` ending at length `l`.
    fn advance(&self, state: &Self::State, l: T, dt: T) -> Result<Self::State, MaterialError>;

    /// A state in which a bar of length `l` carries the tension `force` at the start of a
    /// step, or `None` when the law cannot reach it. Used by remapping after topology
    /// changes (equilibrium-preserving mapping).
    fn state_for_force(&self, l: T, force: T) -> Option<Self::State>;

    /// A stress-free state at length `l`.
    fn stress_free(&self, l: T) -> Self::State;

    /// The tension a bar of length `l` carries at the start of a step in the law's
    /// homeostatic (steady) state, if it has one: the target of remapping after a
    /// topology change.
    fn homeostatic_force(&self, _l: T) -> Option<T> {
        None
    }

    /// The most compressive tension that remapping may give a bar of length `l`: the
    /// tension at L = 2l (ε = −½), beyond which the state would more than halve the bar
    /// on its own; −∞ when the law has no such bound.
    fn min_force(&self, _l: T) -> T {
        T::neg_infinity()
    }
}

/// Checks that a parameter is finite and satisfies `ok`, naming it when it does not.
pub(crate) fn check<T: Float>(
    name: &'static str,
    value: T,
    ok: impl Fn(T) -> bool,
    expect: &'static str,
) -> Result<(), MaterialError> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(MaterialError::InvalidParameter {
            name,
            value: value.to_f64().unwrap_or(f64::NAN),
            expect,
        })
    }
}
