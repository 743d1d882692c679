//! The sparse Cholesky factorisation of one sparsity pattern, kept across Newton
//! iterations: the symbolic analysis (fill-reducing ordering, elimination tree, supernodes),
//! the storage of the factor's values and the scratch memory, so that a numeric
//! factorisation allocates nothing.

mod mixed;

use super::{check_solution, nested_dissection, LinearError};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::{amd, SupernodalThreshold};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, Par, Side};

/// Numeric factorisations with at least this many values in the factor run on every
/// thread; below it the hand-off to the thread pool costs more than it saves (measured on
/// the tyssue sheets: 6657 unknowns, 6.5e5 values, 6.5 ms sequential against 25 ms on two
/// threads; docs/PERFORMANCE.md).
const PARALLEL_MIN_VALUES: usize = 20_000_000;

/// The triangular solves run sequentially whatever the factorisation's parallelism: faer's
/// parallel product of a column-major block with a vector splits the sum over the columns
/// among the threads and adds the parts afterwards, so its bits depend on the number of
/// threads; the numeric factorisation's kernels (products of blocks, split over the
/// output) do not. A solve is two passes over the factor against its factorisation's
/// work of a few hundred (tests/threads.rs).
const SOLVE_PAR: Par = Par::Seq;

/// The fill-reducing ordering of the symbolic analysis.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Ordering {
    /// Approximate minimum degree, computed from the pattern (faer's default).
    #[default]
    Amd,
    /// A permutation given by the caller, `order[k]` the unknown eliminated k-th: for
    /// instance a nested dissection from the mesh geometry.
    Custom(Vec<usize>),
    /// [`super::nested_dissection`] of each new pattern from the coordinates of its
    /// unknowns in [`super::LinearSolver::coordinates`], for callers whose pattern changes
    /// (a remeshed tissue); where the coordinates given do not match the pattern's
    /// unknowns in number, that pattern is ordered by minimum degree
    /// ([`super::LinearSolver::ordering_fallbacks`] counts it).
    NestedDissection,
}

/// The symbolic factorisation of one pattern with everything a numeric one reuses.
///
/// The matrix is permuted into the fill-reducing order here, by a gather through a map
/// computed once per pattern, and factorised in that order (faer's symbolic analysis of
/// the permuted lower triangle, under the identity ordering): faer would otherwise permute
/// it anew at every numeric factorisation, a general scatter that took a tenth of a tyssue
/// relaxation (docs/PERFORMANCE.md). The permuted matrix is the one faer builds, entry for
/// entry, so the factor is too.
pub(super) struct Cholesky {
    pub pattern: u64,
    symbolic: SymbolicCholesky<usize>,
    /// Position of each diagonal entry in the value array of the matrix.
    pub diagonal: Vec<usize>,
    /// The lower triangle of P A Pᵀ: its structure, the position in A's values of each of
    /// its entries, the position of its diagonal entries, and its values.
    lower: SymbolicSparseColMat<usize>,
    source: Vec<usize>,
    lower_diagonal: Vec<usize>,
    lower_values: Vec<f64>,
    /// `order[k]`: the unknown eliminated k-th.
    order: Vec<usize>,
    /// Values of the factor L, overwritten by each numeric factorisation.
    factor: Vec<f64>,
    scratch: MemBuffer,
    par: Par,
    /// The fixed probe vector of the singularity test, and its solution.
    probe: Vec<f64>,
    probe_x: Vec<f64>,
    /// A right-hand side in the elimination order, and the solution in the original one.
    permuted: Vec<f64>,
    solution: Vec<f64>,
    /// The single-precision factor of mixed-precision solves (mixed.rs), once asked for.
    mixed: Option<mixed::Mixed>,
    /// Whether `factor` is that of the last matrix [`Cholesky::factor_solve`] was given
    /// and solved (resolve.rs).
    factored: bool,
    /// The columns of L⁻¹ that blocks of the inverse of this factor took (inverse.rs),
    /// emptied at each factorisation.
    inverse: super::inverse::InverseColumns,
}

