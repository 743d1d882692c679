//! Global energy, residual and sparse tangent from groups of elements.
//!
//! The sparsity pattern and the order in which element values land in it are computed
//! once per topology ([`Assembler::new`]); every later assembly only refills values, and
//! the pattern identifier lets the linear solver keep its symbolic factorisation.

use crate::dofs::DofMap;
use crate::elements::{Element, ElementError, LocalEval, Stencil, Vector2};
use faer::sparse::SparseColMat;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

/// Below this many elements the thread hand-off costs more than it saves.
const PARALLEL_THRESHOLD: usize = 4096;

mod evaluate;
mod gathers;
use gathers::Gathers;
mod models;
mod pattern;
use evaluate::sum_residual;
mod topology;
use topology::{fingerprint, same_topology, topology};

static NEXT_PATTERN: AtomicU64 = AtomicU64::new(1);

#[derive(Debug, Error, Clone, PartialEq)]
pub enum AssemblyError {
    #[error("element {index} of group {group}: {source}")]
    Element {
        group: usize,
        index: usize,
        source: ElementError,
    },
    #[error("group {group} has {found} elements, the pattern was built for {expected}")]
    Shape {
        group: usize,
        expected: usize,
        found: usize,
    },
    #[error(
        "element {index} of group {group} touches node {node}, the DOF map has {n_nodes} nodes"
    )]
    NodeOutOfRange {
        group: usize,
        index: usize,
        node: usize,
        n_nodes: usize,
    },
    #[error("element {index} of group {group} has {element} points, its stencil {stencil}")]
    PointCount {
        group: usize,
        index: usize,
        element: usize,
        stencil: usize,
    },
    #[error("{what} has length {found}, expected {expected}")]
    Length {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("the element sets' topology changed since the assembler was built (fingerprint {found:#x}, built for {expected:#x}): build a new assembler")]
    StaleTopology { expected: u64, found: u64 },
    #[error("the stencil of element {index} of group {group} has other weights than the assembler was built for: build a new assembler")]
    ChangedWeights { group: usize, index: usize },
    #[error("{what} is {found}, more than the assembler's {max}")]
    TooLarge {
        what: &'static str,
        found: usize,
        max: usize,
    },
}

/// A set of elements that the assembler visits. Implemented by [`Group`]; implement it
/// yourself to store elements differently.
pub trait ElementSet: Sync {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn stencil(&self, i: usize) -> &Stencil;
    fn element(&self, i: usize) -> &dyn Element;
}

/// Elements of one type with their stencils: the usual way to hold a model's terms.
#[derive(Clone, Debug, Default)]
pub struct Group<E> {
    pub elements: Vec<E>,
    pub stencils: Vec<Stencil>,
}

impl<E: Element> Group<E> {
    pub fn new() -> Self {
        Self {
            elements: Vec::new(),
            stencils: Vec::new(),
        }
    }

    /// Adds an element with its stencil; a point-count mismatch between the two is
    /// reported by [`Assembler::new`].
    pub fn push(&mut self, element: E, stencil: Stencil) {
        self.elements.push(element);
        self.stencils.push(stencil);
    }

    /// Commits every element's state at positions `x` after a converged step.
    pub fn commit(&mut self, x: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        let mut pts = Vec::new();
        for (e, s) in self.elements.iter_mut().zip(&self.stencils) {
            s.gather(x, &mut pts);
            e.commit(&pts, dt)?;
        }
        Ok(())
    }

    /// Local points of element `i` at positions `x`.
    pub fn points(&self, i: usize, x: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        let mut pts = Vec::new();
        self.stencils[i].gather(x, &mut pts);
        pts
    }
}

impl<E: Element> ElementSet for Group<E> {
    fn len(&self) -> usize {
        self.elements.len()
    }
    fn stencil(&self, i: usize) -> &Stencil {
        &self.stencils[i]
    }
    fn element(&self, i: usize) -> &dyn Element {
        &self.elements[i]
    }
}

/// An error unless element `i` of `set` matches its stencil and stays inside the DOF map.
fn check_element(
    g: usize,
    i: usize,
    set: &dyn ElementSet,
    n_nodes: usize,
) -> Result<(), AssemblyError> {
    let stencil = set.stencil(i);
    let element = set.element(i).n_points();
    if element != stencil.n_points() {
        return Err(AssemblyError::PointCount {
            group: g,
            index: i,
            element,
            stencil: stencil.n_points(),
        });
    }
    match stencil.nodes().iter().find(|&&n| n >= n_nodes) {
        Some(&node) => Err(AssemblyError::NodeOutOfRange {
            group: g,
            index: i,
            node,
            n_nodes,
        }),
        None => Ok(()),
    }
}

