//! Element groups over a DOF numbering, seen as a [`System`] for the Newton driver.

use crate::assembly::{Assembler, ElementSet};
use crate::elements::Vector2;
use crate::newton::{System, SystemError, Tangent};
use faer::sparse::SparseColMatRef;
use std::borrow::Cow;

/// One time step of a set of sets: unknowns u are the free components of `positions`;
/// fixed components keep the values they have there.
pub struct ElementSystem<'a> {
    pub assembler: &'a mut Assembler,
    /// Borrowed from the caller, or owned (a `Vec`) when the system is returned from a
    /// function that gathered the sets itself, as [`crate::stepping::Evolving`] does.
    pub sets: Cow<'a, [&'a dyn ElementSet]>,
    pub positions: Vec<Vector2<f64>>,
    pub dt: f64,
    /// The addresses of the sets whose topology the assembler last accepted. The sets are
    /// borrowed for the system's life, so the same sets cannot have changed since: each
    /// evaluation compares these few addresses instead of every element's stencil
    /// (which cost about 3 % of the default run). Replacing `sets` re-checks.
    checked: Vec<usize>,
}

impl<'a> ElementSystem<'a> {
    /// `sets` is a slice, an array or a `Vec` of sets.
    pub fn new(
        assembler: &'a mut Assembler,
        sets: impl Into<Cow<'a, [&'a dyn ElementSet]>>,
        positions: Vec<Vector2<f64>>,
        dt: f64,
    ) -> Self {
        Self {
            assembler,
            sets: sets.into(),
            positions,
            dt,
            checked: Vec::new(),
        }
    }

    /// Checks the sets' topology against the assembler's unless these very sets passed.
    fn check_sets(&mut self) -> Result<(), SystemError> {
        let addresses = self
            .sets
            .iter()
            .map(|s| *s as *const dyn ElementSet as *const () as usize);
        if !self.checked.iter().copied().eq(addresses.clone()) {
            self.checked.clear();
            self.assembler.check_sets(&self.sets)?;
            self.checked.extend(addresses);
        }
        Ok(())
    }

    /// [`ElementSystem::new`] and the unknowns Newton starts from, the positions' own:
    /// what [`crate::stepping::Evolving::step_system`] hands out for a model of element sets.
    pub fn starting_at(
        assembler: &'a mut Assembler,
        sets: impl Into<Cow<'a, [&'a dyn ElementSet]>>,
        positions: Vec<Vector2<f64>>,
        dt: f64,
    ) -> (Self, Vec<f64>) {
        let system = Self::new(assembler, sets, positions, dt);
        let u = system.unknowns();
        (system, u)
    }

    /// The convexified tangent at `u`, or with `project` the projected one
    /// ([`System::convex_tangent`], [`System::projected_tangent`]).
    fn modified_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
        project: bool,
    ) -> Result<Tangent<'_>, SystemError> {
        self.check_sets()?;
        self.assembler.dofs().scatter(u, &mut self.positions);
        let (e, k) = self.assembler.convex_tangent_of_checked(
            &self.sets,
            &self.positions,
            self.dt,
            r,
            project,
        )?;
        Ok((e, k.as_ref()))
    }

    /// The current unknowns.
    pub fn unknowns(&self) -> Vec<f64> {
        self.assembler.dofs().gather(&self.positions)
    }

    /// Total energy at `u`.
    pub fn energy(&mut self, u: &[f64]) -> Result<f64, SystemError> {
        self.check_sets()?;
        self.assembler.dofs().scatter(u, &mut self.positions);
        Ok(self
            .assembler
            .energy_of_checked(&self.sets, &self.positions, self.dt)?)
    }
}

impl System for ElementSystem<'_> {
    fn dim(&self) -> usize {
        self.assembler.dofs().n_free()
    }

    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError> {
        self.check_sets()?;
        self.assembler.dofs().scatter(u, &mut self.positions);
        Ok(self
            .assembler
            .residual_of_checked(&self.sets, &self.positions, self.dt, r)?)
    }

    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError> {
        self.check_sets()?;
        self.assembler.dofs().scatter(u, &mut self.positions);
        let (e, k) = self
            .assembler
            .tangent_of_checked(&self.sets, &self.positions, self.dt, r)?;
        Ok((e, k.as_ref()))
    }

    fn convex_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        Some(self.modified_tangent(u, r, false))
    }

    fn projected_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        Some(self.modified_tangent(u, r, true))
    }

    fn pattern_id(&self) -> u64 {
        self.assembler.pattern_id()
    }

    fn parts(&self) -> usize {
        self.assembler.n_blocks()
    }

    fn part_unknowns(&self, p: usize, out: &mut Vec<usize>) {
        out.extend(self.assembler.block_unknowns(p));
    }

    fn energy_only(&mut self, u: &[f64]) -> Option<Result<f64, SystemError>> {
        Some(self.energy(u))
    }

    fn part_model_errors(
        &mut self,
        u: &[f64],
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<(), SystemError> {
        self.check_sets()?;
        let trial: Vec<f64> = u.iter().zip(du).map(|(a, b)| a + b).collect();
        self.assembler.dofs().scatter(&trial, &mut self.positions);
        Ok(self.assembler.model_errors_of_checked(
            &self.sets,
            &self.positions,
            self.dt,
            du,
            errors,
        )?)
    }
}
