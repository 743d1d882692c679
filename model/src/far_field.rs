//! The far field (`boundary.outer = "far_field"`, docs/MODEL.md §2b): the tissue beyond the
//! patch, as one viscoelastic support per outer node that replaces the clamp at ablation.
//!
//! The exterior r > R of a sheet with shear modulus μ answers a radial (or rigid
//! tangential) displacement u of its rim by the traction 2μ u/R, so a rim node with a
//! share Δs of the rim gets the stiffness 2μ Δs/R. μ is measured on the patch itself, by
//! an affine shear at Δt = 0, and split into the part that relaxes (a bar's stretch, at
//! the rate γ(1 + ε_c) at which Eq (10) returns its strain to ε_c) and the part that does
//! not (a bar's tension turning with it, which the homeostatic tension keeps; the cells'
//! area pressure). The nodal network holds the outer cell centres, the vertex network and
//! the cells the outer boundary vertices. Each support also carries the constant load the
//! clamp exerted at ablation, so that attaching it keeps the equilibrium.

use super::build::VertexKey;
use super::geometry::LoopKind;
use super::law::BarLaw;
use super::{BoundaryId, FarFieldLoad, FarFieldModuliFrom, FarFieldRim, ModelError, Tissue};
use crate::assembly::{ElementSet, Group};
use crate::elements::{AreaCell, Bar, Element, MaxwellSupport, Stencil, SupportBranch, Vector2};
use crate::materials::Material;
use crate::nodal::{nodal_gradient, second_variation};

/// Which outer DOF node a support holds; stable across rebuilds after ablation.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub enum SupportKey {
    Centre(usize),
    Free(BoundaryId),
}

/// The shear modulus of one network of the patch, split by what relaxes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Modulus {
    /// The part a bar's stretch carries, which relaxes at `rate`.
    pub relaxing: f64,
    /// The part that stays: tension turning with its bar, and area pressure.
    pub persistent: f64,
    /// 1/s.
    pub rate: f64,
}

/// The far field's moduli, measured on the intact patch before ablation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FarFieldModuli {
    /// Acts on the outer cell centres.
    pub nodal: Modulus,
    /// Acts on the outer boundary vertices (vertex bars and cells).
    pub vertex: Modulus,
}

/// The two independent shears of the plane, each with E:E = 2.
const SHEARS: [[[f64; 2]; 2]; 2] = [[[1.0, 0.0], [0.0, -1.0]], [[0.0, 1.0], [1.0, 0.0]]];

fn apply(e: &[[f64; 2]; 2], p: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(e[0][0] * p.x + e[0][1] * p.y, e[1][0] * p.x + e[1][1] * p.y)
}

/// Σ over the bars of (T/l)(|Δu|² − (n·Δu)²): the second variation of a bar whose tension
/// stays T while it turns, along the affine field of `e`.
fn turning_variation<M: Material>(
    group: &Group<Bar<M>>,
    x: &[Vector2<f64>],
    e: &[[f64; 2]; 2],
) -> Result<f64, ModelError> {
    let mut total = 0.0;
    for (i, bar) in group.elements.iter().enumerate() {
        let p = group.points(i, x);
        // A curved bar turns with the chord between its ends.
        let (a, z) = bar.end_points(&p);
        let d = z - a;
        let (_, _, response) = bar.response(&p, 0.0)?;
        let l = d.norm();
        let tension = response.force;
        let du = apply(e, d);
        let axial = du.dot(&d) / l;
        total += tension / l * (du.norm_squared() - axial * axial);
    }
    Ok(total)
}

/// The patch's elements that the far field's moduli are measured on, each network's with
/// the total area they stand for.
struct Sample {
    nodal: Group<Bar<BarLaw>>,
    vertex: Group<Bar<BarLaw>>,
    cells: Group<AreaCell>,
    /// Areas that the nodal bars, the vertex bars and the cells stand for.
    areas: [f64; 3],
}

/// The elements of `group` for which `keep` gives the area each stands for.
fn subgroup<E: Element + Clone>(
    group: &Group<E>,
    keep: impl Fn(usize) -> Option<f64>,
) -> (Group<E>, f64) {
    let mut sub = Group::new();
    let mut area = 0.0;
    for i in 0..group.elements.len() {
        if let Some(a) = keep(i) {
            sub.push(group.elements[i].clone(), group.stencils[i].clone());
            area += a;
        }
    }
    (sub, area)
}

impl Tissue {
    /// The whole patch, over its cells' area.
    fn whole_patch(&self) -> Sample {
        let b = &self.system;
        let area = (0..b.cells.len()).map(|i| b.cell_area(i)).sum();
        Sample {
            nodal: b.nodal.clone(),
            vertex: b.vertex.clone(),
            cells: b.cells.clone(),
            areas: [area; 3],
        }
    }