/// Which Hessian an assembly pass computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Hessian {
    /// None: a residual alone.
    None,
    Exact,
    /// Every element's [`Element::convex_evaluate`].
    Convex,
    /// Every element's exact Hessian projected onto its semidefinite part
    /// (`convex_tangent_of_checked` with `project`).
    Projected,
}

#[derive(Clone, Debug)]
struct Block {
    group: usize,
    index: usize,
    /// Local node-level components that are free, with their equation numbers.
    free: Vec<(usize, usize)>,
}

#[derive(Clone, Default)]
struct Scratch {
    points: Vec<Vector2<f64>>,
    local: LocalEval,
    grad: Vec<f64>,
    /// The scatter's intermediate product.
    work: Vec<f64>,
}

/// Assembles a fixed list of sets over a fixed DOF numbering.
#[derive(Clone)]
pub struct Assembler {
    dofs: DofMap,
    /// [`topology`] of the sets the pattern was built for.
    topology: Vec<usize>,
    blocks: Vec<Block>,
    /// The blocks' local points' weights, in one arena in block order.
    gathers: Gathers,
    /// For each element entry (in the order of `values`), its position in the value
    /// array of the tangent: assembly is one pass of additions, no search or sort.
    slots: Vec<u32>,
    /// The entries of each tangent value ([`pattern::ByValue`]), for the parallel pass's
    /// sum; built at its first tangent.
    by_value: Option<pattern::ByValue>,
    values: Vec<f64>,
    /// The element entries of the last convexified tangent ([`Assembler::convex_tangent`]),
    /// kept apart from `values` so that the element models of
    /// [`Assembler::model_errors`] stay the exact ones.
    convex_values: Vec<f64>,
    /// Per block, its free components' gradient entries, and its energy, of the last pass.
    grads: Vec<f64>,
    energies: Vec<f64>,
    scratch: Scratch,
    pattern_id: u64,
    matrix: SparseColMat<usize, f64>,
    /// Per block, its energy at the last tangent's positions, and its gradient there (the
    /// local quadratic models of [`Assembler::model_errors`]).
    tangent_energies: Vec<f64>,
    tangent_grads: Vec<f64>,
}

impl Assembler {
    /// Builds the sparsity pattern of `sets` over `dofs`; an error if a stencil reaches
    /// past the DOF map or does not match its element's point count.
    pub fn new(dofs: DofMap, sets: &[&dyn ElementSet]) -> Result<Self, AssemblyError> {
        let mut blocks = Vec::new();
        for (g, set) in sets.iter().enumerate() {
            for i in 0..set.len() {
                check_element(g, i, *set, dofs.n_nodes())?;
                let free: Vec<(usize, usize)> = set
                    .stencil(i)
                    .nodes()
                    .iter()
                    .enumerate()
                    .flat_map(|(a, &n)| (0..2).map(move |c| (a, n, c)))
                    .filter_map(|(a, n, c)| dofs.equation(n, c).map(|e| (2 * a + c, e)))
                    .collect();
                blocks.push(Block {
                    group: g,
                    index: i,
                    free,
                });
            }
        }
        let n_grads = blocks.iter().map(|b| b.free.len()).sum();
        let n_blocks = blocks.len();
        let nodes: Vec<&[usize]> = blocks
            .iter()
            .map(|b| sets[b.group].stencil(b.index).nodes())
            .collect();
        let free: Vec<&pattern::Free> = blocks.iter().map(|b| b.free.as_slice()).collect();
        let pattern::Pattern { symbolic, slots } = pattern::build(&dofs, &nodes, &free)?;
        let n_values = slots.len();
        let nnz = symbolic.row_idx().len();
        let matrix = SparseColMat::new(symbolic, vec![0.0; nnz]);
        Ok(Self {
            dofs,
            topology: topology(sets),
            gathers: Gathers::new(sets, &blocks)?,
            blocks,
            slots,
            by_value: None,
            values: vec![0.0; n_values],
            convex_values: Vec::new(),
            grads: vec![0.0; n_grads],
            energies: Vec::with_capacity(n_blocks),
            scratch: Scratch::default(),
            pattern_id: NEXT_PATTERN.fetch_add(1, Ordering::Relaxed),
            matrix,
            tangent_energies: Vec::new(),
            tangent_grads: vec![0.0; n_grads],
        })
    }

