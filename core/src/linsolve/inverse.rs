//! Blocks of the inverse of the last Cholesky factor ([`LinearSolve::inverse_block`]), with
//! the columns of L⁻¹ they took kept for the next block of the same factor: the element
//! bound's re-solves of one iteration damp a growing set of unknowns against one factor F
//! (newton/element_bound.rs), so each block solves only for the unknowns the last did not
//! have. The columns are kept per supernode of the elimination tree and their products are
//! formed there, so a new column meets only the columns whose paths share that supernode
//! (docs/PERFORMANCE.md, session 18).
//!
//! [`LinearSolve::inverse_block`]: super::LinearSolve::inverse_block

use super::resolve::Factor;
use super::LinearError;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::supernodal::{SupernodalLltRef, SymbolicSupernodalCholesky};
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::{Accum, MatMut, MatRef, Par};

/// No column cached for a factor column.
const NONE: usize = usize::MAX;

/// The columns y_j = L⁻¹ P e_j of one factor that [`inverse_block`] solved for, and their
/// inner products yᵢᵀyⱼ. y_j is nonzero only on the supernodes of the path from the one
/// holding factor column j to the root of the supernodal elimination tree, so it is kept
/// as its pieces on those supernodes, each supernode holding the pieces of the columns
/// through it side by side. Emptied ([`InverseColumns::clear`]) at every numeric
/// factorisation of its owner (cholesky.rs).
#[derive(Debug, Default)]
pub(super) struct InverseColumns {
    /// The elimination tree of the owner's analysis, built at the first block.
    tree: Option<Tree>,
    /// The cached column of each factor column ([`NONE`]: none), and the factor columns
    /// cached.
    slot: Vec<usize>,
    cached: Vec<usize>,
    /// The cached columns through each supernode and their values on its rows (column
    /// major, the supernode's columns × those columns).
    nodes: Vec<Pieces>,
    /// Supernodes with pieces, to empty them.
    touched: Vec<usize>,
    /// Columns cached.
    count: usize,
    /// yᵢᵀyⱼ of the cached columns, `cap` × `cap` row-major.
    gram: Vec<f64>,
    cap: usize,
    /// Row of each factor column in the forward solve's block ([`NONE`] off the path).
    local: Vec<usize>,
}

#[derive(Debug, Default)]
struct Pieces {
    slots: Vec<usize>,
    values: Vec<f64>,
}

/// The supernodal elimination tree of one analysis: each factor column's supernode, each
/// supernode's parent (the one holding the first row below it) and the floating-point
/// operations of one right-hand side's forward solve through it, and the factor column
/// of each unknown.
#[derive(Debug)]
struct Tree {
    of_column: Vec<usize>,
    parent: Vec<Option<usize>>,
    work: Vec<f64>,
    position: Vec<usize>,
}

/// Fresh factor columns of one supernode, so whose columns of L⁻¹ share one path.
struct Group {
    columns: Vec<usize>,
    /// The supernodes of the path, ascending (a child before its parent).
    path: Vec<usize>,
}

impl InverseColumns {
    /// Forgets the cached columns (their factor is being replaced), keeping the memory.
    pub(super) fn clear(&mut self) {
        for &s in &self.touched {
            self.nodes[s].slots.clear();
            self.nodes[s].values.clear();
        }
        self.touched.clear();
        for &p in &self.cached {
            self.slot[p] = NONE;
        }
        self.cached.clear();
        self.count = 0;
    }

    /// Room for `total` columns in the inner products, those cached kept and the new
    /// ones' rows and columns zero.
    fn reserve(&mut self, total: usize) {
        let count = self.count;
        if total > self.cap {
            let cap = total.max(2 * self.cap);
            let mut gram = vec![0.0; cap * cap];
            for i in 0..count {
                let kept = &self.gram[i * self.cap..i * self.cap + count];
                gram[i * cap..i * cap + count].copy_from_slice(kept);
            }
            (self.gram, self.cap) = (gram, cap);
            return;
        }
        let cap = self.cap;
        for i in 0..total {
            let (from, to) = if i < count {
                (count, total)
            } else {
                (0, total)
            };
            self.gram[i * cap + from..i * cap + to].fill(0.0);
        }
    }
}

