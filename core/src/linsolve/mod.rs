//! Linear solves for the Newton driver: the [`LinearSolve`] trait, and [`LinearSolver`], its
//! default implementation by faer's sparse Cholesky and LU with the symbolic analysis kept
//! across Newton iterations.

mod cholesky;
mod dissection;
mod inverse;
mod lanczos;
mod resolve;
mod tally;

pub use cholesky::Ordering;
pub use dissection::{nested_dissection, unknown_coordinates};
pub use resolve::solve_diagonal_update;
pub use tally::{Tally, TallyingSolver};

pub(crate) use cholesky::diagonal_positions;
use cholesky::Cholesky;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::SparseColMatRef;
use faer::Conj;
use thiserror::Error;

/// Which factorisation solved a system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub enum Factorization {
    Cholesky,
    Lu,
    /// Cholesky of the tangent plus a multiple of its diagonal, where the tangent itself is
    /// not positive definite or a trust region asked for a shorter step.
    ShiftedCholesky,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum LinearError {
    #[error("symbolic analysis failed: {0}")]
    Symbolic(String),
    #[error("the tangent is singular ({0})")]
    Singular(String),
    #[error("{0}")]
    InvalidOption(String),
}

/// Growth ‖x‖∞·max|a_ii| / ‖b‖∞ of a solution beyond which the matrix is taken as
/// numerically singular: it bounds the condition number from below, and at 1/(16ε) the
/// solution has no correct digit left.
const SINGULAR_GROWTH: f64 = 1.0 / (16.0 * f64::EPSILON);

/// Relative shift floor: entries of the shift scale D = |diag a| are at least this times
/// the largest, so that a zero diagonal entry is shifted too.
const DIAGONAL_FLOOR: f64 = 1e-8;

/// A solver of the Newton systems. `pattern` identifies the sparsity pattern of `a`, so that
/// an implementation may keep its symbolic analysis while it does not change; `a` holds
/// both triangles and every diagonal entry.
pub trait LinearSolve {
    /// Solves `a x = rhs` in place, `a` as it is (any factorisation).
    fn solve(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
    ) -> Result<Factorization, LinearError>;

    /// Solves `(a + τ D) x = rhs` in place by Cholesky, D = max(|diag a|, 10⁻⁸ max|diag a|),
    /// and returns true; returns false, with `rhs` unchanged, where that matrix is not
    /// numerically positive definite. At τ = 0 a numerically singular `a` is the error
    /// `Singular` (a shifted matrix that is singular is just not positive definite).
    fn solve_shifted(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        tau: f64,
        rhs: &mut [f64],
    ) -> Result<bool, LinearError>;

    /// Solves again with the factor of the last [`LinearSolve::solve_shifted`] that
    /// returned true, for the `rhs.len() / n` right-hand sides stored one after another in
    /// `rhs`, and returns true; false, `rhs` unchanged, where no such factor is kept (the
    /// default; a factorisation failed since, the pattern changed, or it was not a
    /// double-precision Cholesky) (resolve.rs).
    fn resolve(&mut self, _pattern: u64, _rhs: &mut [f64]) -> Result<bool, LinearError> {
        Ok(false)
    }

    /// The block (F⁻¹)_{SS} of the inverse of the same matrix F as
    /// [`LinearSolve::resolve`], S = `unknowns`, into `out` (|S|² values, symmetric), and
    /// true; false, `out` unchanged, where no such factor is kept (the default) or where
    /// the block would cost more than a factorisation.
    fn inverse_block(
        &mut self,
        _pattern: u64,
        _unknowns: &[usize],
        _out: &mut [f64],
    ) -> Result<bool, LinearError> {
        Ok(false)
    }
}

/// A solution of `(a + τ D) x = rhs` with `a + τ D` positive definite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Positive {
    pub factorization: Factorization,
    /// τ (0 when `a` itself is positive definite).
    pub shift: f64,
    /// Numeric factorisations it took.
    pub factorizations: usize,
}

/// What the shift scan of [`solve_positive`] takes from the iterations before it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftScan {
    /// The scan starts at a quarter of this shift (0: no hint; see [`solve_positive`]).
    pub hint: f64,
    /// The factor between successive shifts; a finite number above 1.
    pub growth: f64,
    /// Whether the last matrix of this solve needed a shift: successive tangents tend to
    /// be alike, so the Lanczos bound is computed before the unshifted Cholesky, and where
    /// it proves the matrix indefinite that Cholesky, which would fail, is not done.
    pub expect_indefinite: bool,
}

impl ShiftScan {
    /// A scan from the first shift worth trying, with no knowledge of earlier matrices.
    pub fn fresh(growth: f64) -> Self {
        Self {
            hint: 0.0,
            growth,
            expect_indefinite: false,
        }
    }
}

