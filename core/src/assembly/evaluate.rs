//! One assembly pass's per-block work: each element's evaluation, its gradient and the
//! Hessian entries of its free components, and the serial pass that adds them to the
//! tangent as they come.

use super::{Assembler, AssemblyError, Block, ElementSet, Scratch};
use crate::elements::Vector2;

/// `buf` cut into consecutive slices, one per block, of `len(free components)` each.
pub(super) fn split_by_block<'a>(
    blocks: &[Block],
    buf: &'a mut [f64],
    len: impl Fn(usize) -> usize,
) -> Vec<&'a mut [f64]> {
    let mut rest = buf;
    let mut out = Vec::with_capacity(blocks.len());
    for b in blocks {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(len(b.free.len()));
        out.push(head);
        rest = tail;
    }
    out
}

/// The residual: every block's gradient entries added at their equations, in block order.
pub(super) fn sum_residual(blocks: &[Block], grads: &[f64], residual: &mut [f64]) {
    residual.fill(0.0);
    let mut k = 0;
    for b in blocks {
        for &(_, eq) in &b.free {
            residual[eq] += grads[k];
            k += 1;
        }
    }
}

impl Assembler {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn eval_block(
        sets: &[&dyn ElementSet],
        b: &Block,
        x: &[Vector2<f64>],
        dt: f64,
        s: &mut Scratch,
        values: Option<&mut [f64]>,
        convex: bool,
        grad: &mut [f64],
    ) -> Result<f64, AssemblyError> {
        let set = sets[b.group];
        let (stencil, element) = (set.stencil(b.index), set.element(b.index));
        stencil.gather(x, &mut s.points);
        // A residual alone takes the element's gradient-only path, which skips the
        // Hessian (its n² zeroing and fill) and gives the same gradient bit for bit.
        let evaluated = if values.is_some() {
            s.local.reset(element.n_points());
            if convex {
                element.convex_evaluate(&s.points, dt, &mut s.local)
            } else {
                element.evaluate(&s.points, dt, &mut s.local)
            }
        } else {
            s.local.reset_gradient(element.n_points());
            element.gradient(&s.points, dt, &mut s.local)
        };
        evaluated.map_err(|source| AssemblyError::Element {
            group: b.group,
            index: b.index,
            source,
        })?;
        stencil.scatter_gradient(&s.local, &mut s.grad);
        if let Some(vals) = values {
            let free = b.free.iter().map(|&(l, _)| l);
            stencil.free_hessian(&s.local, free, &mut s.work, vals);
        }
        for (slot, &(l, _)) in grad.iter_mut().zip(&b.free) {
            *slot = s.grad[l];
        }
        Ok(s.local.energy)
    }

    /// The blocks' evaluations one after the other, each block's tangent entries (where
    /// `chunks` has them) added into `out` at their `slots` as soon as they are computed.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn eval_serial(
        sets: &[&dyn ElementSet],
        blocks: &[Block],
        x: &[Vector2<f64>],
        dt: f64,
        s: &mut Scratch,
        chunks: Vec<Option<&mut [f64]>>,
        gchunks: Vec<&mut [f64]>,
        convex: bool,
        mut slots: &[usize],
        out: &mut [f64],
    ) -> Result<Vec<f64>, AssemblyError> {
        blocks
            .iter()
            .zip(chunks)
            .zip(gchunks)
            .map(|((b, mut v), g)| {
                let e = Self::eval_block(sets, b, x, dt, s, v.as_deref_mut(), convex, g)?;
                if let Some(v) = v {
                    let (head, tail) = slots.split_at(v.len());
                    for (&slot, &v) in head.iter().zip(v.iter()) {
                        out[slot] += v;
                    }
                    slots = tail;
                }
                Ok(e)
            })
            .collect()
    }
}