impl Tree {
    fn new(sym: &SymbolicSupernodalCholesky<usize>, order: &[usize]) -> Self {
        let (begin, end, count) = (
            sym.supernode_begin(),
            sym.supernode_end(),
            sym.n_supernodes(),
        );
        let mut of_column = vec![0usize; sym.nrows()];
        for s in 0..count {
            of_column[begin[s]..end[s]].fill(s);
        }
        let below = |s: usize| sym.supernode(s).pattern();
        let parent = (0..count)
            .map(|s| below(s).iter().min().map(|&r| of_column[r]))
            .collect();
        let work = (0..count)
            .map(|s| {
                let size = (end[s] - begin[s]) as f64;
                size * (size + 2.0 * below(s).len() as f64)
            })
            .collect();
        let mut position = vec![0usize; order.len()];
        for (k, &i) in order.iter().enumerate() {
            position[i] = k;
        }
        Self {
            of_column,
            parent,
            work,
            position,
        }
    }

    /// `columns` (ascending) in groups by supernode, each with its path to the root.
    fn groups(&self, columns: &[usize]) -> Vec<Group> {
        let mut groups: Vec<Group> = Vec::new();
        for &p in columns {
            let s = self.of_column[p];
            if let Some(g) = groups.last_mut().filter(|g| g.path[0] == s) {
                g.columns.push(p);
                continue;
            }
            let mut path = vec![s];
            while let Some(t) = self.parent[*path.last().expect("not empty")] {
                path.push(t);
            }
            groups.push(Group {
                columns: vec![p],
                path,
            });
        }
        groups
    }
}

/// The [`super::LinearSolve::inverse_block`] of the default solver, from `factor` (that of
/// the last matrix F, with P F Pᵀ = L Lᵀ) and its `cache`: (F⁻¹)_{ij} = yᵢᵀ yⱼ. The
/// unknowns not cached are solved for in groups by supernode, each group's forward solves
/// over its own path with its right-hand sides at once, and each new column's products are
/// formed supernode by supernode with the columns cached there. False, `out` unchanged,
/// for a simplicial factor, and where the new columns, their products and the dense
/// Cholesky of the block's size would take more floating-point operations than
/// `factor_flops`, a factorisation: then factorising is cheaper.
pub(super) fn inverse_block(
    factor: Factor<'_>,
    factor_flops: f64,
    cache: &mut InverseColumns,
    unknowns: &[usize],
    out: &mut [f64],
) -> Result<bool, LinearError> {
    let (symbolic, values, order, par) = factor;
    let (n, m) = (order.len(), unknowns.len());
    if out.len() != m * m || unknowns.iter().any(|&i| i >= n) {
        return Err(LinearError::InvalidOption(format!(
            "inverse_block: {m} unknowns (below {n}) and {} values",
            out.len()
        )));
    }
    let SymbolicCholeskyRaw::Supernodal(sym) = symbolic.raw() else {
        return Ok(false);
    };
    let llt = SupernodalLltRef::new(sym, values);
    let tree = cache.tree.get_or_insert_with(|| Tree::new(sym, order));
    if cache.slot.len() != n {
        cache.slot = vec![NONE; n];
        cache.local = vec![NONE; n];
        cache.nodes = (0..sym.n_supernodes()).map(|_| Pieces::default()).collect();
    }
    let columns: Vec<usize> = unknowns.iter().map(|&i| tree.position[i]).collect();
    let mut fresh: Vec<usize> = columns
        .iter()
        .copied()
        .filter(|&p| cache.slot[p] == NONE)
        .collect();
    fresh.sort_unstable();
    fresh.dedup();
    let groups = tree.groups(&fresh);
    if work(tree, sym, &cache.nodes, &groups, m) > factor_flops {
        return Ok(false);
    }
    cache.reserve(cache.count + fresh.len());
    for g in &groups {
        add_group(cache, llt, g, par);
    }
    let slots: Vec<usize> = columns.iter().map(|&p| cache.slot[p]).collect();
    for (r, &a) in slots.iter().enumerate() {
        for (c, &b) in slots.iter().enumerate() {
            out[r * m + c] = cache.gram[a * cache.cap + b];
        }
    }
    Ok(true)
}