    pub fn dofs(&self) -> &DofMap {
        &self.dofs
    }

    /// Identifies the sparsity pattern, for caching symbolic factorisations.
    pub fn pattern_id(&self) -> u64 {
        self.pattern_id
    }

    /// An error unless `sets` have the topology the pattern was built for and `x` (and
    /// `residual`, when given) have the DOF map's lengths.
    fn check_shape(
        &self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        residual: Option<&[f64]>,
    ) -> Result<(), AssemblyError> {
        self.check_sets(sets)?;
        self.check_lengths(x, residual)
    }

    /// An error unless `sets` have the topology the pattern was built for and their
    /// stencils the weights the assembler holds.
    pub fn check_sets(&self, sets: &[&dyn ElementSet]) -> Result<(), AssemblyError> {
        if !same_topology(&self.topology, sets) {
            return Err(AssemblyError::StaleTopology {
                expected: fingerprint(&self.topology),
                found: fingerprint(&topology(sets)),
            });
        }
        match self.gathers.changed(sets, &self.blocks) {
            Some(b) => Err(AssemblyError::ChangedWeights {
                group: b.group,
                index: b.index,
            }),
            None => Ok(()),
        }
    }

    /// An error unless `x` (and `residual`, when given) have the DOF map's lengths.
    fn check_lengths(
        &self,
        x: &[Vector2<f64>],
        residual: Option<&[f64]>,
    ) -> Result<(), AssemblyError> {
        let length = |what, expected, found| {
            if expected == found {
                Ok(())
            } else {
                Err(AssemblyError::Length {
                    what,
                    expected,
                    found,
                })
            }
        };
        length("the position vector", self.dofs.n_nodes(), x.len())?;
        if let Some(r) = residual {
            length("the residual vector", self.dofs.n_free(), r.len())?;
        }
        Ok(())
    }

    /// Total energy at positions `x`.
    pub fn energy(
        &self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
    ) -> Result<f64, AssemblyError> {
        self.check_sets(sets)?;
        self.energy_of_checked(sets, x, dt)
    }

    /// [`Assembler::energy`] for sets [`Assembler::check_sets`] accepted and that cannot
    /// have changed since (the caller has held them borrowed since).
    pub(crate) fn energy_of_checked(
        &self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
    ) -> Result<f64, AssemblyError> {
        self.check_lengths(x, None)?;
        let one = |(k, b): (usize, &Block), points: &mut Vec<Vector2<f64>>| {
            self.gathers.gather(k, x, points);
            sets[b.group]
                .element(b.index)
                .energy(points, dt)
                .map_err(|source| AssemblyError::Element {
                    group: b.group,
                    index: b.index,
                    source,
                })
        };
        // Summed serially in block order (the sum of a `Result` iterator adds the same
        // terms from the same start as the sum of the collected parts), so that the result
        // does not depend on the number of threads.
        if self.blocks.len() >= PARALLEL_THRESHOLD {
            let parts: Vec<f64> = self
                .blocks
                .par_iter()
                .enumerate()
                .map_init(Vec::new, |points, kb| one(kb, points))
                .collect::<Result<_, _>>()?;
            Ok(parts.iter().sum())
        } else {
            let mut points = Vec::new();
            self.blocks
                .iter()
                .enumerate()
                .map(|kb| one(kb, &mut points))
                .sum()
        }
    }

    /// One assembly pass: every block's energy and gradient, and with a `hessian` its
    /// tangent entries summed into the matrix; the residual and the energy. A tangent's
    /// block energies and gradients are kept for [`Assembler::model_errors`].
    fn run(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
        hessian: Hessian,
        sets_checked: bool,
    ) -> Result<f64, AssemblyError> {
        if sets_checked {
            self.check_lengths(x, Some(residual))?;
        } else {
            self.check_shape(sets, x, Some(residual))?;
        }
        let parallel = self.blocks.len() >= PARALLEL_THRESHOLD && rayon::current_num_threads() > 1;
        if parallel {
            self.eval_parallel(sets, x, dt, hessian)?;
        } else {
            self.eval_serial(sets, x, dt, hessian)?;
        }
        sum_residual(&self.blocks, &self.grads, residual);
        if hessian == Hessian::Projected {
            self.project_blocks(parallel);
        }
        let total = self.energies.iter().sum();
        if hessian != Hessian::None {
            // Every pass overwrites all of both buffers: an exchange, not a copy.
            std::mem::swap(&mut self.tangent_energies, &mut self.energies);
            std::mem::swap(&mut self.tangent_grads, &mut self.grads);
        }
        Ok(total)
    }

