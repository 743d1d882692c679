//! The tangent's sparsity pattern and the slot of every element entry in it.
//!
//! An element couples every free component of each of its nodes with every other, so the
//! pattern is the node graph (nodes joined when an element holds both) with each node
//! expanded into its free components. Building it from the node graph sorts a quarter of
//! the entries that a list of (row, column) pairs would, and finds each slot with one
//! search per node pair instead of one per entry: a tissue of 19 441 cells took 0.9 s
//! per assembler with the pair list, most of a rebuild.

use super::AssemblyError;
use crate::dofs::DofMap;
use faer::sparse::SymbolicSparseColMat;

/// The free components of one element's nodes: (local component 2a + c, equation), in
/// increasing local component, as [`super::Assembler`] stores them per block.
pub(super) type Free = [(usize, usize)];

/// The pattern and, for each element entry in block order (per block row-major: for each
/// free row component, for each free column component), its index in the value array, as
/// a u32 (half the memory of a usize: the slots are as many as the element entries).
pub(super) struct Pattern {
    pub symbolic: SymbolicSparseColMat<usize>,
    pub slots: Vec<u32>,
}

/// Neighbour lists in compressed form: node n's are `nodes[start[n]..start[n + 1]]`,
/// sorted and without repeats.
struct NodeGraph {
    start: Vec<usize>,
    nodes: Vec<usize>,
}

impl NodeGraph {
    /// The graph of `elements` (each the global nodes of one element's free components)
    /// over `n_nodes` nodes.
    fn new(n_nodes: usize, elements: &[Vec<usize>]) -> Self {
        let mut start = vec![0usize; n_nodes + 1];
        for e in elements {
            for &n in e {
                start[n + 1] += e.len();
            }
        }
        for n in 0..n_nodes {
            start[n + 1] += start[n];
        }
        let mut fill = start.clone();
        let mut nodes = vec![0usize; start[n_nodes]];
        for e in elements {
            for &n in e {
                nodes[fill[n]..fill[n] + e.len()].copy_from_slice(e);
                fill[n] += e.len();
            }
        }
        // Sort and deduplicate each list, compacting in place.
        let mut out = 0;
        let mut compact = vec![0usize; n_nodes + 1];
        for n in 0..n_nodes {
            let list = &mut nodes[start[n]..start[n + 1]];
            list.sort_unstable();
            let mut last = None;
            for k in start[n]..start[n + 1] {
                let m = nodes[k];
                if last != Some(m) {
                    nodes[out] = m;
                    out += 1;
                    last = Some(m);
                }
            }
            compact[n + 1] = out;
        }
        nodes.truncate(out);
        Self {
            start: compact,
            nodes,
        }
    }

    fn range(&self, n: usize) -> std::ops::Range<usize> {
        self.start[n]..self.start[n + 1]
    }
}

/// How many components of node `n` are free.
fn free_components(dofs: &DofMap, n: usize) -> usize {
    (0..2).filter(|&c| dofs.equation(n, c).is_some()).count()
}

