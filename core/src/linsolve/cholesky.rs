//! The sparse Cholesky factorisation of one sparsity pattern, kept across Newton
//! iterations: the symbolic analysis (fill-reducing ordering, elimination tree, supernodes),
//! the storage of the factor's values and the scratch memory, so that a numeric
//! factorisation allocates nothing.

use super::{check_solution, LinearError};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SparseColMatRef;
use faer::{Conj, Par, Side};

/// Numeric factorisations with at least this many values in the factor run on every
/// thread; below it the hand-off to the thread pool costs more than it saves (measured on
/// the tyssue sheets: 6657 unknowns, 6.5e5 values, 6.5 ms sequential against 25 ms on two
/// threads; docs/PERFORMANCE.md).
const PARALLEL_MIN_VALUES: usize = 20_000_000;

/// The fill-reducing ordering of the symbolic analysis.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Ordering {
    /// Approximate minimum degree, computed from the pattern (faer's default).
    #[default]
    Amd,
    /// A permutation given by the caller, `order[k]` the unknown eliminated k-th: for
    /// instance a nested dissection from the mesh geometry.
    Custom(Vec<usize>),
}

/// The symbolic factorisation of one pattern with everything a numeric one reuses.
pub(super) struct Cholesky {
    pub pattern: u64,
    symbolic: SymbolicCholesky<usize>,
    /// Position of each diagonal entry in the value array of the matrix.
    pub diagonal: Vec<usize>,
    /// Values of the factor L, overwritten by each numeric factorisation.
    factor: Vec<f64>,
    scratch: MemBuffer,
    par: Par,
    /// The fixed probe vector of the singularity test, and its solution.
    probe: Vec<f64>,
    probe_x: Vec<f64>,
}

impl Cholesky {
    /// The symbolic analysis of the lower triangle of `a` under `ordering`.
    pub fn new(
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        ordering: &Ordering,
    ) -> Result<Self, LinearError> {
        let n = a.nrows();
        let inverse;
        let ord = match ordering {
            Ordering::Amd => SymmetricOrdering::Amd,
            Ordering::Custom(order) => {
                inverse = inverse_permutation(order, n)?;
                SymmetricOrdering::Custom(PermRef::new_checked(order, &inverse, n))
            }
        };
        // Supernodal always: the element blocks of a tissue (a cell couples all its
        // vertices) make dense supernodes, and the simplicial variant that faer's automatic
        // choice picks at a few thousand unknowns measured 2× slower (docs/PERFORMANCE.md).
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(a.symbolic(), Side::Lower, ord, params)
            .map_err(|e| LinearError::Symbolic(format!("{e:?}")))?;
        let par = if symbolic.len_val() >= PARALLEL_MIN_VALUES {
            Par::rayon(0)
        } else {
            Par::Seq
        };
        let scratch = MemBuffer::try_new(StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, par),
        ]))
        .map_err(|e| LinearError::Symbolic(format!("scratch memory: {e:?}")))?;
        // Entries of one sign and varying size: not orthogonal to any null vector of a
        // tangent in practice.
        let probe: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64 * 0.7).sin()).collect();
        Ok(Self {
            pattern,
            diagonal: diagonal_positions(a)?,
            factor: vec![0.0; symbolic.len_val()],
            symbolic,
            scratch,
            par,
            probe_x: probe.clone(),
            probe,
        })
    }

    /// Values in the factor L: the fill of the ordering.
    pub fn factor_len(&self) -> usize {
        self.factor.len()
    }

    /// Factorises `a` (the pattern analysed) and solves `a x = rhs` in place; false, with
    /// `rhs` unchanged, when `a` is not numerically positive definite (a pivot is not
    /// positive, or the solution is not finite). A singular `a` can pass the pivots on
    /// round-off alone, and `rhs` need not reach its null space, so the fixed probe vector
    /// is solved as well: its growth beyond the singular bound (with `scale` the largest
    /// diagonal entry) is reported as `Singular`. Two triangular solves more, against a
    /// factorisation.
    pub fn factor_solve(
        &mut self,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
        scale: f64,
        x: &mut Vec<f64>,
    ) -> Result<bool, LinearError> {
        let stack = MemStack::new(&mut self.scratch);
        let result = self.symbolic.factorize_numeric_llt(
            &mut self.factor,
            a,
            Side::Lower,
            Default::default(),
            self.par,
            stack,
            Default::default(),
        );
        // The only error of the numeric factorisation is a pivot that is not positive.
        if result.is_err() {
            return Ok(false);
        }
        let llt = LltRef::new(&self.symbolic, &self.factor);
        x.clear();
        x.extend_from_slice(rhs);
        let stack = MemStack::new(&mut self.scratch);
        let col = faer::ColMut::from_slice_mut(x);
        llt.solve_in_place_with_conj(Conj::No, col.as_mat_mut(), self.par, stack);
        if !x.iter().all(|v| v.is_finite()) {
            return Ok(false);
        }
        self.probe_x.copy_from_slice(&self.probe);
        let stack = MemStack::new(&mut self.scratch);
        let col = faer::ColMut::from_slice_mut(&mut self.probe_x);
        llt.solve_in_place_with_conj(Conj::No, col.as_mat_mut(), self.par, stack);
        check_solution(&self.probe_x, &self.probe, scale, "Cholesky")?;
        rhs.copy_from_slice(x);
        Ok(true)
    }
}

/// inverse[order[k]] = k; an error unless `order` is a permutation of 0..n.
fn inverse_permutation(order: &[usize], n: usize) -> Result<Vec<usize>, LinearError> {
    let bad = |what: String| LinearError::Symbolic(format!("custom ordering: {what}"));
    if order.len() != n {
        return Err(bad(format!("{} entries for {n} unknowns", order.len())));
    }
    let mut inverse = vec![usize::MAX; n];
    for (k, &i) in order.iter().enumerate() {
        if i >= n || inverse[i] != usize::MAX {
            return Err(bad(format!(
                "entry {k} is {i}: not a permutation of 0..{n}"
            )));
        }
        inverse[i] = k;
    }
    Ok(inverse)
}

/// Position of each diagonal entry in the value array of `a`.
pub(crate) fn diagonal_positions(
    a: SparseColMatRef<'_, usize, f64>,
) -> Result<Vec<usize>, LinearError> {
    let (cp, ri) = (a.col_ptr(), a.row_idx());
    (0..a.ncols())
        .map(|j| {
            (cp[j]..cp[j + 1])
                .find(|&k| ri[k] == j)
                .ok_or_else(|| LinearError::Symbolic(format!("column {j} has no diagonal entry")))
        })
        .collect()
}