    /// Number of blocks (elements), the parts of [`Assembler::model_errors`].
    pub fn n_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The equation numbers of the free components block `b` touches.
    pub fn block_unknowns(&self, b: usize) -> impl Iterator<Item = usize> + '_ {
        self.blocks[b].free.iter().map(|&(_, eq)| eq)
    }

    /// Energy, and the residual r = ∂W/∂u written into `residual`.
    pub fn residual(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
    ) -> Result<f64, AssemblyError> {
        self.run(sets, x, dt, residual, Hessian::None, false)
    }

    /// [`Assembler::residual`] for sets [`Assembler::check_sets`] accepted and that cannot
    /// have changed since (the caller has held them borrowed since).
    pub(crate) fn residual_of_checked(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
    ) -> Result<f64, AssemblyError> {
        self.run(sets, x, dt, residual, Hessian::None, true)
    }

    /// Energy, residual and tangent K = ∂²W/∂u² (both triangles stored).
    pub fn tangent(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
    ) -> Result<(f64, &SparseColMat<usize, f64>), AssemblyError> {
        self.tangent_with(sets, x, dt, residual, Hessian::Exact, false)
    }

    /// [`Assembler::tangent`] for sets [`Assembler::check_sets`] accepted and that cannot
    /// have changed since (the caller has held them borrowed since).
    pub(crate) fn tangent_of_checked(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
    ) -> Result<(f64, &SparseColMat<usize, f64>), AssemblyError> {
        self.tangent_with(sets, x, dt, residual, Hessian::Exact, true)
    }

    /// Energy, residual and the convexified tangent: [`Assembler::tangent`] with every
    /// element's Hessian from [`Element::convex_evaluate`] (semidefinite where the element
    /// knows a closed form, the exact Hessian otherwise). Energy and residual are the
    /// tangent's bit for bit; the element models of [`Assembler::model_errors`] stay
    /// those of the last exact tangent.
    pub fn convex_tangent(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
    ) -> Result<(f64, &SparseColMat<usize, f64>), AssemblyError> {
        self.tangent_with(sets, x, dt, residual, Hessian::Convex, false)
    }

    /// [`Assembler::convex_tangent`] for sets [`Assembler::check_sets`] accepted and that
    /// cannot have changed since; with `project`, the projected tangent instead: every
    /// element's exact Hessian over its free components projected onto its positive
    /// semidefinite part before the sum (newton/projection.rs), so the matrix is
    /// semidefinite, with the energy and residual of [`Assembler::tangent`] bit for bit and
    /// the element models of [`Assembler::model_errors`] those of the last exact tangent.
    pub(crate) fn convex_tangent_of_checked(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
        project: bool,
    ) -> Result<(f64, &SparseColMat<usize, f64>), AssemblyError> {
        let hessian = if project {
            Hessian::Projected
        } else {
            Hessian::Convex
        };
        self.tangent_with(sets, x, dt, residual, hessian, true)
    }

    /// Projects each block's entries of `convex_values` (the exact Hessians of the pass
    /// just run) and sums them into the tangent again, in entry order as every pass does.
    fn project_blocks(&mut self, parallel: bool) {
        let sizes: Vec<usize> = self.blocks.iter().map(|b| b.free.len()).collect();
        crate::newton::project_blocks(&sizes, &mut self.convex_values, parallel);
        let out = self.matrix.val_mut();
        out.fill(0.0);
        for (&slot, &v) in self.slots.iter().zip(&self.convex_values) {
            out[slot as usize] += v;
        }
    }

    fn tangent_with(
        &mut self,
        sets: &[&dyn ElementSet],
        x: &[Vector2<f64>],
        dt: f64,
        residual: &mut [f64],
        hessian: Hessian,
        sets_checked: bool,
    ) -> Result<(f64, &SparseColMat<usize, f64>), AssemblyError> {
        let energy = self.run(sets, x, dt, residual, hessian, sets_checked)?;
        Ok((energy, &self.matrix))
    }
}
