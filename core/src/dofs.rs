//! The unknowns: two displacement components per DOF node (cell centres x^i and boundary
//! vertices y_b alike), less those held fixed.

use crate::elements::Vector2;
use sprs::{CsMat, TriMat};

const FIXED: u32 = u32::MAX;
/// The most nodes a map can number: two equations per node stay below the `FIXED` mark.
pub const MAX_NODES: usize = (u32::MAX / 2) as usize;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DofError {
    #[error("{found} fixed flags given for {n_nodes} nodes: expected one per component, {}", 2 * n_nodes)]
    FlagCount { n_nodes: usize, found: usize },
    #[error("node {node} is fixed, the map has {n_nodes} nodes")]
    NodeOutOfRange { node: usize, n_nodes: usize },
    #[error(
        "{n_nodes} nodes: equation numbers are 32-bit, at most {} nodes",
        MAX_NODES
    )]
    TooManyNodes { n_nodes: usize },
}

/// Numbering of the free degrees of freedom. Node `n` owns components `2n` (x) and
/// `2n + 1` (y); a fixed component keeps the value it has in the position array.
///
/// Rebuild it (with [`DofMap::new`]) whenever the set of nodes changes: the numbering is
/// dense and follows node order, so that a renumbering after a topology change is just a
/// new map.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DofMap {
    equation: Vec<u32>,
    n_free: usize,
}

impl DofMap {
    /// `fixed[2n + c]` says whether component `c` of node `n` is held fixed; a flag count
    /// other than two per node is an error naming both counts.
    pub fn new(n_nodes: usize, fixed: &[bool]) -> Result<Self, DofError> {
        if n_nodes > MAX_NODES {
            return Err(DofError::TooManyNodes { n_nodes });
        }
        if fixed.len() != 2 * n_nodes {
            return Err(DofError::FlagCount {
                n_nodes,
                found: fixed.len(),
            });
        }
        let mut n_free = 0;
        let equation = fixed
            .iter()
            .map(|&f| {
                if f {
                    FIXED
                } else {
                    n_free += 1;
                    (n_free - 1) as u32
                }
            })
            .collect();
        Ok(Self { equation, n_free })
    }

    /// Every component free. (Past [`MAX_NODES`] nodes, where [`DofMap::new`] refuses, the
    /// map alone would take 16 GiB: that allocation fails first.)
    pub fn all_free(n_nodes: usize) -> Self {
        Self {
            equation: (0..2 * n_nodes).map(|k| k as u32).collect(),
            n_free: 2 * n_nodes,
        }
    }

    /// Whole nodes fixed (both components); a node past `n_nodes` is an error naming it.
    pub fn with_fixed_nodes(n_nodes: usize, nodes: &[usize]) -> Result<Self, DofError> {
        if n_nodes > MAX_NODES {
            return Err(DofError::TooManyNodes { n_nodes });
        }
        let mut fixed = vec![false; 2 * n_nodes];
        for &node in nodes {
            if node >= n_nodes {
                return Err(DofError::NodeOutOfRange { node, n_nodes });
            }
            fixed[2 * node] = true;
            fixed[2 * node + 1] = true;
        }
        Self::new(n_nodes, &fixed)
    }

    pub fn n_nodes(&self) -> usize {
        self.equation.len() / 2
    }

    /// Number of unknowns.
    pub fn n_free(&self) -> usize {
        self.n_free
    }

    /// Equation number of component `c` of node `n`, or `None` if fixed.
    #[inline]
    pub fn equation(&self, node: usize, c: usize) -> Option<usize> {
        let e = self.equation[2 * node + c];
        (e != FIXED).then_some(e as usize)
    }

    /// The unknown vector u read from node positions.
    pub fn gather(&self, x: &[Vector2<f64>]) -> Vec<f64> {
        let mut u = vec![0.0; self.n_free];
        for (k, &e) in self.equation.iter().enumerate() {
            if e != FIXED {
                u[e as usize] = x[k / 2][k % 2];
            }
        }
        u
    }

    /// Writes the unknowns into node positions, leaving fixed components alone.
    pub fn scatter(&self, u: &[f64], x: &mut [Vector2<f64>]) {
        for (k, &e) in self.equation.iter().enumerate() {
            if e != FIXED {
                x[k / 2][k % 2] = u[e as usize];
            }
        }
    }

    /// The selection operator P with u = P vec(x), for codes that embed the solver and
    /// work with full vectors.
    pub fn selection(&self) -> CsMat<f64> {
        let mut t = TriMat::new((self.n_free, self.equation.len()));
        for (k, &e) in self.equation.iter().enumerate() {
            if e != FIXED {
                t.add_triplet(e as usize, k, 1.0);
            }
        }
        t.to_csr()
    }
}