/// Solves `(a + τ D) x = rhs` in place with τ = 0 if Cholesky succeeds there, and otherwise
/// the smallest of τ_s, gτ_s, g²τ_s, … for which it does (g = `scan.growth`) (Nocedal &
/// Wright, Algorithm 3.3, with the shift scaled by the diagonal, D as in
/// [`LinearSolve::solve_shifted`]): a descent direction of an energy even where its Hessian
/// is indefinite, and the plain Newton step wherever it is positive definite. τ_s is the
/// first shift worth trying ([`first_shift`]), or a quarter of `scan.hint` (the last
/// iteration's shift; also below the first, see [`scan_start`]): successive tangents need
/// similar shifts, and
/// scanning up from τ₀ each time took 6–13 factorisations per shifted iteration on the
/// tyssue sheets (docs/PERFORMANCE.md). Shifts of the scan that a Lanczos bound proves too
/// small — the unshifted Cholesky among them, where `scan.expect_indefinite` has the bound
/// computed first — are skipped without a factorisation (lanczos.rs): the scan ends on the
/// same τ with the same solution, with fewer factorisations. `ritz` carries the bound's
/// Lanczos start from one call to the next (empty at first; see lanczos.rs).
pub fn solve_positive<L: LinearSolve + ?Sized>(
    linear: &mut L,
    pattern: u64,
    a: SparseColMatRef<'_, usize, f64>,
    rhs: &mut [f64],
    scan: &ShiftScan,
    ritz: &mut Vec<f64>,
) -> Result<Positive, LinearError> {
    let growth = scan.growth;
    if !(growth.is_finite() && growth > 1.0) {
        return Err(LinearError::InvalidOption(format!(
            "shift_growth = {growth}: the shift scan needs a finite factor above 1"
        )));
    }
    // The shift every τ below which is proven to leave a + τD indefinite.
    let mut needed = |a| -> Result<f64, LinearError> {
        Ok(-lanczos::smallest_ritz_value(a, &shift_weights(a)?, ritz))
    };
    let mut bound = None;
    if scan.expect_indefinite {
        bound = Some(needed(a)?);
    }
    let proven_indefinite = bound.is_some_and(|b| lanczos::proven_too_small(0.0, b));
    let mut factorizations = 0;
    if !proven_indefinite {
        factorizations += 1;
        // A singular tangent is not positive definite either: shift it like an indefinite
        // one.
        let unshifted = match linear.solve_shifted(pattern, a, 0.0, rhs) {
            Err(LinearError::Singular(_)) => false,
            other => other?,
        };
        if unshifted {
            return Ok(Positive {
                factorization: Factorization::Cholesky,
                shift: 0.0,
                factorizations,
            });
        }
    }
    let bound = match bound {
        Some(b) => b,
        None => needed(a)?,
    };
    let mut tau = scan_start(first_shift(a)?, scan.hint);
    while lanczos::proven_too_small(tau, bound) && tau * growth <= MAX_SHIFT {
        tau *= growth;
    }
    // A shift of 1e15·scale is far beyond any indefiniteness of a finite tangent, so
    // failing it means the values are not finite.
    while tau <= MAX_SHIFT {
        factorizations += 1;
        if linear.solve_shifted(pattern, a, tau, rhs)? {
            return Ok(Positive {
                factorization: Factorization::ShiftedCholesky,
                shift: tau,
                factorizations,
            });
        }
        tau *= growth;
    }
    Err(LinearError::Singular(
        "no shift made the tangent positive definite".into(),
    ))
}

/// Where the scan of shifts starts: a quarter of `hint` (the last iteration's shift), or
/// the first shift worth trying `first` where there is no hint. A hint may take the start
/// below [`SHIFT_START`], down to [`WARM_SHIFT_FLOOR`]: a tangent that needed the smallest
/// grid shift may need far less, and the grid alone held the steps of a free edge's
/// tension-free arc vertices at τ = 10⁻³ for a thousand iterations, its soft modes
/// (generalised eigenvalues about −10⁻⁷, below what the Lanczos bound resolves)
/// converging at about τ/λ per iteration (docs/MODEL.md §10). A `first` raised above
/// [`SHIFT_START`] by a negative diagonal entry is kept: below it that entry stays negative.
fn scan_start(first: f64, hint: f64) -> f64 {
    let warm = 0.25 * hint;
    if hint > 0.0 && first == SHIFT_START {
        warm.max(WARM_SHIFT_FLOOR)
    } else {
        first.max(warm)
    }
}

/// The smallest relative shift a warm-started scan starts from.
const WARM_SHIFT_FLOOR: f64 = 1e-10;

/// The largest relative shift the scan tries.
const MAX_SHIFT: f64 = 1e15;

/// The first relative shift worth trying on a tangent that is not positive definite.
const SHIFT_START: f64 = 1e-3;

