use crate::{Element, ElementError, LocalEval, Vector2};

/// How an element's local points are built from DOF nodes: p_k = Σ_a w_{ka} x_a.
///
/// This is the one place where the chain rule through the interpolation operator is done:
/// g_a = Σ_k w_{ka} ∂W/∂p_k and H_ab = Σ_kl w_{ka} ∂²W/∂p_k∂p_l w_{lb}.
#[derive(Clone, Debug, PartialEq)]
pub struct Stencil {
    nodes: Vec<usize>,
    /// For each local point, (index into `nodes`, weight).
    points: Vec<Vec<(usize, f64)>>,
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
        let points = rows
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(n, w)| (nodes.binary_search(&n).unwrap_or_default(), w))
                    .collect()
            })
            .collect();
        Self { nodes, points }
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
        self.points.len()
    }

    /// Local point positions from the global node positions.
    ///
    /// # Panics
    /// If a node is past the end of `x`, as slice indexing does: this is the inner loop of
    /// assembly, and [`crate::Stencil::energy`] and the core's assembler check the range
    /// once instead.
    pub fn gather(&self, x: &[Vector2<f64>], out: &mut Vec<Vector2<f64>>) {
        out.clear();
        out.extend(self.points.iter().map(|row| {
            row.iter()
                .map(|&(a, w)| x[self.nodes[a]] * w)
                .sum::<Vector2<f64>>()
        }));
    }

    /// Maps a local gradient to the stencil's nodes (length 2·nodes, overwritten).
    pub fn scatter_gradient(&self, local: &LocalEval, grad: &mut Vec<f64>) {
        grad.clear();
        grad.resize(2 * self.nodes.len(), 0.0);
        for (k, row) in self.points.iter().enumerate() {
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
        let np = 2 * self.points.len();
        let nn = 2 * self.nodes.len();
        self.scatter_gradient(local, grad);
        // T = H W (np × nn), then Wᵀ T.
        work.clear();
        work.resize(np * nn, 0.0);
        let t = work;
        for r in 0..np {
            for (l, row) in self.points.iter().enumerate() {
                for &(b, w) in row {
                    for d in 0..2 {
                        t[r * nn + 2 * b + d] += local.hessian[r * np + 2 * l + d] * w;
                    }
                }
            }
        }
        hess.clear();
        hess.resize(nn * nn, 0.0);
        for (k, row) in self.points.iter().enumerate() {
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
        // `nodes` is sorted: the last one is the largest.
        if let Some(&node) = self.nodes.last().filter(|&&n| n >= x.len()) {
            return Err(ElementError::NodeOutOfRange {
                node,
                n_nodes: x.len(),
            });
        }
        let mut pts = Vec::with_capacity(self.points.len());
        self.gather(x, &mut pts);
        element.energy(&pts, dt)
    }
}
