//! One assembly pass's per-block work: each element's evaluation, its gradient and the
//! Hessian entries of its free components, and the serial pass that adds them to the
//! tangent as they come.

use super::pattern::ByValue;
use super::{Assembler, AssemblyError, Block, ElementSet, Hessian, Scratch};
use crate::elements::Vector2;
use rayon::prelude::*;

/// `buf` cut into consecutive slices, one per block, of `len(free components)` each.
fn split_by_block<'a>(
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
    /// Block `b`'s evaluation at the local points already in `s.points`.
    pub(super) fn eval_block(
        sets: &[&dyn ElementSet],
        b: &Block,
        dt: f64,
        s: &mut Scratch,
        values: Option<&mut [f64]>,
        convex: bool,
        grad: &mut [f64],
    ) -> Result<f64, AssemblyError> {
        let set = sets[b.group];
        let (stencil, element) = (set.stencil(b.index), set.element(b.index));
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

    /// The blocks' evaluations one after the other into the assembler's buffers, each
    /// block's tangent entries (with a `hessian`) added into the matrix at their slots as
    /// soon as they are computed. Allocates nothing once the buffers have their sizes.
    pub(super) fn eval_serial(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        hessian: Hessian,
    ) -> Result<(), AssemblyError> {
        let Self {
            blocks,
            gathers,
            slots,
            values,
            convex_values,
            grads,
            energies,
            scratch,
            matrix,
            ..
        } = self;
        let convex = hessian == Hessian::Convex;
        let mut entries = entries_of(hessian, values, convex_values);
        let out = matrix.val_mut();
        if entries.is_some() {
            out.fill(0.0);
        }
        energies.clear();
        let (mut kv, mut kg) = (0, 0);
        for (k, b) in blocks.iter().enumerate() {
            let f = b.free.len();
            let v = entries.as_deref_mut().map(|v| &mut v[kv..kv + f * f]);
            let g = &mut grads[kg..kg + f];
            gathers.gather(k, x, &mut scratch.points);
            energies.push(Self::eval_block(sets, b, dt, scratch, v, convex, g)?);
            if let Some(v) = entries.as_deref() {
                for (&slot, &v) in slots[kv..kv + f * f].iter().zip(&v[kv..kv + f * f]) {
                    out[slot as usize] += v;
                }
            }
            kv += f * f;
            kg += f;
        }
        Ok(())
    }

    /// The blocks' evaluations on every thread, then the tangent's values (with a
    /// `hessian`) each summed from its entries in entry order: the serial pass's sums term
    /// for term, so the same bits on any number of threads.
    pub(super) fn eval_parallel(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        hessian: Hessian,
    ) -> Result<(), AssemblyError> {
        if hessian != Hessian::None && self.by_value.is_none() {
            self.by_value = ByValue::new(&self.slots, self.matrix.val().len());
        }
        let convex = hessian == Hessian::Convex;
        let (blocks, gathers) = (&self.blocks, &self.gathers);
        let chunks: Vec<Option<&mut [f64]>> =
            match entries_of(hessian, &mut self.values, &mut self.convex_values) {
                Some(v) => split_by_block(blocks, v, |f| f * f)
                    .into_iter()
                    .map(Some)
                    .collect(),
                None => (0..blocks.len()).map(|_| None).collect(),
            };
        // Element gradients land in disjoint slices of one buffer and are summed into the
        // residual serially, so the result does not depend on the number of threads.
        let gchunks = split_by_block(blocks, &mut self.grads, |f| f);
        self.energies = blocks
            .par_iter()
            .enumerate()
            .zip(chunks.into_par_iter())
            .zip(gchunks.into_par_iter())
            .map_init(Scratch::default, |s, (((k, b), v), g)| {
                gathers.gather(k, x, &mut s.points);
                Self::eval_block(sets, b, dt, s, v, convex, g)
            })
            .collect::<Result<_, _>>()?;
        if let Some(entries) = entries_of(hessian, &mut self.values, &mut self.convex_values) {
            let out = self.matrix.val_mut();
            match &self.by_value {
                Some(by_value) => sum_by_value(by_value, entries, out),
                None => {
                    out.fill(0.0);
                    for (&slot, &v) in self.slots.iter().zip(entries.iter()) {
                        out[slot as usize] += v;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The element-entry buffer a pass of `hessian` fills, none for a residual: the exact
/// tangent's, or the convexified one's, kept apart so that the element models of
/// [`Assembler::model_errors`] stay the exact ones.
fn entries_of<'a>(
    hessian: Hessian,
    values: &'a mut [f64],
    convex_values: &'a mut Vec<f64>,
) -> Option<&'a mut [f64]> {
    match hessian {
        Hessian::None => None,
        Hessian::Exact => Some(values),
        Hessian::Convex | Hessian::Projected => {
            convex_values.resize(values.len(), 0.0);
            Some(convex_values)
        }
    }
}

/// Each tangent value the sum, from zero, of its element entries in entry order: the
/// serial sum into slots term for term (so the same bits), over chunks of values on
/// every thread.
fn sum_by_value(by_value: &ByValue, values: &[f64], out: &mut [f64]) {
    const CHUNK: usize = 4096;
    let (start, entries) = (&by_value.start, &by_value.entries);
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (k, o) in chunk.iter_mut().enumerate() {
                let p = c * CHUNK + k;
                let mut sum = 0.0;
                for &e in &entries[start[p] as usize..start[p + 1] as usize] {
                    sum += values[e as usize];
                }
                *o = sum;
            }
        });
}
