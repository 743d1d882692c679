use crate::{Element, ElementError, LocalEval, Vector2};

/// How an element's local points are built from DOF nodes: p_k = Σ_a w_{ka} x_a.
///
/// This is the one place where the chain rule through the interpolation operator is done:
/// g_a = Σ_k w_{ka} ∂W/∂p_k and H_ab = Σ_kl w_{ka} ∂²W/∂p_k∂p_l w_{lb}.
#[derive(Clone, Debug, PartialEq)]
pub struct Stencil {
    nodes: Vec<usize>,
    /// Local point k's weights are `weights[starts[k]..starts[k + 1]]`, each (index into
    /// `nodes`, weight): one flat list rather than a list per point, so that the
    /// assembly's inner loops (gather and scatter, every element of every evaluation) walk
    /// one array.
    starts: Vec<usize>,
    weights: Vec<(usize, f64)>,
    /// Where every node is reached by exactly one weight of one point (a direct stencil,
    /// a nodal bar's): node a's (point, weight); empty otherwise.
    direct: Vec<(usize, f64)>,
    /// The weights by node: node a's are `by_node[node_starts[a]..node_starts[a + 1]]`,
    /// each (point, weight), in the order of the points and of their weights, so that the
    /// second product sums each entry of HW in a register in the order of the rows.
    node_starts: Vec<usize>,
    by_node: Vec<(usize, f64)>,
}

impl Stencil {
    /// From one weight list over global nodes per local point; a weight that is not
    /// finite is an error naming it.
    pub fn new(rows: &[Vec<(usize, f64)>]) -> Result<Self, ElementError> {
        if let Some(&(_, value)) = rows.iter().flatten().find(|(_, w)| !w.is_finite()) {
            return Err(ElementError::InvalidParameter {
                name: "stencil weight",
                value,
                expect: "finite",
            });
        }
        Ok(Self::from_finite(rows))
    }

    fn from_finite(rows: &[Vec<(usize, f64)>]) -> Self {
        let mut nodes: Vec<usize> = rows.iter().flatten().map(|&(n, _)| n).collect();
        nodes.sort_unstable();
        nodes.dedup();
        let mut starts = Vec::with_capacity(rows.len() + 1);
        starts.push(0);
        let mut weights = Vec::new();
        for row in rows {
            weights.extend(
                row.iter()
                    .map(|&(n, w)| (nodes.binary_search(&n).unwrap_or_default(), w)),
            );
            starts.push(weights.len());
        }
        let mut reached = vec![0usize; nodes.len()];
        let mut direct = vec![(0, 0.0); nodes.len()];
        for (k, w) in starts.windows(2).enumerate() {
            for &(a, weight) in &weights[w[0]..w[1]] {
                reached[a] += 1;
                direct[a] = (k, weight);
            }
        }
        let mut node_starts = vec![0usize; nodes.len() + 1];
        for (a, &r) in reached.iter().enumerate() {
            node_starts[a + 1] = node_starts[a] + r;
        }
        let mut fill = node_starts.clone();
        let mut by_node = vec![(0, 0.0); weights.len()];
        for (k, w) in starts.windows(2).enumerate() {
            for &(a, weight) in &weights[w[0]..w[1]] {
                by_node[fill[a]] = (k, weight);
                fill[a] += 1;
            }
        }
        if reached.iter().any(|&r| r != 1) {
            direct.clear();
        }
        Self {
            nodes,
            starts,
            weights,
            direct,
            node_starts,
            by_node,
        }
    }

