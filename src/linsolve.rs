//! Sparse factorisation with the symbolic analysis kept across Newton iterations.

use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Llt, Lu, SymbolicLlt, SymbolicLu};
use faer::sparse::linalg::LltError;
use faer::sparse::SparseColMatRef;
use faer::{Conj, Side};
use thiserror::Error;

/// Which factorisation solved a system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Factorization {
    Cholesky,
    Lu,
}

#[derive(Debug, Error, Clone)]
pub enum LinearError {
    #[error("symbolic analysis failed: {0}")]
    Symbolic(String),
    #[error("the tangent is singular ({0})")]
    Singular(String),
}

/// Cholesky first (the tangent of a potential is symmetric), LU when a pivot is not
/// positive. Both symbolic analyses are cached under the pattern identifier that the
/// caller supplies, and redone only when it changes (a topology change).
#[derive(Default)]
pub struct LinearSolver {
    llt: Option<(u64, SymbolicLlt<usize>)>,
    lu: Option<(u64, SymbolicLu<usize>)>,
    /// Skip Cholesky, e.g. for a non-symmetric tangent.
    pub lu_only: bool,
    /// How many symbolic analyses were done (for tests and benches).
    pub symbolic_count: usize,
}

impl LinearSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves `a x = rhs` in place. `a` must hold both triangles.
    pub fn solve(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
    ) -> Result<Factorization, LinearError> {
        let mut b = rhs.to_vec();
        if !self.lu_only {
            if self.llt.as_ref().map(|s| s.0) != Some(pattern) {
                let s = SymbolicLlt::try_new(a.symbolic(), Side::Lower)
                    .map_err(|e| LinearError::Symbolic(format!("{e:?}")))?;
                self.symbolic_count += 1;
                self.llt = Some((pattern, s));
            }
            let sym = self.llt.as_ref().map(|s| s.1.clone()).expect("set above");
            match Llt::try_new_with_symbolic(sym, a, Side::Lower) {
                Ok(llt) => {
                    let col = faer::ColMut::from_slice_mut(&mut b);
                    llt.solve_in_place_with_conj(Conj::No, col.as_mat_mut());
                    if b.iter().all(|v| v.is_finite()) {
                        rhs.copy_from_slice(&b);
                        return Ok(Factorization::Cholesky);
                    }
                    b.copy_from_slice(rhs);
                }
                Err(LltError::Numeric(_)) => {}
                Err(LltError::Generic(e)) => return Err(LinearError::Singular(format!("{e:?}"))),
            }
        }
        if self.lu.as_ref().map(|s| s.0) != Some(pattern) {
            let s = SymbolicLu::try_new(a.symbolic())
                .map_err(|e| LinearError::Symbolic(format!("{e:?}")))?;
            self.symbolic_count += 1;
            self.lu = Some((pattern, s));
        }
        let sym = self.lu.as_ref().map(|s| s.1.clone()).expect("set above");
        let lu = Lu::try_new_with_symbolic(sym, a)
            .map_err(|e| LinearError::Singular(format!("{e:?}")))?;
        let col = faer::ColMut::from_slice_mut(&mut b);
        lu.solve_in_place_with_conj(Conj::No, col.as_mat_mut());
        if !b.iter().all(|v| v.is_finite()) {
            return Err(LinearError::Singular("LU solution is not finite".into()));
        }
        rhs.copy_from_slice(&b);
        Ok(Factorization::Lu)
    }
}
