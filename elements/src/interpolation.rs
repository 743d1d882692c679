use crate::{ElementError, Stencil, Vector2};
use sprs::{CsMat, TriMat};

/// Where a local point of an element comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PointRef {
    /// A degree-of-freedom node itself: a cell centre x^i or a boundary vertex y_b.
    Node(usize),
    /// A vertex y^I = Σ_i N_i^I x_i, a row of the interpolation operator.
    Vertex(usize),
}

/// The interpolation operator N of Eq (2): rows are vertices, columns are DOF nodes (cell
/// centres and boundary vertices alike), so that y = N x. A barycentric vertex has three
/// entries 1/3; an independent boundary vertex is a row with a single 1.
#[derive(Clone, Debug)]
pub struct Interpolation {
    n: CsMat<f64>,
}

impl Interpolation {
    /// Builds N from one weight list per vertex. Weights need not sum to one, but every
    /// node index must be below `n_nodes`.
    pub fn new(n_nodes: usize, rows: &[Vec<(usize, f64)>]) -> Result<Self, ElementError> {
        let mut tri = TriMat::new((rows.len(), n_nodes));
        for (v, row) in rows.iter().enumerate() {
            for &(node, w) in row {
                if node >= n_nodes {
                    return Err(ElementError::BadReference(node));
                }
                if !w.is_finite() {
                    return Err(ElementError::InvalidParameter {
                        name: "interpolation weight",
                        value: w,
                        expect: "finite",
                    });
                }
                tri.add_triplet(v, node, w);
            }
        }
        Ok(Self { n: tri.to_csr() })
    }

    /// The barycentric operator, N_i^I = 1/3, for a list of triangles.
    pub fn barycentric(n_nodes: usize, triangles: &[[usize; 3]]) -> Result<Self, ElementError> {
        let rows: Vec<Vec<(usize, f64)>> = triangles
            .iter()
            .map(|t| t.iter().map(|&i| (i, 1.0 / 3.0)).collect())
            .collect();
        Self::new(n_nodes, &rows)
    }

    pub fn n_vertices(&self) -> usize {
        self.n.rows()
    }

    pub fn n_nodes(&self) -> usize {
        self.n.cols()
    }

    /// The sparse operator itself, for users who apply it in their own code.
    pub fn matrix(&self) -> &CsMat<f64> {
        &self.n
    }

    /// y = N x for every vertex.
    pub fn apply(&self, x: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        self.n
            .outer_iterator()
            .map(|row| row.iter().map(|(j, &w)| x[j] * w).sum())
            .collect()
    }

    /// Weights of one local point as a sum over DOF nodes.
    pub fn weights(&self, p: PointRef) -> Result<Vec<(usize, f64)>, ElementError> {
        match p {
            PointRef::Node(i) if i < self.n_nodes() => Ok(vec![(i, 1.0)]),
            PointRef::Vertex(v) if v < self.n_vertices() => Ok(self
                .n
                .outer_view(v)
                .map(|row| row.iter().map(|(j, &w)| (j, w)).collect())
                .unwrap_or_default()),
            PointRef::Node(i) | PointRef::Vertex(i) => Err(ElementError::BadReference(i)),
        }
    }

    /// The stencil of an element whose local points are `points`.
    pub fn stencil(&self, points: &[PointRef]) -> Result<Stencil, ElementError> {
        let rows = points
            .iter()
            .map(|&p| self.weights(p))
            .collect::<Result<Vec<_>, _>>()?;
        Stencil::new(&rows)
    }
}