impl Cholesky {
    /// The symbolic analysis of the lower triangle of `a` under `ordering` (`coords`: the
    /// unknowns' coordinates, for [`Ordering::NestedDissection`]).
    pub fn new(
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        ordering: &Ordering,
        coords: &[[f64; 2]],
    ) -> Result<Self, LinearError> {
        let n = a.nrows();
        let symbolic_error = |e| LinearError::Symbolic(format!("{e:?}"));
        let order = match ordering {
            Ordering::Amd => amd_order(a.symbolic())?,
            Ordering::Custom(order) => {
                inverse_permutation(order, n)?;
                order.clone()
            }
            Ordering::NestedDissection if coords.len() == n => {
                nested_dissection(coords, a.symbolic())?
            }
            Ordering::NestedDissection => amd_order(a.symbolic())?,
        };
        let inverse = inverse_permutation(&order, n)?;
        let (lower, source, upper) = permuted_lower(a, &inverse);
        // Supernodal always: the element blocks of a tissue (a cell couples all its
        // vertices) make dense supernodes, and the simplicial variant that faer's automatic
        // choice picks at a few thousand unknowns measured 2× slower (docs/PERFORMANCE.md).
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(
            upper.as_ref(),
            Side::Upper,
            SymmetricOrdering::Identity,
            params,
        )
        .map_err(symbolic_error)?;
        let par = if symbolic.len_val() >= PARALLEL_MIN_VALUES {
            Par::rayon(0)
        } else {
            Par::Seq
        };
        let scratch = MemBuffer::try_new(StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, SOLVE_PAR),
        ]))
        .map_err(|e| LinearError::Symbolic(format!("scratch memory: {e:?}")))?;
        // Entries of one sign and varying size: not orthogonal to any null vector of a
        // tangent in practice.
        let probe: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * (i as f64 * 0.7).sin()).collect();
        let lower_diagonal = diagonal_positions(SparseColMatRef::new(
            lower.as_ref(),
            &vec![0.0; source.len()],
        ))?;
        Ok(Self {
            pattern,
            diagonal: diagonal_positions(a)?,
            lower_values: vec![0.0; source.len()],
            lower,
            source,
            lower_diagonal,
            order,
            factor: vec![0.0; symbolic.len_val()],
            symbolic,
            scratch,
            par,
            probe_x: probe.clone(),
            probe,
            permuted: vec![0.0; n],
            solution: vec![0.0; n],
            mixed: None,
            factored: false,
            inverse: Default::default(),
        })
    }

    /// Values in the factor L: the fill of the ordering.
    pub fn factor_len(&self) -> usize {
        self.factor.len()
    }

    /// Floating-point operations of one numeric factorisation, Σⱼ |L₊ⱼ|² over the
    /// columns j of L (|L₊ⱼ| the column's values, its diagonal included): the work an
    /// ordering leaves, which the fill alone does not show (a few dense separators cost more
    /// than many short columns of the same total length).
    pub fn factor_flops(&self) -> f64 {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => {
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                (0..s.n_supernodes())
                    .map(|k| {
                        let (cols, below) = (end[k] - begin[k], s.supernode(k).pattern().len());
                        (0..cols)
                            .map(|c| ((cols - c + below) as f64).powi(2))
                            .sum::<f64>()
                    })
                    .sum()
            }
            SymbolicCholeskyRaw::Simplicial(s) => {
                let cp = s.col_ptr();
                cp.windows(2).map(|w| ((w[1] - w[0]) as f64).powi(2)).sum()
            }
        }
    }

    /// Factorises `a + τD` (`a` of the pattern analysed; D as in
    /// [`super::LinearSolve::solve_shifted`], `scale` the largest diagonal entry of `a`)
    /// and solves `(a + τD) x = rhs` in place; false, with `rhs` unchanged, when that matrix
    /// is not numerically positive definite (a pivot is not positive, or the solution is
    /// not finite). A singular matrix can pass the pivots on round-off alone, and `rhs` need
    /// not reach its null space, so the fixed probe vector is solved as well: its growth
    /// beyond the singular bound is reported as `Singular`. Two triangular solves more,
    /// against a factorisation. `mixed`: try a single-precision factor with refinement
    /// first (mixed.rs); where it fails, the double-precision factorisation decides.
    pub fn factor_solve(
        &mut self,
        a: SparseColMatRef<'_, usize, f64>,
        tau: f64,
        scale: f64,
        rhs: &mut [f64],
        mixed: bool,
    ) -> Result<bool, LinearError> {
        self.factored = false;
        self.inverse.clear();
        let values = a.val();
        for (v, &s) in self.lower_values.iter_mut().zip(&self.source) {
            *v = values[s];
        }
        if tau != 0.0 {
            // The shift is scaled by each diagonal entry: a tangent whose stiffness spans
            // decades (a short bar beside soft cells) is not damped everywhere by its
            // stiffest entry.
            for &p in &self.lower_diagonal {
                let d = self.lower_values[p];
                self.lower_values[p] = d + tau * super::shift_weight(d, scale);
            }
        }
        if mixed && self.mixed_solve(rhs)? {
            check_solution(&self.probe_x, &self.probe, scale, "Cholesky")?;
            rhs.copy_from_slice(&self.solution);
            return Ok(true);
        }
        let stack = MemStack::new(&mut self.scratch);
        let result = self.symbolic.factorize_numeric_llt(
            &mut self.factor,
            SparseColMatRef::new(self.lower.as_ref(), &self.lower_values),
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
        let mut solve = |b: &[f64], x: &mut [f64], scratch: &mut MemBuffer| {
            for (p, &i) in self.permuted.iter_mut().zip(&self.order) {
                *p = b[i];
            }
            let col = faer::ColMut::from_slice_mut(&mut self.permuted);
            llt.solve_in_place_with_conj(
                Conj::No,
                col.as_mat_mut(),
                SOLVE_PAR,
                MemStack::new(scratch),
            );
            for (&p, &i) in self.permuted.iter().zip(&self.order) {
                x[i] = p;
            }
        };
        solve(rhs, &mut self.solution, &mut self.scratch);
        if !self.solution.iter().all(|v| v.is_finite()) {
            return Ok(false);
        }
        solve(&self.probe, &mut self.probe_x, &mut self.scratch);
        check_solution(&self.probe_x, &self.probe, scale, "Cholesky")?;
        rhs.copy_from_slice(&self.solution);
        self.factored = true;
        Ok(true)
    }

    /// The factor of the last [`Cholesky::factor_solve`] where it solved in double
    /// precision (its analysis and values), with the elimination order and the
    /// parallelism (resolve.rs).
    pub(super) fn last_factor(&self) -> Option<super::resolve::Factor<'_>> {
        let factor = (
            &self.symbolic,
            self.factor.as_slice(),
            self.order.as_slice(),
            // The re-solves are solves: sequential, so that their bits do not depend on
            // the thread count (as `SOLVE_PAR`'s).
            SOLVE_PAR,
        );
        self.factored.then_some(factor)
    }

    /// [`super::LinearSolve::inverse_block`] of the last factor (inverse.rs): false where
    /// there is none (as [`Cholesky::last_factor`]) or the block costs more than a
    /// factorisation.
    pub(super) fn inverse_block(
        &mut self,
        unknowns: &[usize],
        out: &mut [f64],
    ) -> Result<bool, LinearError> {
        if !self.factored {
            return Ok(false);
        }
        let flops = self.factor_flops();
        let factor = (
            &self.symbolic,
            self.factor.as_slice(),
            self.order.as_slice(),
            SOLVE_PAR,
        );
        super::inverse::inverse_block(factor, flops, &mut self.inverse, unknowns, out)
    }
}

