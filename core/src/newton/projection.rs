//! The exact per-element projection of a Hessian onto the positive semidefinite matrices
//! ([`NewtonOptions::project_hessians`](super::NewtonOptions::project_hessians)): each
//! element's Hessian over its free components H = U Λ Uᵀ is replaced by
//! H₊ = U max(Λ, 0) Uᵀ = H − Σ_{λ<0} λ u uᵀ, the semidefinite matrix nearest to H in the
//! Frobenius norm, before the entries are summed into the tangent. A sum of semidefinite
//! blocks is semidefinite, so the assembled matrix is too, whatever the elements are: the
//! projection knows no element, only its small dense Hessian (docs/MODEL.md §10).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self_adjoint_evd, self_adjoint_evd_scratch, ComputeEigenvectors};
use faer::{Mat, Par};
use rayon::prelude::*;

/// Eigenvalues within this many units of round-off of the largest magnitude count as zero:
/// an element whose Hessian is semidefinite (a convex element; every translation-invariant
/// element has a null space) keeps its entries bit for bit instead of their round-off.
const ROUND_OFF_UNITS: f64 = 64.0;

/// Replaces the symmetric `f` × `f` row-major matrix `h` (both triangles stored) by its
/// positive semidefinite part H₊ = H − Σ_{λ<0} λ u uᵀ over H's eigenpairs (λ, u), and
/// returns how many eigenvalues were negative (0: `h` unchanged). Eigenvalues above
/// −64 ε max|λ| are taken as zero (round-off of a semidefinite H). A matrix whose
/// decomposition fails (an entry not finite) is left as it is: its factorisation then
/// fails as the exact tangent's would.
pub fn project_to_semidefinite(h: &mut [f64], f: usize) -> usize {
    assert_eq!(
        h.len(),
        f * f,
        "project_to_semidefinite: {} values for {f} × {f}",
        h.len()
    );
    if f == 0 || semidefinite(h, f) {
        return 0;
    }
    let a = Mat::from_fn(f, f, |i, j| h[i * f + j]);
    let mut s = Mat::<f64>::zeros(f, 1);
    let mut u = Mat::<f64>::zeros(f, f);
    let req =
        self_adjoint_evd_scratch::<f64>(f, ComputeEigenvectors::Yes, Par::Seq, Default::default());
    let Ok(mut buffer) = MemBuffer::try_new(req) else {
        return 0;
    };
    let decomposed = self_adjoint_evd(
        a.as_ref(),
        s.as_mut().col_mut(0).as_diagonal_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    );
    if decomposed.is_err() {
        return 0;
    }
    let largest = (0..f).fold(0.0f64, |m, k| m.max(s[(k, 0)].abs()));
    let zero = -ROUND_OFF_UNITS * f64::EPSILON * largest;
    let mut negative = 0;
    for k in (0..f).filter(|&k| s[(k, 0)] < zero) {
        negative += 1;
        let lambda = s[(k, 0)];
        for i in 0..f {
            for j in i..f {
                // One product for both triangles, so H₊ is as symmetric as H.
                let d = lambda * u[(i, k)] * u[(j, k)];
                h[i * f + j] -= d;
                if j != i {
                    h[j * f + i] -= d;
                }
            }
        }
    }
    negative
}

/// Whether `h` is semidefinite to round-off, by a Cholesky factorisation with diagonal
/// pivoting (a few hundred operations, against the eigen-decomposition's thousands):
/// true where it runs to the end, or to a remainder whose every entry is within
/// [`ROUND_OFF_UNITS`] units of round-off of the largest diagonal entry (a null space:
/// every translation-invariant element has one); false at a negative pivot or a
/// remainder with a larger entry. A convex element (a line tension, a perimeter term)
/// is so kept without its decomposition.
fn semidefinite(h: &[f64], f: usize) -> bool {
    let mut a = h.to_vec();
    let scale = (0..f).fold(0.0f64, |m, i| m.max(a[i * f + i].abs()));
    let tol = ROUND_OFF_UNITS * f64::EPSILON * scale * f as f64;
    let mut order: Vec<usize> = (0..f).collect();
    for k in 0..f {
        // The largest remaining diagonal entry as the pivot.
        let p = (k..f)
            .max_by(|&i, &j| a[order[i] * f + order[i]].total_cmp(&a[order[j] * f + order[j]]))
            .expect("k < f");
        order.swap(k, p);
        let pk = order[k];
        let d = a[pk * f + pk];
        if d <= tol {
            // The remainder must be zero to round-off.
            let rest = &order[k..];
            return rest
                .iter()
                .all(|&i| rest.iter().all(|&j| a[i * f + j].abs() <= tol));
        }
        for &i in &order[k + 1..] {
            let l = a[i * f + pk] / d;
            for &j in &order[k + 1..] {
                a[i * f + j] -= l * a[pk * f + j];
            }
        }
    }
    true
}

/// [`project_to_semidefinite`] on each of the consecutive blocks of `values`, block b of
/// `sizes[b]`² entries, on every thread where `parallel` (each block alone, so the result
/// does not depend on the number of threads).
pub(crate) fn project_blocks(sizes: &[usize], values: &mut [f64], parallel: bool) {
    let mut rest = values;
    let mut blocks = Vec::with_capacity(sizes.len());
    for &f in sizes {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(f * f);
        blocks.push((f, head));
        rest = tail;
    }
    if parallel {
        blocks.into_par_iter().for_each(|(f, h)| {
            project_to_semidefinite(h, f);
        });
    } else {
        for (f, h) in blocks {
            project_to_semidefinite(h, f);
        }
    }
}