/// The first shift to try where `a` is not positive definite: [`SHIFT_START`], or more if
/// that leaves a diagonal entry negative.
pub fn first_shift(a: SparseColMatRef<'_, usize, f64>) -> Result<f64, LinearError> {
    let (d, scale) = diagonal(a)?;
    let min_d = d
        .iter()
        .map(|&v| v / shift_weight(v, scale))
        .fold(f64::INFINITY, f64::min);
    Ok(if min_d > 0.0 {
        SHIFT_START
    } else {
        SHIFT_START - min_d
    })
}

/// D's diagonal for `a`: the weights of the shift τD.
fn shift_weights(a: SparseColMatRef<'_, usize, f64>) -> Result<Vec<f64>, LinearError> {
    let (d, scale) = diagonal(a)?;
    Ok(d.iter().map(|&v| shift_weight(v, scale)).collect())
}

/// D's entry for a diagonal entry `d` of a matrix whose largest is `scale`: the weight
/// of the shift τD in [`LinearSolve::solve_shifted`].
pub(crate) fn shift_weight(d: f64, scale: f64) -> f64 {
    d.abs().max(DIAGONAL_FLOOR * scale)
}

/// The diagonal of `a` and its largest magnitude; an error if an entry is missing or the
/// largest is not a positive finite number.
pub fn diagonal(a: SparseColMatRef<'_, usize, f64>) -> Result<(Vec<f64>, f64), LinearError> {
    let d = diagonal_positions(a)?
        .iter()
        .map(|&k| a.val()[k])
        .collect::<Vec<_>>();
    let scale = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale.is_finite() && scale > 0.0) {
        return Err(LinearError::Singular(format!(
            "the tangent's largest diagonal entry is {scale}"
        )));
    }
    Ok((d, scale))
}

/// An error if `x`, the solution of a system with right-hand side `b` and diagonal scale
/// `scale`, is not finite or grew beyond [`SINGULAR_GROWTH`].
pub(super) fn check_solution(
    x: &[f64],
    b: &[f64],
    scale: f64,
    what: &str,
) -> Result<(), LinearError> {
    let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !x.iter().all(|v| v.is_finite()) {
        return Err(LinearError::Singular(format!(
            "{what} solution is not finite"
        )));
    }
    let growth = norm(x) * scale / norm(b);
    if growth > SINGULAR_GROWTH {
        return Err(LinearError::Singular(format!(
            "{what} solution grew by {growth:.1e}: condition number at least that"
        )));
    }
    Ok(())
}

/// The default [`LinearSolve`]: Cholesky first (the tangent of a potential is symmetric),
/// LU when a pivot is not positive. Both symbolic analyses are cached under the pattern
/// identifier that the caller supplies, and redone only when it changes (a topology change);
/// a numeric Cholesky reuses the factor's storage and scratch memory of the last one.
#[derive(Default)]
pub struct LinearSolver {
    llt: Option<Cholesky>,
    lu: Option<(u64, SymbolicLu<usize>)>,
    /// Skip Cholesky, e.g. for a non-symmetric tangent.
    pub lu_only: bool,
    /// The fill-reducing ordering of the next Cholesky analyses (a change takes effect
    /// at the next pattern).
    pub ordering: Ordering,
    /// Cholesky factors in single precision with the solution refined in double
    /// precision (linsolve/cholesky/mixed.rs), falling back to a double-precision factor
    /// where that fails. Off by default: the solutions agree with a double-precision
    /// solve's to its backward error, not bit for bit.
    pub mixed_precision: bool,
    /// The coordinates of each unknown, for [`Ordering::NestedDissection`]: read at the
    /// analysis of each new pattern, so a caller whose unknowns move or change sets them
    /// before the solves of a pattern that may be new.
    pub coordinates: Vec<[f64; 2]>,
    /// Patterns that [`Ordering::NestedDissection`] had to order by minimum degree
    /// because [`LinearSolver::coordinates`] did not match their unknowns.
    pub ordering_fallbacks: usize,
    /// How many symbolic analyses were done (for tests and benches).
    pub symbolic_count: usize,
    /// How many numeric factorisations were done (for tests and benches).
    pub numeric_count: usize,
}

/// A clone has this solver's settings and counts, and no cached analysis: the caches are
/// rebuilt from the pattern at the clone's first solve, and every factor is the same as
/// with them (`core/tests/linsolve.rs`), so a clone solves as this solver does. (The
/// Cholesky's scratch memory is not `Clone`, and a copy of it would save one analysis.)
impl Clone for LinearSolver {
    fn clone(&self) -> Self {
        Self {
            llt: None,
            lu: None,
            lu_only: self.lu_only,
            ordering: self.ordering.clone(),
            mixed_precision: self.mixed_precision,
            coordinates: self.coordinates.clone(),
            ordering_fallbacks: self.ordering_fallbacks,
            symbolic_count: self.symbolic_count,
            numeric_count: self.numeric_count,
        }
    }
}