    /// The weights of each local point in turn, each (index into [`Stencil::nodes`],
    /// weight).
    pub fn rows(&self) -> impl Iterator<Item = &[(usize, f64)]> + '_ {
        self.starts.windows(2).map(|w| &self.weights[w[0]..w[1]])
    }

    /// Each local point is one node, with weight one.
    pub fn direct(nodes: &[usize]) -> Self {
        let rows: Vec<Vec<(usize, f64)>> = nodes.iter().map(|&n| vec![(n, 1.0)]).collect();
        Self::from_finite(&rows)
    }

    /// The distinct global nodes the element touches, ascending.
    pub fn nodes(&self) -> &[usize] {
        &self.nodes
    }

    pub fn n_points(&self) -> usize {
        self.starts.len() - 1
    }

    /// Local point positions from the global node positions.
    ///
    /// # Panics
    /// If a node is past the end of `x`, as slice indexing does: this is the inner loop of
    /// assembly, and [`crate::Stencil::energy`] and the core's assembler check the range
    /// once instead.
    pub fn gather(&self, x: &[Vector2<f64>], out: &mut Vec<Vector2<f64>>) {
        out.clear();
        out.extend(self.rows().map(|row| {
            row.iter()
                .map(|&(a, w)| x[self.nodes[a]] * w)
                .sum::<Vector2<f64>>()
        }));
    }

    /// Maps a local gradient to the stencil's nodes (length 2·nodes, overwritten).
    pub fn scatter_gradient(&self, local: &LocalEval, grad: &mut Vec<f64>) {
        grad.clear();
        grad.resize(2 * self.nodes.len(), 0.0);
        for (k, row) in self.rows().enumerate() {
            for &(a, w) in row {
                grad[2 * a] += w * local.gradient[2 * k];
                grad[2 * a + 1] += w * local.gradient[2 * k + 1];
            }
        }
    }

    /// Maps a local evaluation to the stencil's nodes: gradient of length 2·nodes and
    /// row-major Hessian of side 2·nodes, both overwritten.
    pub fn scatter(&self, local: &LocalEval, grad: &mut Vec<f64>, hess: &mut Vec<f64>) {
        self.scatter_with(local, grad, hess, &mut Vec::new());
    }

    /// [`Stencil::scatter`] with `work` for the intermediate product, so that an assembly
    /// loop allocates it once instead of once per element.
    pub fn scatter_with(
        &self,
        local: &LocalEval,
        grad: &mut Vec<f64>,
        hess: &mut Vec<f64>,
        work: &mut Vec<f64>,
    ) {
        let np = 2 * self.n_points();
        let nn = 2 * self.nodes.len();
        self.scatter_gradient(local, grad);
        // T = H W (np × nn), then Wᵀ T.
        work.clear();
        work.resize(np * nn, 0.0);
        hess.clear();
        hess.resize(nn * nn, 0.0);
        self.second_product(work, hess, local);
    }

    /// The node-level Hessian of `local` restricted to the components `free` (ascending
    /// local components 2a + c, each below 2·nodes), row-major into `out` (side
    /// `free.len()`): entry (r, c) is `hess[free[r] * 2·nodes + free[c]]` of
    /// [`Stencil::scatter_with`] bit for bit. Where every node is reached by one weight of
    /// one point (a direct stencil: a nodal bar, a drag) each entry is read from `local`
    /// through its two weights; otherwise the Hessian is formed where every component is
    /// free straight in `out`, and in `work` and read from there where some are not.
    ///
    /// # Panics
    /// If a component is out of range or `out` has not `free.len()²` entries.
    pub fn free_hessian<F>(&self, local: &LocalEval, free: F, work: &mut Vec<f64>, out: &mut [f64])
    where
        F: ExactSizeIterator<Item = usize> + Clone,
    {
        let np = 2 * self.n_points();
        let nn = 2 * self.nodes.len();
        let f = free.len();
        assert_eq!(
            out.len(),
            f * f,
            "free_hessian: output of {} for {f} components",
            out.len()
        );
        if !self.direct.is_empty() {
            let h = &local.hessian;
            for (row, i) in out.chunks_exact_mut(f.max(1)).zip(free.clone()) {
                let (k, wk) = self.direct[i / 2];
                let h_row = &h[(2 * k + i % 2) * np..(2 * k + i % 2 + 1) * np];
                for (o, j) in row.iter_mut().zip(free.clone()) {
                    let (l, wl) = self.direct[j / 2];
                    // The one term of T = H W, then the one term of Wᵀ T, each added to
                    // zero as the scatter's sums are (which turns a −0 into +0 as they do).
                    let t = 0.0 + h_row[2 * l + j % 2] * wl;
                    *o = 0.0 + wk * t;
                }
            }
            return;
        }
        work.clear();
        if f == nn {
            // Ascending and distinct: every component, in order.
            work.resize(np * nn, 0.0);
            out.fill(0.0);
            self.second_product(work, out, local);
            return;
        }
        work.resize(np * nn + nn * nn, 0.0);
        let (t, hess) = work.split_at_mut(np * nn);
        self.second_product(t, hess, local);
        for (row, i) in out.chunks_exact_mut(f.max(1)).zip(free.clone()) {
            let h_row = &hess[i * nn..(i + 1) * nn];
            for (o, j) in row.iter_mut().zip(free.clone()) {
                *o = h_row[j];
            }
        }
    }

    /// T = H W (2·points × 2·nodes) into `t` and Wᵀ T (2·nodes × 2·nodes) into `hess`,
    /// both row-major and zeroed beforehand; every entry sums its terms in the order of
    /// the points and their weights.
    fn second_product(&self, t: &mut [f64], hess: &mut [f64], local: &LocalEval) {
        let np = 2 * self.n_points();
        let nn = 2 * self.nodes.len();
        // (chunks of length 0 are not defined: with no node or no point, T is empty)
        let rows_of = |v: usize| v.max(1);
        // Each entry of T summed from zero over its node's weights in the order of the
        // points and their weights (the terms and order of adding them into T's row).
        for (t_row, h_row) in t
            .chunks_exact_mut(rows_of(nn))
            .zip(local.hessian.chunks_exact(rows_of(np)))
        {
            for (t_b, r) in t_row.chunks_exact_mut(2).zip(self.node_starts.windows(2)) {
                let (mut s0, mut s1) = (0.0, 0.0);
                for &(k, w) in &self.by_node[r[0]..r[1]] {
                    s0 += h_row[2 * k] * w;
                    s1 += h_row[2 * k + 1] * w;
                }
                t_b[0] = s0;
                t_b[1] = s1;
            }
        }
        for (k, row) in self.rows().enumerate() {
            for &(a, w) in row {
                for c in 0..2 {
                    let src = &t[(2 * k + c) * nn..(2 * k + c + 1) * nn];
                    let dst = &mut hess[(2 * a + c) * nn..(2 * a + c + 1) * nn];
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d += w * s;
                    }
                }
            }
        }
    }

    /// Energy of `element` at global positions `x`; an error if the stencil reaches a node
    /// past the end of `x`.
    pub fn energy<E: Element + ?Sized>(
        &self,
        element: &E,
        x: &[Vector2<f64>],
        dt: f64,
    ) -> Result<f64, ElementError> {
        self.energy_with(element, x, dt, &mut Vec::with_capacity(self.n_points()))
    }

    /// [`Stencil::energy`] with `points` for the local points (overwritten), so that a loop
    /// over elements allocates them once instead of once per element.
    pub fn energy_with<E: Element + ?Sized>(
        &self,
        element: &E,
        x: &[Vector2<f64>],
        dt: f64,
        points: &mut Vec<Vector2<f64>>,
    ) -> Result<f64, ElementError> {
        // `nodes` is sorted: the last one is the largest.
        if let Some(&node) = self.nodes.last().filter(|&&n| n >= x.len()) {
            return Err(ElementError::NodeOutOfRange {
                node,
                n_nodes: x.len(),
            });
        }
        self.gather(x, points);
        element.energy(points, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chain rule as it was written over one weight list per point (before the flat
    /// rows), kept here as the reference the flat loops must match bit for bit.
    fn nested_reference(rows: &[Vec<(usize, f64)>], local: &LocalEval) -> (Vec<f64>, Vec<f64>) {
        let mut nodes: Vec<usize> = rows.iter().flatten().map(|&(n, _)| n).collect();
        nodes.sort_unstable();
        nodes.dedup();
        let points: Vec<Vec<(usize, f64)>> = rows
            .iter()
            .map(|r| {
                r.iter()
                    .map(|&(n, w)| (nodes.binary_search(&n).unwrap(), w))
                    .collect()
            })
            .collect();
        let (np, nn) = (2 * points.len(), 2 * nodes.len());
        let mut grad = vec![0.0; nn];
        for (k, row) in points.iter().enumerate() {
            for &(a, w) in row {
                grad[2 * a] += w * local.gradient[2 * k];
                grad[2 * a + 1] += w * local.gradient[2 * k + 1];
            }
        }
        let mut t = vec![0.0; np * nn];
        for r in 0..np {
            for (l, row) in points.iter().enumerate() {
                for &(b, w) in row {
                    for d in 0..2 {
                        t[r * nn + 2 * b + d] += local.hessian[r * np + 2 * l + d] * w;
                    }
                }
            }
        }
        let mut hess = vec![0.0; nn * nn];
        for (k, row) in points.iter().enumerate() {
            for &(a, w) in row {
                for c in 0..2 {
                    for d in 0..nn {
                        hess[(2 * a + c) * nn + d] += w * t[(2 * k + c) * nn + d];
                    }
                }
            }
        }
        (grad, hess)
    }

    #[test]
    fn flat_rows_scatter_exactly_as_the_nested_lists_did() {
        // Deterministic "random" values: a linear congruential sequence in (-1, 1).
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        // Shared nodes, rows of one to four weights, a node repeated across rows, a
        // weight of one, and nodes given out of order.
        let rows = vec![
            vec![(7, 1.0 / 3.0), (2, 1.0 / 3.0), (9, 1.0 / 3.0)],
            vec![(2, 0.25), (4, 0.5), (9, 0.25)],
            vec![(11, 1.0)],
            vec![(4, 0.1), (7, 0.2), (11, 0.3), (3, 0.4)],
        ];
        let s = Stencil::new(&rows).unwrap();
        assert_eq!(s.n_points(), 4);
        assert_eq!(s.nodes(), &[2, 3, 4, 7, 9, 11]);
        let mut local = LocalEval::default();
        local.reset(4);
        local.gradient.iter_mut().for_each(|g| *g = next());
        local.hessian.iter_mut().for_each(|h| *h = next());
        let (g_ref, h_ref) = nested_reference(&rows, &local);
        let (mut g, mut h, mut work) = (Vec::new(), Vec::new(), vec![5.0; 3]);
        s.scatter_with(&local, &mut g, &mut h, &mut work);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&g), bits(&g_ref));
        assert_eq!(bits(&h), bits(&h_ref));
        // The gather through the flat rows: each point its weighted sum, in row order.
        let x: Vec<Vector2<f64>> = (0..12).map(|_| Vector2::new(next(), next())).collect();
        let mut pts = Vec::new();
        s.gather(&x, &mut pts);
        for (p, row) in pts.iter().zip(&rows) {
            let want = row.iter().map(|&(n, w)| x[n] * w).sum::<Vector2<f64>>();
            assert_eq!(
                (p.x.to_bits(), p.y.to_bits()),
                (want.x.to_bits(), want.y.to_bits())
            );
        }
    }

    /// The node-level Hessian over all components and over every other one, from
    /// `free_hessian` against `scatter_with`'s, bit for bit: direct stencils (weights
    /// one and not one, a node repeated across points), interpolated ones (a vertex bar's
    /// and an area cell's shape), and rows of one to four weights with an empty row.
    #[test]
    fn free_hessians_are_the_scattered_hessian_bit_for_bit() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let third = 1.0 / 3.0;
        let stencils: Vec<Vec<Vec<(usize, f64)>>> = vec![
            vec![vec![(5, 1.0)], vec![(2, 1.0)]],
            vec![vec![(4, 0.7)], vec![(1, -1.3)], vec![(9, 2.0)]],
            vec![vec![(3, 1.0)], vec![(3, 0.5)]],
            vec![vec![], vec![(1, 2.0)], vec![(0, 1.0)]],
            vec![
                vec![(0, third), (1, third), (2, third)],
                vec![(1, third), (2, third), (3, third)],
            ],
            (0..6)
                .map(|k| vec![(6, third), (k, third), ((k + 1) % 6, third)])
                .collect(),
            vec![
                vec![(7, 0.25), (2, 0.75)],
                vec![],
                vec![(2, 0.1), (4, 0.2), (11, 0.3), (3, 0.4)],
                vec![(11, 1.0)],
            ],
        ];
        for rows in &stencils {
            let s = Stencil::new(rows).unwrap();
            let mut local = LocalEval::default();
            local.reset(s.n_points());
            local.gradient.iter_mut().for_each(|g| *g = next());
            // Signed zeros among the values, as a bar's −k block has.
            for (i, h) in local.hessian.iter_mut().enumerate() {
                *h = if i % 5 == 0 { -0.0 } else { next() };
            }
            let (mut g, mut h, mut work) = (Vec::new(), Vec::new(), Vec::new());
            s.scatter_with(&local, &mut g, &mut h, &mut work);
            let nn = 2 * s.nodes().len();
            // Every component, and every other one (what fixed components leave).
            for free in [(0..nn).collect::<Vec<_>>(), (0..nn).step_by(2).collect()] {
                let f = free.len();
                let mut out = vec![f64::NAN; f * f];
                s.free_hessian(&local, free.iter().copied(), &mut vec![1.0; 2], &mut out);
                for (r, &i) in free.iter().enumerate() {
                    for (c, &j) in free.iter().enumerate() {
                        let want = h[i * nn + j].to_bits();
                        assert_eq!(out[r * f + c].to_bits(), want, "{rows:?}: ({i}, {j})");
                    }
                }
            }
        }
    }

    #[test]
    fn a_stencil_without_points_scatters_nothing() {
        let s = Stencil::new(&[]).unwrap();
        assert_eq!(s.n_points(), 0);
        let mut local = LocalEval::default();
        local.reset(0);
        let (mut g, mut h, mut work) = (vec![1.0], vec![1.0], Vec::new());
        s.scatter_with(&local, &mut g, &mut h, &mut work);
        assert!(g.is_empty() && h.is_empty());
    }
}
