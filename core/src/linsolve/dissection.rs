//! A fill-reducing ordering from the geometry of a mesh: nested dissection by coordinate
//! bisection (George 1973). The unknowns are split at the median of their coordinate
//! along the longer side of their bounding box; the unknowns of the first half coupled
//! to the second half form the separator, eliminated last; each remaining half is
//! ordered the same way. On a planar mesh the separators have O(√n) unknowns, so the
//! factor has O(n log n) values against the larger fill of a minimum-degree ordering at
//! 10⁴–10⁵ cells (docs/PERFORMANCE.md). Fed to [`super::Ordering::Custom`].

use super::LinearError;
use faer::sparse::SymbolicSparseColMatRef;

/// Parts of at most this many unknowns are not split further: their own order is kept
/// (the unknowns of one node are adjacent in a tissue's numbering).
const LEAF: usize = 8;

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
        order: Vec::with_capacity(n),
    };
    dissection.order_part((0..n).collect());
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
    order: Vec<usize>,
}

impl Dissection<'_> {
    /// Appends the order of `part`: its two halves, then its separator.
    fn order_part(&mut self, mut part: Vec<usize>) {
        if part.len() <= LEAF {
            part.sort_unstable();
            self.order.extend(part);
            return;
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
        self.order_part(first);
        self.order_part(second);
        let mut separator = separator;
        separator.sort_unstable();
        self.order.extend(separator);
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