impl LinearSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// A solver whose Cholesky analyses use `ordering`.
    pub fn with_ordering(ordering: Ordering) -> Self {
        Self {
            ordering,
            ..Self::default()
        }
    }

    /// Values in the Cholesky factor of the last pattern analysed (None before the first):
    /// the fill of its ordering.
    pub fn factor_len(&self) -> Option<usize> {
        self.llt.as_ref().map(Cholesky::factor_len)
    }

    /// Refinement steps of the last mixed-precision solve (0 before the first, and where
    /// its single-precision factorisation failed).
    pub fn refinement_steps(&self) -> usize {
        self.llt.as_ref().map_or(0, |c| c.mixed_counts().0)
    }

    /// Mixed-precision solves of the last pattern that the double-precision
    /// factorisation answered: the single-precision one failed or did not refine.
    pub fn mixed_fallbacks(&self) -> usize {
        self.llt.as_ref().map_or(0, |c| c.mixed_counts().1)
    }

    /// Floating-point operations of a numeric Cholesky factorisation of the last pattern
    /// analysed (None before the first): the work of its ordering.
    pub fn factor_flops(&self) -> Option<f64> {
        self.llt.as_ref().map(Cholesky::factor_flops)
    }

    /// The Cholesky analysis of `pattern`, redone only when the pattern changed.
    fn cholesky(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
    ) -> Result<&mut Cholesky, LinearError> {
        if self.llt.as_ref().map(|c| c.pattern) != Some(pattern) {
            self.llt = None;
            if self.ordering == Ordering::NestedDissection && self.coordinates.len() != a.nrows() {
                self.ordering_fallbacks += 1;
            }
            self.llt = Some(Cholesky::new(
                pattern,
                a,
                &self.ordering,
                &self.coordinates,
            )?);
            self.symbolic_count += 1;
        }
        Ok(self.llt.as_mut().expect("set above"))
    }

    fn lu_solve(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
    ) -> Result<(), LinearError> {
        if self.lu.as_ref().map(|s| s.0) != Some(pattern) {
            let s = SymbolicLu::try_new(a.symbolic())
                .map_err(|e| LinearError::Symbolic(format!("{e:?}")))?;
            self.symbolic_count += 1;
            self.lu = Some((pattern, s));
        }
        let sym = self.lu.as_ref().map(|s| s.1.clone()).expect("set above");
        self.numeric_count += 1;
        let lu = Lu::try_new_with_symbolic(sym, a)
            .map_err(|e| LinearError::Singular(format!("{e:?}")))?;
        let mut b = rhs.to_vec();
        let col = faer::ColMut::from_slice_mut(&mut b);
        lu.solve_in_place_with_conj(Conj::No, col.as_mat_mut());
        check_solution(&b, rhs, diagonal(a)?.1, "LU")?;
        rhs.copy_from_slice(&b);
        Ok(())
    }
}

impl LinearSolve for LinearSolver {
    fn solve(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
    ) -> Result<Factorization, LinearError> {
        if !self.lu_only && self.solve_shifted(pattern, a, 0.0, rhs)? {
            return Ok(Factorization::Cholesky);
        }
        self.lu_solve(pattern, a, rhs)?;
        Ok(Factorization::Lu)
    }

    fn solve_shifted(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        tau: f64,
        rhs: &mut [f64],
    ) -> Result<bool, LinearError> {
        self.numeric_count += 1;
        let mixed = self.mixed_precision;
        let chol = self.cholesky(pattern, a)?;
        let scale = chol
            .diagonal
            .iter()
            .fold(0.0f64, |m, &k| m.max(a.val()[k].abs()));
        if !(scale.is_finite() && scale > 0.0) {
            return Err(LinearError::Singular(format!(
                "the tangent's largest diagonal entry is {scale}"
            )));
        }
        match chol.factor_solve(a, tau, scale, rhs, mixed) {
            // A shifted matrix that is numerically singular is on the boundary of the
            // positive definite ones: not positive definite, so that a larger shift is tried.
            Err(LinearError::Singular(_)) if tau != 0.0 => Ok(false),
            other => other,
        }
    }

    fn resolve(&mut self, pattern: u64, rhs: &mut [f64]) -> Result<bool, LinearError> {
        resolve::resolve(self.llt.as_ref(), pattern, rhs)
    }

    fn inverse_block(
        &mut self,
        pattern: u64,
        unknowns: &[usize],
        out: &mut [f64],
    ) -> Result<bool, LinearError> {
        match self.llt.as_mut().filter(|c| c.pattern == pattern) {
            Some(chol) => chol.inverse_block(unknowns, out),
            None => Ok(false),
        }
    }
}