    /// The patch's bulk: the elements whose stencils reach neither a boundary vertex nor
    /// a centre of the outer loop. A nodal bar, and the junction that crosses it, stands
    /// for a third of its two triangles; a cell for its own area. On a regular lattice
    /// every element so kept has the bulk's energy density, whatever the patch's size.
    fn bulk(&self) -> Result<Sample, ModelError> {
        let b = &self.system;
        let mut rim = vec![false; b.n_cells];
        for l in self.loops.iter().filter(|l| l.kind == LoopKind::Outer) {
            l.nodes.iter().for_each(|&n| rim[n] = true);
        }
        let inside = |s: &Stencil| s.nodes().iter().all(|&n| n < b.n_cells && !rim[n]);
        let tri_area = |t: &[usize; 3]| {
            let [p, q, r] = t.map(|n| self.centres[n]);
            0.5 * (q - p).perp(&(r - p)).abs()
        };
        let tris = self.mesh.triangles();
        let adjacency = self.mesh.adjacency()?;
        let edge_share = |i: usize, j: usize| match adjacency.edge_triangles(i, j) {
            Some((t, other)) => {
                (tri_area(&tris[t]) + other.map_or(0.0, |o| tri_area(&tris[o]))) / 3.0
            }
            None => 0.0,
        };
        let (nodal, a_nodal) = subgroup(&b.nodal, |k| {
            let (i, j) = b.nodal_keys[k];
            inside(&b.nodal.stencils[k]).then(|| edge_share(i, j))
        });
        let (vertex, a_vertex) = subgroup(&b.vertex, |k| match b.vertex_keys[k] {
            (VertexKey::Tri(p), VertexKey::Tri(q)) if inside(&b.vertex.stencils[k]) => {
                Some((tri_area(&p) + tri_area(&q)) / 3.0)
            }
            _ => None,
        });
        let (cells, a_cells) = subgroup(&b.cells, |i| {
            inside(&b.cells.stencils[i]).then(|| b.cell_area(i))
        });
        let areas = [a_nodal, a_vertex, a_cells];
        if areas.iter().any(|&a| a <= 0.0) {
            return Err(ModelError::Geometry(format!(
                "boundary.far_field_moduli = \"bulk\" needs cells away from the rim, and the \
                 patch of {} cells has none (\"patch\" measures on the whole patch)",
                b.n_cells
            )));
        }
        Ok(Sample {
            nodal,
            vertex,
            cells,
            areas,
        })
    }

    /// The patch's shear moduli by an affine shear at Δt = 0 (mean of the two shears), on
    /// the part of the patch `boundary.far_field_moduli` names.
    pub fn far_field_moduli(&self) -> Result<FarFieldModuli, ModelError> {
        let b = &self.system;
        let sample = match self.params.boundary.far_field_moduli {
            FarFieldModuliFrom::Bulk => self.bulk()?,
            FarFieldModuliFrom::Patch => self.whole_patch(),
        };
        let p = &self.params.material;
        let mut m = FarFieldModuli {
            nodal: Modulus {
                rate: p.gamma_d * (1.0 + p.eps_d),
                ..Modulus::default()
            },
            vertex: Modulus {
                rate: p.gamma_v * (1.0 + p.eps_v),
                ..Modulus::default()
            },
        };
        // w = μ E:E per unit area, and ½ uᵀHu = w·area: μ = uᵀHu / (2 · 2 · area) per
        // shear, averaged over the two.
        let [nodal, vertex, cells] = sample.areas.map(|a| 1.0 / (4.0 * a * SHEARS.len() as f64));
        for e in &SHEARS {
            let u: Vec<Vector2<f64>> = b.x.iter().map(|&q| apply(e, q)).collect();
            let var = |g: &dyn ElementSet| second_variation(&[g], &b.x, 0.0, &u);
            let turning_d = turning_variation(&sample.nodal, &b.x, e)?;
            let turning_v = turning_variation(&sample.vertex, &b.x, e)?;
            m.nodal.relaxing += (var(&sample.nodal)? - turning_d) * nodal;
            m.nodal.persistent += turning_d * nodal;
            m.vertex.relaxing += (var(&sample.vertex)? - turning_v) * vertex;
            m.vertex.persistent += turning_v * vertex + var(&sample.cells)? * cells;
        }
        // A stress-free patch (the initial tissue, checked by `run --check`) has no turning
        // part: it sums to zero up to round-off, which counts as zero. Anything below that
        // would make the far field pull the rim outwards, and is refused.
        let roundoff = 1e-9 * (m.nodal.relaxing.abs() + m.vertex.relaxing.abs());
        for (name, value) in [
            ("nodal relaxing", &mut m.nodal.relaxing),
            ("nodal persistent", &mut m.nodal.persistent),
            ("vertex relaxing", &mut m.vertex.relaxing),
            ("vertex persistent", &mut m.vertex.persistent),
        ] {
            if !(value.is_finite() && *value >= -roundoff) {
                return Err(ModelError::Geometry(format!(
                    "the far field needs a stable patch: its {name} shear modulus is {value}"
                )));
            }
            *value = value.max(0.0);
        }
        Ok(m)
    }