/// Floating-point operations of the forward solves of `groups`, of their columns'
/// products with those through each supernode of their paths (`nodes`, and the groups'
/// before them), and of the Cholesky of an `m` × `m` block.
fn work(
    tree: &Tree,
    sym: &SymbolicSupernodalCholesky<usize>,
    nodes: &[Pieces],
    groups: &[Group],
    m: usize,
) -> f64 {
    let (begin, end) = (sym.supernode_begin(), sym.supernode_end());
    let mut added = vec![0usize; nodes.len()];
    let mut work = (m as f64).powi(3) / 3.0;
    for g in groups {
        let k = g.columns.len();
        for &s in &g.path {
            added[s] += k;
            let through = nodes[s].slots.len() + added[s];
            work += k as f64 * (tree.work[s] + 2.0 * ((end[s] - begin[s]) * through) as f64);
        }
    }
    work
}

/// Solves for the columns of `group`, adds their pieces to the supernodes of its path and
/// their products with the columns through each to the cache's inner products.
fn add_group(
    cache: &mut InverseColumns,
    llt: SupernodalLltRef<'_, usize, f64>,
    group: &Group,
    par: Par,
) {
    let sym = llt.symbolic();
    let (begin, end) = (sym.supernode_begin(), sym.supernode_end());
    let k = group.columns.len();
    let mut rows = 0;
    for &s in &group.path {
        for (c, l) in cache.local[begin[s]..end[s]].iter_mut().enumerate() {
            *l = rows + c;
        }
        rows += end[s] - begin[s];
    }
    let mut y = vec![0.0; rows * k];
    for (c, &p) in group.columns.iter().enumerate() {
        y[c * rows + cache.local[p]] = 1.0;
    }
    let mut ymat = MatMut::from_column_major_slice_mut(&mut y, rows, k);
    forward_solve(llt, &group.path, &cache.local, ymat.rb_mut(), par);
    for &s in &group.path {
        cache.local[begin[s]..end[s]].fill(NONE);
    }
    let first = cache.count;
    for (c, &p) in group.columns.iter().enumerate() {
        cache.slot[p] = first + c;
    }
    cache.cached.extend_from_slice(&group.columns);
    cache.count += k;
    let mut products = Vec::new();
    let mut top = 0;
    for &s in &group.path {
        let size = end[s] - begin[s];
        let node = &mut cache.nodes[s];
        if node.slots.is_empty() {
            cache.touched.push(s);
        }
        let old = node.slots.len();
        node.slots.extend(first..first + k);
        for c in 0..k {
            let piece = &y[c * rows + top..c * rows + top + size];
            node.values.extend_from_slice(piece);
        }
        top += size;
        let through = old + k;
        let all = MatRef::from_column_major_slice(&node.values, size, through);
        products.clear();
        products.resize(through * k, 0.0);
        let block = MatMut::from_column_major_slice_mut(&mut products, through, k);
        matmul(
            block,
            Accum::Replace,
            all.transpose(),
            all.subcols(old, k),
            1.0,
            par,
        );
        let cap = cache.cap;
        for c in 0..k {
            let b = first + c;
            for (a_index, &a) in node.slots.iter().enumerate() {
                let v = products[c * through + a_index];
                cache.gram[a * cap + b] += v;
                // A cached column's product is the new column's too; the new columns'
                // products with each other are all in `products` already.
                if a_index < old {
                    cache.gram[b * cap + a] += v;
                }
            }
        }
    }
}

/// Y ← L⁻¹ Y over the supernodes of `path` (ascending) alone, Y's rows the factor columns
/// mapped to by `local` (every row a supernode on the path updates is on the path: it is
/// an ancestor's).
fn forward_solve(
    llt: SupernodalLltRef<'_, usize, f64>,
    path: &[usize],
    local: &[usize],
    mut y: MatMut<'_, f64>,
    par: Par,
) {
    let m = y.ncols();
    let mut update = Vec::new();
    for &s in path {
        let node = llt.supernode(s);
        let (lv, below) = (node.val(), node.pattern());
        let size = lv.ncols();
        let (top, bottom) = lv.split_at_row(size);
        let first = local[node.start()];
        solve_lower_triangular_in_place(top, y.rb_mut().subrows_mut(first, size), par);
        update.resize(below.len() * m, 0.0);
        let mut tmp = MatMut::from_column_major_slice_mut(&mut update, below.len(), m);
        let x_top = y.rb().subrows(first, size);
        matmul(tmp.rb_mut(), Accum::Replace, bottom, x_top, 1.0, par);
        for c in 0..m {
            for (k, &r) in below.iter().enumerate() {
                y[(local[r], c)] -= tmp[(k, c)];
            }
        }
    }
}