/// faer's approximate minimum degree order of `pattern` (both triangles), with the
/// defaults its symbolic Cholesky analysis uses, so the same permutation: computed alone,
/// without the analysis of the whole factor that an AMD-ordered symbolic Cholesky would do
/// only to be discarded (it took half of this analysis on the tyssue sheets).
/// Also the order of a nested dissection's leaves (dissection.rs).
pub(super) fn amd_order(
    pattern: SymbolicSparseColMatRef<'_, usize>,
) -> Result<Vec<usize>, LinearError> {
    let n = pattern.nrows();
    let mut scratch = MemBuffer::try_new(amd::order_maybe_unsorted_scratch::<usize>(
        n,
        pattern.compute_nnz(),
    ))
    .map_err(|e| LinearError::Symbolic(format!("AMD scratch memory: {e:?}")))?;
    let (mut order, mut inverse) = (vec![0usize; n], vec![0usize; n]);
    amd::order_maybe_unsorted(
        &mut order,
        &mut inverse,
        pattern,
        CholeskySymbolicParams::default().amd_params,
        MemStack::new(&mut scratch),
    )
    .map_err(|e| LinearError::Symbolic(format!("{e:?}")))?;
    Ok(order)
}

/// The lower triangle of P A Pᵀ, P the permutation with `inverse[i]` the new index of
/// unknown i, built from A's lower triangle as faer's `permute_self_adjoint_to_unsorted`
/// does (rows sorted within a column); for each of its entries the position of the value
/// in A's value array; and the structure of its upper triangle, which is what faer's
/// symbolic analysis reads under the identity ordering.
fn permuted_lower(
    a: SparseColMatRef<'_, usize, f64>,
    inverse: &[usize],
) -> (
    SymbolicSparseColMat<usize>,
    Vec<usize>,
    SymbolicSparseColMat<usize>,
) {
    let n = a.ncols();
    let (cp, ri) = (a.col_ptr(), a.row_idx());
    let mut lower: Vec<(usize, usize, usize)> = Vec::new();
    for j in 0..n {
        for (k, &i) in ri.iter().enumerate().take(cp[j + 1]).skip(cp[j]) {
            if i >= j {
                let (pi, pj) = (inverse[i], inverse[j]);
                lower.push((pi.min(pj), pi.max(pj), k));
            }
        }
    }
    let mut upper: Vec<(usize, usize, usize)> = lower.iter().map(|&(c, r, k)| (r, c, k)).collect();
    let (lower, source) = column_major(n, &mut lower);
    (lower, source, column_major(n, &mut upper).0)
}

/// The CSC structure of `(column, row, source)` entries, sorted column-major with rows
/// ascending, and their sources in that order.
fn column_major(
    n: usize,
    entries: &mut [(usize, usize, usize)],
) -> (SymbolicSparseColMat<usize>, Vec<usize>) {
    entries.sort_unstable();
    let mut col_ptr = vec![0usize; n + 1];
    for &(c, _, _) in entries.iter() {
        col_ptr[c + 1] += 1;
    }
    for c in 0..n {
        col_ptr[c + 1] += col_ptr[c];
    }
    let row_idx = entries.iter().map(|e| e.1).collect();
    let source = entries.iter().map(|e| e.2).collect();
    (
        SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx),
        source,
    )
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