    /// Replaces the clamp of the outer boundary by the far-field supports, each loaded
    /// with the clamp's reaction at the current state (Δt = 0).
    pub(crate) fn attach_far_field(&mut self, m: &FarFieldModuli) -> Result<(), ModelError> {
        let b = &self.system;
        let outer = self
            .loops
            .iter()
            .find(|l| l.kind == LoopKind::Outer)
            .ok_or_else(|| ModelError::Geometry("the far field needs an outer boundary".into()))?;
        let gradient = nodal_gradient(&b.sets(), &b.x, 0.0)?;
        let centres: Vec<(SupportKey, usize)> = outer
            .nodes
            .iter()
            .map(|&n| (SupportKey::Centre(n), n))
            .collect();
        let vertices: Vec<(SupportKey, usize)> = outer
            .polygon()
            .iter()
            .map(|&id| (SupportKey::Free(id), b.node_of[&id]))
            .collect();
        let mut supports = std::collections::BTreeMap::new();
        for (rim, modulus) in [(&centres, &m.nodal), (&vertices, &m.vertex)] {
            let pts: Vec<Vector2<f64>> = rim.iter().map(|&(_, n)| b.x[n]).collect();
            let reaction: Vec<Vector2<f64>> = rim.iter().map(|&(_, n)| gradient[n]).collect();
            let loads = match self.params.boundary.far_field_load {
                FarFieldLoad::Reaction => reaction,
                FarFieldLoad::Traction => smooth_traction(&pts, &reaction),
            };
            let shares = rim_shares(&pts);
            let perimeter: f64 = shares.iter().sum();
            let radius = perimeter / std::f64::consts::TAU;
            for (k, &(key, node)) in rim.iter().enumerate() {
                let per_modulus = 2.0 * shares[k] / radius;
                let branch = |mu: f64, rate: f64| SupportBranch {
                    stiffness: mu * per_modulus,
                    rate,
                    anchor: b.x[node],
                };
                let branches = vec![
                    branch(modulus.relaxing, modulus.rate),
                    branch(modulus.persistent, 0.0),
                ];
                supports.insert(key, MaxwellSupport::new(branches, loads[k])?);
            }
        }
        self.far_field = supports;
        match self.params.boundary.far_field_rim {
            FarFieldRim::Free => {}
            FarFieldRim::Follow => self.rim_weights = self.rim_weights_now()?,
            FarFieldRim::Ghost => self.set_ghost_rim()?,
        }
        self.rebuild()
    }
}

/// Half the two rim segments at each point of a closed polygon: each point's share Δs.
fn rim_shares(pts: &[Vector2<f64>]) -> Vec<f64> {
    let n = pts.len();
    (0..n)
        .map(|k| {
            0.5 * ((pts[k] - pts[(k + n - 1) % n]).norm() + (pts[(k + 1) % n] - pts[k]).norm())
        })
        .collect()
}

/// Each point's outward normal times its share Δs of a closed polygon, ½ J(p₊ − p₋), J the
/// clockwise quarter turn for a counter-clockwise polygon; they sum to zero exactly.
fn rim_normals(pts: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let n = pts.len();
    let signed_area: f64 = (0..n).map(|k| pts[k].perp(&pts[(k + 1) % n])).sum::<f64>();
    let orientation = signed_area.signum();
    (0..n)
        .map(|k| {
            let chord = pts[(k + 1) % n] - pts[(k + n - 1) % n];
            0.5 * orientation * Vector2::new(chord.y, -chord.x)
        })
        .collect()
}

/// The uniform traction σ₀ n Δs whose virial Σ f·x about the rim's centroid equals that of
/// the clamp's `reaction` at the same points: the isotropic part of the stress the patch
/// carried at its rim, spread as the continuum beyond would carry it.
fn smooth_traction(pts: &[Vector2<f64>], reaction: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let centroid = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
    let normals = rim_normals(pts);
    let virial = |f: &[Vector2<f64>]| -> f64 {
        f.iter().zip(pts).map(|(f, p)| f.dot(&(p - centroid))).sum()
    };
    let sigma = virial(reaction) / virial(&normals);
    normals.iter().map(|n| sigma * n).collect()
}
