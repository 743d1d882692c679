//! A Cholesky solve in mixed precision (opt-in, [`crate::linsolve::LinearSolver::mixed_precision`]):
//! the factor in single precision, whose numeric factorisation moves half the bytes and runs
//! twice the values per vector instruction, and the solution refined in double precision
//! against the double-precision matrix (Moler's iterative refinement, as LAPACK's `dsposv`):
//! x ← x + L⁻ᵀL⁻¹(b − A x), until the residual's backward error is at the level of a
//! double-precision solve. Where the single-precision factorisation fails or the refinement
//! does not converge, the caller factorises in double precision, so that every answer is
//! one a double-precision solve would accept: a matrix positive definite in double precision
//! is never reported indefinite for a single-precision pivot, and a singular one is caught
//! by the same probe test.

use super::Cholesky;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::LltRef;
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut};

/// Refinement steps before the single-precision factor is given up for a double one.
/// Each step contracts the error by about κ(A)·2⁻²⁴; LAPACK's `dsposv` allows 30, but a
/// step costs two triangular solves, and a contraction that needs more than this many
/// steps has already cost more than the double-precision factorisation saves.
const MAX_STEPS: usize = 8;

/// The single-precision parts, allocated at the first mixed-precision solve of a pattern.
pub(super) struct Mixed {
    values: Vec<f32>,
    factor: Vec<f32>,
    scratch: MemBuffer,
    /// Two right-hand sides (the system's and the probe's) in the elimination order,
    /// column-major: the right-hand sides, the iterates, the residuals, the corrections.
    b: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    d: Vec<f32>,
    /// Refinement steps of the last solve, 0 where its single-precision factorisation
    /// failed (for tests and benches).
    pub steps: usize,
    /// Solves of this pattern handed to the double-precision factorisation.
    pub fallbacks: usize,
}

impl Mixed {
    pub fn new(chol: &Cholesky) -> Result<Self, super::LinearError> {
        let n = chol.order.len();
        let s = &chol.symbolic;
        let scratch = MemBuffer::try_new(StackReq::any_of(&[
            s.factorize_numeric_llt_scratch::<f32>(chol.par, Default::default()),
            s.solve_in_place_scratch::<f32>(2, super::SOLVE_PAR),
        ]))
        .map_err(|e| super::LinearError::Symbolic(format!("scratch memory: {e:?}")))?;
        Ok(Self {
            values: vec![0.0; chol.lower_values.len()],
            factor: vec![0.0; s.len_val()],
            scratch,
            b: vec![0.0; 2 * n],
            x: vec![0.0; 2 * n],
            r: vec![0.0; 2 * n],
            d: vec![0.0; 2 * n],
            steps: 0,
            fallbacks: 0,
        })
    }
}

impl Cholesky {
    /// Solves `P A Pᵀ` (its lower triangle in `lower_values`, shifted as asked) for `rhs`
    /// and the probe vector with a single-precision factor and refinement; false where the
    /// single-precision factorisation fails or the refinement does not converge (the
    /// caller then factorises in double precision). On success `solution` and `probe_x`
    /// hold the two solutions in the original order.
    pub(super) fn mixed_solve(&mut self, rhs: &[f64]) -> Result<bool, super::LinearError> {
        if self.mixed.is_none() {
            self.mixed = Some(Mixed::new(self)?);
        }
        let m = self.mixed.as_mut().expect("set above");
        m.steps = 0;
        // Counted back where the refinement converges.
        m.fallbacks += 1;
        for (v, &w) in m.values.iter_mut().zip(&self.lower_values) {
            *v = w as f32;
        }
        // A value beyond f32's range makes an infinite entry: no single-precision factor.
        if !m.values.iter().all(|v| v.is_finite()) {
            return Ok(false);
        }
        let result = self.symbolic.factorize_numeric_llt(
            &mut m.factor,
            SparseColMatRef::new(self.lower.as_ref(), &m.values),
            faer::Side::Lower,
            Default::default(),
            self.par,
            MemStack::new(&mut m.scratch),
            Default::default(),
        );
        if result.is_err() {
            return Ok(false);
        }
        let n = self.order.len();
        for (k, &i) in self.order.iter().enumerate() {
            m.b[k] = rhs[i];
            m.b[n + k] = self.probe[i];
        }
        m.x.fill(0.0);
        m.r.copy_from_slice(&m.b);
        let a = SparseColMatRef::new(self.lower.as_ref(), &self.lower_values);
        let a_norm = symmetric_inf_norm(a);
        let tol = (n as f64).sqrt() * f64::EPSILON * a_norm;
        let llt = LltRef::new(&self.symbolic, &m.factor);
        let mut converged = false;
        while m.steps < MAX_STEPS {
            m.steps += 1;
            for (d, &r) in m.d.iter_mut().zip(&m.r) {
                *d = r as f32;
            }
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut m.d, n, 2),
                super::SOLVE_PAR,
                MemStack::new(&mut m.scratch),
            );
            for (x, &d) in m.x.iter_mut().zip(&m.d) {
                *x += f64::from(d);
            }
            residual(a, &m.b, &m.x, &mut m.r, n);
            let small = |c: usize| {
                let col = c * n..(c + 1) * n;
                let inf = |v: &[f64]| v.iter().fold(0.0f64, |s, x| s.max(x.abs()));
                let (r, x) = (inf(&m.r[col.clone()]), inf(&m.x[col]));
                r.is_finite() && x.is_finite() && r <= tol * x
            };
            if small(0) && small(1) {
                converged = true;
                break;
            }
        }
        if !converged {
            return Ok(false);
        }
        m.fallbacks -= 1;
        for (k, &i) in self.order.iter().enumerate() {
            self.solution[i] = m.x[k];
            self.probe_x[i] = m.x[n + k];
        }
        Ok(true)
    }

    /// Refinement steps of the last mixed-precision solve and the solves of this pattern
    /// that fell back to double precision ((0, 0) before the first).
    pub fn mixed_counts(&self) -> (usize, usize) {
        self.mixed
            .as_ref()
            .map_or((0, 0), |m| (m.steps, m.fallbacks))
    }
}

/// ‖A‖∞ of the symmetric matrix whose lower triangle is `a`.
fn symmetric_inf_norm(a: SparseColMatRef<'_, usize, f64>) -> f64 {
    let mut rows = vec![0.0f64; a.nrows()];
    for j in 0..a.ncols() {
        for (i, &v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
            rows[i] += v.abs();
            if i != j {
                rows[j] += v.abs();
            }
        }
    }
    rows.iter().fold(0.0, |m, &v| m.max(v))
}

/// r = b − A x for the two columns of `b` and `x` (length n each), A symmetric with lower
/// triangle `a`.
fn residual(a: SparseColMatRef<'_, usize, f64>, b: &[f64], x: &[f64], r: &mut [f64], n: usize) {
    r.copy_from_slice(b);
    for c in 0..2 {
        let (x, r) = (&x[c * n..(c + 1) * n], &mut r[c * n..(c + 1) * n]);
        for j in 0..n {
            let (xj, mut rj) = (x[j], 0.0);
            for (i, &v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
                if i == j {
                    rj += v * xj;
                } else {
                    r[i] -= v * xj;
                    rj += v * x[i];
                }
            }
            r[j] -= rj;
        }
    }
}
