//! The local points' weights of every block in one arena, in block order, so that a pass
//! reads them as one stream instead of one heap block per element's stencil.

use super::{AssemblyError, Block, ElementSet};
use crate::elements::Vector2;

/// Every block's local points, each a list of (global node, weight) terms: block b's
/// points are `point_start[block_start[b]..=block_start[b + 1]]`'s ranges of `nodes` and
/// `weights`.
#[derive(Clone, Debug, Default)]
pub(super) struct Gathers {
    block_start: Vec<u32>,
    point_start: Vec<u32>,
    nodes: Vec<u32>,
    weights: Vec<f64>,
}

/// `n` as a `u32`, or an error naming `what` if it does not fit.
fn narrow(what: &'static str, n: usize) -> Result<u32, AssemblyError> {
    u32::try_from(n).map_err(|_| AssemblyError::TooLarge {
        what,
        found: n,
        max: u32::MAX as usize,
    })
}

impl Gathers {
    /// The weights of `blocks`' stencils in `sets`, with their global nodes.
    pub(super) fn new(sets: &[&dyn ElementSet], blocks: &[Block]) -> Result<Self, AssemblyError> {
        let mut g = Self {
            block_start: Vec::with_capacity(blocks.len() + 1),
            point_start: vec![0],
            ..Self::default()
        };
        g.block_start.push(0);
        for b in blocks {
            let stencil = sets[b.group].stencil(b.index);
            let nodes = stencil.nodes();
            for row in stencil.rows() {
                for &(a, w) in row {
                    g.nodes.push(narrow("a stencil's node", nodes[a])?);
                    g.weights.push(w);
                }
                g.point_start
                    .push(narrow("the number of stencil weights", g.nodes.len())?);
            }
            let points = g.point_start.len() - 1;
            g.block_start
                .push(narrow("the number of local points", points)?);
        }
        Ok(g)
    }

    /// Block `b`'s local points at positions `x` into `out` (overwritten): each the sum
    /// from zero of its terms x_node · w in order, as [`crate::elements::Stencil::gather`]
    /// forms it, so the same bits.
    ///
    /// # Panics
    /// If a node is past the end of `x` (the assembler checks the lengths first).
    pub(super) fn gather(&self, b: usize, x: &[Vector2<f64>], out: &mut Vec<Vector2<f64>>) {
        out.clear();
        let (p0, p1) = (
            self.block_start[b] as usize,
            self.block_start[b + 1] as usize,
        );
        for r in self.point_start[p0..=p1].windows(2) {
            let (t0, t1) = (r[0] as usize, r[1] as usize);
            let mut p = Vector2::zeros();
            for (&n, &w) in self.nodes[t0..t1].iter().zip(&self.weights[t0..t1]) {
                p += x[n as usize] * w;
            }
            out.push(p);
        }
    }

    /// The first block whose stencil in `sets` has other weights than the arena holds,
    /// none if all match. `sets` must have the blocks' topology (the same point counts
    /// and nodes), as [`super::topology::same_topology`] checks first.
    pub(super) fn changed<'a>(
        &self,
        sets: &[&dyn ElementSet],
        blocks: &'a [Block],
    ) -> Option<&'a Block> {
        let mut p = 0;
        blocks.iter().find(|b| {
            let stencil = sets[b.group].stencil(b.index);
            let nodes = stencil.nodes();
            !stencil.rows().all(|row| {
                let (t0, t1) = (
                    self.point_start[p] as usize,
                    self.point_start[p + 1] as usize,
                );
                p += 1;
                t1 - t0 == row.len()
                    && row
                        .iter()
                        .zip(&self.nodes[t0..t1])
                        .zip(&self.weights[t0..t1])
                        .all(|((&(a, w), &n), &v)| {
                            nodes[a] == n as usize && w.to_bits() == v.to_bits()
                        })
            })
        })
    }
}
