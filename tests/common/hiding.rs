//! A system that forwards every method of the one it wraps but the optional paths it is
//! told to hide, so that a test can compare the core's Newton with and without them.

use epimech_core::newton::{System, SystemError, Tangent};
use faer::sparse::SparseColMatRef;

/// Which optional [`System`] path a [`Hiding`] wrapper hides (each test file that
/// includes this one uses one of them).
#[allow(dead_code)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hide {
    /// [`System::convex_tangent`] and [`System::projected_tangent`]: the solve sees a
    /// system without a convexified tangent.
    ConvexTangent,
    /// [`System::energy_only`]: the line search evaluates R at every trial point.
    EnergyOnly,
}

/// `self.0` with the path `self.1` hidden.
pub struct Hiding<'a, S: System>(pub &'a mut S, pub Hide);

impl<S: System> System for Hiding<'_, S> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError> {
        self.0.residual(u, r)
    }
    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError> {
        self.0.tangent(u, r)
    }
    fn convex_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        match self.1 {
            Hide::ConvexTangent => None,
            Hide::EnergyOnly => self.0.convex_tangent(u, r),
        }
    }
    fn projected_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        match self.1 {
            Hide::ConvexTangent => None,
            Hide::EnergyOnly => self.0.projected_tangent(u, r),
        }
    }
    fn pattern_id(&self) -> u64 {
        self.0.pattern_id()
    }
    fn energy_only(&mut self, u: &[f64]) -> Option<Result<f64, SystemError>> {
        match self.1 {
            Hide::EnergyOnly => None,
            Hide::ConvexTangent => self.0.energy_only(u),
        }
    }
    fn parts(&self) -> usize {
        self.0.parts()
    }
    fn part_unknowns(&self, p: usize, out: &mut Vec<usize>) {
        self.0.part_unknowns(p, out)
    }
    fn part_model_errors(
        &mut self,
        u: &[f64],
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<(), SystemError> {
        self.0.part_model_errors(u, du, errors)
    }
}
