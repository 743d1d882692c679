use crate::{check, Material, MaterialError, Response};
use num_traits::Float;

/// A spring with a fixed rest length: W = ½ k ((l − L₀)/L₀)². It has no internal state,
/// and exists to show that elements are not tied to the Maxwell law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpring<T = f64> {
    pub stiffness: T,
    pub rest_length: T,
}

impl<T: Float + Send + Sync + std::fmt::Debug> Material<T> for LinearSpring<T> {
    type State = ();

    fn validate(&self) -> Result<(), MaterialError> {
        check("stiffness", self.stiffness, |v| v > T::zero(), "> 0")?;
        check("rest_length", self.rest_length, |v| v > T::zero(), "> 0")
    }

    fn response(&self, _: &(), l: T, _dt: T) -> Result<Response<T>, MaterialError> {
        let l0 = self.rest_length;
        let strain = (l - l0) / l0;
        Ok(Response {
            energy: self.stiffness * strain * strain / (T::one() + T::one()),
            force: self.stiffness * strain / l0,
            stiffness: self.stiffness / (l0 * l0),
            strain,
        })
    }

    fn advance(&self, _: &(), _l: T, _dt: T) -> Result<(), MaterialError> {
        Ok(())
    }

    fn state_for_force(&self, _l: T, _force: T) -> Option<()> {
        None
    }

    fn stress_free(&self, _l: T) {}
}
