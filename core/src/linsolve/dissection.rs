//! A fill-reducing ordering from the geometry of a mesh: nested dissection by coordinate
//! bisection (George 1973). The unknowns are split at the median of their coordinate
//! along the longer side of their bounding box; the unknowns of the first half coupled
//! to the second half form the separator, eliminated last; each remaining half is
//! ordered the same way, down to parts of at most [`LEAF`] unknowns, which are ordered by
//! minimum degree (faer's AMD of the part's own pattern), as METIS-style orderings do: a
//! split of a small part saves less fill than its separator costs. On a planar mesh the
//! separators have O(√n) unknowns, so the factor has O(n log n) values. Fed to
//! [`super::Ordering::Custom`]; measured against AMD in docs/PERFORMANCE.md.

use super::cholesky::amd_order;
use super::LinearError;
use crate::dofs::DofMap;
use crate::elements::Vector2;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};

/// Parts of at most this many unknowns are not split further but ordered by minimum
/// degree. Factor values on a hexagonal lattice of 50 176 nodes coupled to their second
/// neighbours (2 unknowns each, as the hybrid model's tangent), leaves of 8 / 64 / 256 /
/// 1024: 28.31 / 28.33 / 28.62 / 29.44 ·10⁶, AMD 29.97 ·10⁶ (docs/PERFORMANCE.md,
/// session 10): the separators, not the leaves, make the fill; 64 keeps the recursion
/// short at no cost in fill.
const LEAF: usize = 64;

/// The position of each free unknown's node, indexed by equation: the coordinates of
/// [`nested_dissection`] and of [`super::LinearSolver::coordinates`] for a tangent over
/// `dofs` at node positions `x`.
pub fn unknown_coordinates(dofs: &DofMap, x: &[Vector2<f64>]) -> Vec<[f64; 2]> {
    let mut coords = vec![[0.0; 2]; dofs.n_free()];
    for (node, p) in x.iter().enumerate().take(dofs.n_nodes()) {
        for comp in 0..2 {
            if let Some(e) = dofs.equation(node, comp) {
                coords[e] = [p.x, p.y];
            }
        }
    }
    coords
}

/// `order[k]` = the unknown eliminated k-th, for a matrix with pattern `pattern` (both
/// triangles) whose unknown i sits at `coords[i]`. An error where the counts disagree or a
/// coordinate is not finite.
pub fn nested_dissection(
    coords: &[[f64; 2]],
    pattern: SymbolicSparseColMatRef<'_, usize>,
) -> Result<Vec<usize>, LinearError> {
    let n = pattern.ncols();
    if coords.len() != n || pattern.nrows() != n {
        return Err(LinearError::Symbolic(format!(
            "nested dissection: {} coordinates for a {}×{n} pattern",
            coords.len(),
            pattern.nrows()
        )));
    }
    if let Some(i) = coords.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
        return Err(LinearError::Symbolic(format!(
            "nested dissection: coordinate of unknown {i} is not finite: {:?}",
            coords[i]
        )));
    }
    let mut dissection = Dissection {
        coords,
        pattern,
        side: vec![Side::Outside; n],
        local: vec![usize::MAX; n],
        order: Vec::with_capacity(n),
    };
    dissection.order_part((0..n).collect())?;
    Ok(dissection.order)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Outside,
    First,
    Second,
}

struct Dissection<'a> {
    coords: &'a [[f64; 2]],
    pattern: SymbolicSparseColMatRef<'a, usize>,
    /// Where each unknown of the part being split lies; `Outside` for every other one.
    side: Vec<Side>,
    /// Index of each unknown within the leaf being ordered; `usize::MAX` elsewhere.
    local: Vec<usize>,
    order: Vec<usize>,
}

impl Dissection<'_> {
    /// Appends the order of `part`: its two halves, then its separator.
    fn order_part(&mut self, mut part: Vec<usize>) -> Result<(), LinearError> {
        if part.len() <= LEAF {
            part.sort_unstable();
            return self.order_leaf(&part);
        }
        let axis = self.longer_axis(&part);
        let mid = part.len() / 2;
        let c = self.coords;
        // Ties broken by index, so that the order does not depend on the selection's
        // internal choices.
        part.select_nth_unstable_by(mid, |&a, &b| {
            c[a][axis].total_cmp(&c[b][axis]).then(a.cmp(&b))
        });
        let second = part.split_off(mid);
        for &i in &part {
            self.side[i] = Side::First;
        }
        for &i in &second {
            self.side[i] = Side::Second;
        }
        let (first, separator): (Vec<usize>, Vec<usize>) =
            part.into_iter().partition(|&i| !self.touches_second(i));
        for &i in first.iter().chain(&second).chain(&separator) {
            self.side[i] = Side::Outside;
        }
        self.order_part(first)?;
        self.order_part(second)?;
        let mut separator = separator;
        separator.sort_unstable();
        self.order.extend(separator);
        Ok(())
    }

    /// Appends the minimum-degree order of `leaf` (sorted) on the pattern it induces: its
    /// couplings to unknowns outside it (separators, eliminated later) are left out.
    fn order_leaf(&mut self, leaf: &[usize]) -> Result<(), LinearError> {
        for (k, &i) in leaf.iter().enumerate() {
            self.local[i] = k;
        }
        let mut col_ptr = Vec::with_capacity(leaf.len() + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for &i in leaf {
            row_idx.extend(
                self.pattern
                    .row_idx_of_col(i)
                    .map(|j| self.local[j])
                    .filter(|&j| j != usize::MAX),
            );
            col_ptr.push(row_idx.len());
        }
        for &i in leaf {
            self.local[i] = usize::MAX;
        }
        let m = leaf.len();
        let induced = SymbolicSparseColMat::new_unsorted_checked(m, m, col_ptr, None, row_idx);
        let order = amd_order(induced.as_ref())?;
        self.order.extend(order.iter().map(|&k| leaf[k]));
        Ok(())
    }

    /// Whether unknown i is coupled to an unknown of the second half.
    fn touches_second(&self, i: usize) -> bool {
        self.pattern
            .row_idx_of_col(i)
            .any(|j| self.side[j] == Side::Second)
    }

    /// 0 or 1: the axis along which the bounding box of `part` is longer.
    fn longer_axis(&self, part: &[usize]) -> usize {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for &i in part {
            for a in 0..2 {
                lo[a] = lo[a].min(self.coords[i][a]);
                hi[a] = hi[a].max(self.coords[i][a]);
            }
        }
        usize::from(hi[1] - lo[1] > hi[0] - lo[0])
    }
}