/// The pattern of the elements whose stencil nodes are `nodes[b]` and free components
/// `free[b]`, over `dofs`; an error if the pattern has more values than a u32 slot holds.
pub(super) fn build(
    dofs: &DofMap,
    nodes: &[&[usize]],
    free: &[&Free],
) -> Result<Pattern, AssemblyError> {
    let n_nodes = dofs.n_nodes();
    let element_nodes: Vec<Vec<usize>> = nodes
        .iter()
        .zip(free)
        .map(|(ns, f)| {
            let mut v: Vec<usize> = f.iter().map(|&(k, _)| ns[k / 2]).collect();
            v.dedup();
            v
        })
        .collect();
    let graph = NodeGraph::new(n_nodes, &element_nodes);
    // offset[k]: where the rows of neighbour graph.nodes[k] begin within a column of its
    // node (both columns of a node have the same rows).
    let mut offset = vec![0usize; graph.nodes.len()];
    let mut col_ptr = Vec::with_capacity(dofs.n_free() + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::new();
    for n in 0..n_nodes {
        let mut within = 0;
        for k in graph.range(n) {
            offset[k] = within;
            within += free_components(dofs, graph.nodes[k]);
        }
        for c in 0..2 {
            if dofs.equation(n, c).is_none() {
                continue;
            }
            for &m in &graph.nodes[graph.range(n)] {
                row_idx.extend((0..2).filter_map(|c| dofs.equation(m, c)));
            }
            col_ptr.push(row_idx.len());
        }
    }
    let n = dofs.n_free();
    let nnz = row_idx.len();
    if u32::try_from(nnz).is_err() {
        return Err(AssemblyError::TooLarge {
            what: "the number of tangent values",
            found: nnz,
            max: u32::MAX as usize,
        });
    }
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    let slots = slots(dofs, &graph, &offset, symbolic.col_ptr(), nodes, free);
    Ok(Pattern { symbolic, slots })
}

/// Each element entry's index in the value array, in block order.
fn slots(
    dofs: &DofMap,
    graph: &NodeGraph,
    offset: &[usize],
    col_ptr: &[usize],
    nodes: &[&[usize]],
    free: &[&Free],
) -> Vec<u32> {
    let total = free.iter().map(|f| f.len() * f.len()).sum();
    let mut slots = Vec::with_capacity(total);
    // Per block: for each local node pair (column a, row b), the start of b's rows in
    // a's columns. Each entry's slot is distinct within a block (its components are
    // distinct unknowns), so the order of a block's entries does not change any sum.
    let mut start_of = Vec::new();
    for (ns, f) in nodes.iter().zip(free) {
        let locals = ns.len();
        start_of.clear();
        start_of.resize(locals * locals, usize::MAX);
        for &(kr, _) in f.iter() {
            let (b, c) = (kr / 2, kr % 2);
            for &(kc, col) in f.iter() {
                let a = kc / 2;
                let pair = a * locals + b;
                if start_of[pair] == usize::MAX {
                    let r = graph.range(ns[a]);
                    let p = graph.nodes[r.clone()]
                        .binary_search(&ns[b])
                        .expect("every node pair of an element is in the graph");
                    start_of[pair] = offset[r.start + p];
                }
                // The free components of a node before component c.
                let rank = usize::from(c == 1 && dofs.equation(ns[b], 0).is_some());
                // Below the number of values, which `build` checked fits a u32.
                slots.push((col_ptr[col] + start_of[pair] + rank) as u32);
            }
        }
    }
    slots
}

/// The element entries of each value of the tangent, for a sum by value instead of by
/// entry: value p's entries are `entries[start[p]..start[p + 1]]`, in increasing entry
/// order, so that adding them up from zero sums the same terms in the same order as
/// adding each entry into its slot in entry order. Entry indices as u32 (half the memory
/// of a usize), and so the starts; `None` where there are more entries than that holds.
#[derive(Clone, Debug)]
pub(super) struct ByValue {
    pub start: Vec<u32>,
    pub entries: Vec<u32>,
}

impl ByValue {
    pub fn new(slots: &[u32], n_values: usize) -> Option<Self> {
        u32::try_from(slots.len()).ok()?;
        let mut start = vec![0u32; n_values + 1];
        for &s in slots {
            start[s as usize + 1] += 1;
        }
        for p in 0..n_values {
            start[p + 1] += start[p];
        }
        let mut fill = start.clone();
        let mut entries = vec![0u32; slots.len()];
        for (e, &s) in slots.iter().enumerate() {
            entries[fill[s as usize] as usize] = e as u32;
            fill[s as usize] += 1;
        }
        Some(Self { start, entries })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::Pair;

    /// On random elements of 1 to 7 nodes (a node repeated in some) over a map with
    /// single fixed components and whole fixed nodes, the pattern is the one faer builds
    /// from the list of every (row, column) pair, and every slot holds its entry's row in
    /// its column.
    #[test]
    fn the_pattern_is_the_pair_lists_and_each_slot_its_entry() {
        let n_nodes = 40;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = |m: usize| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % m as u64) as usize
        };
        let fixed: Vec<bool> = (0..2 * n_nodes)
            .map(|k| k % 7 == 3 || k / 2 == 11)
            .collect();
        let dofs = DofMap::new(n_nodes, &fixed).unwrap();
        let elements: Vec<Vec<usize>> = (0..60)
            .map(|_| (0..1 + next(7)).map(|_| next(n_nodes)).collect())
            .collect();
        let free: Vec<Vec<(usize, usize)>> = elements
            .iter()
            .map(|ns| {
                (0..2 * ns.len())
                    .filter_map(|k| dofs.equation(ns[k / 2], k % 2).map(|e| (k, e)))
                    .collect()
            })
            .collect();
        let node_refs: Vec<&[usize]> = elements.iter().map(|v| v.as_slice()).collect();
        let free_refs: Vec<&Free> = free.iter().map(|v| v.as_slice()).collect();
        let p = build(&dofs, &node_refs, &free_refs).unwrap();
        let pairs: Vec<Pair<usize, usize>> = free
            .iter()
            .flat_map(|f| {
                f.iter()
                    .flat_map(move |&(_, row)| f.iter().map(move |&(_, col)| Pair { row, col }))
            })
            .collect();
        let n = dofs.n_free();
        let (expected, _) = SymbolicSparseColMat::try_new_from_indices(n, n, &pairs).unwrap();
        assert_eq!(p.symbolic.col_ptr(), expected.col_ptr());
        assert_eq!(p.symbolic.row_idx(), expected.row_idx());
        assert_eq!(p.slots.len(), pairs.len());
        for (pair, &slot) in pairs.iter().zip(&p.slots) {
            let slot = slot as usize;
            let col = p.symbolic.col_ptr().partition_point(|&s| s <= slot) - 1;
            assert_eq!((p.symbolic.row_idx()[slot], col), (pair.row, pair.col));
        }
    }
}
