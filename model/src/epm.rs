//! Equilibrium-preserving mapping: rest lengths for bars created by a topology change.
//!
//! The paper defers to its reference [26], which is not available; this is our design
//! (docs/MODEL.md, "Equilibrium-preserving mapping"). New bars start stress-free; their
//! tensions t_b then enter the nodal residual linearly, R(t) = R₀ + G t with G_b = ∂l_b/∂u.
//! We pick t minimising ‖R₀ + G t‖² + μ‖t − t̂‖², where t̂ is the tension the bar would
//! carry in the homeostatic state (ε = ε_c) and μ a small regulariser that keeps the
//! problem well posed when new bars act along dependent directions. Each tension is turned
//! into a rest length by the material (instantaneous response, Δt = 0); a tension out of
//! the law's reach leaves the bar stress-free and is counted.

use super::build::TissueSystem;
use super::ModelError;
use crate::assembly::Group;
use crate::dofs::DofMap;
use crate::elements::{Bar, Element, LocalEval, Stencil, Vector2};
use crate::materials::Material;
use nalgebra::{DMatrix, DVector};
use std::collections::BTreeMap;

/// What the mapping did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpmReport {
    pub bars: usize,
    /// ‖R − R_ref‖₂ over the free DOFs with the new bars stress-free, and after the
    /// mapping: the norm the mapping minimises (R_ref the reference residual of [`map`],
    /// zero without one).
    pub residual_stress_free: f64,
    pub residual_mapped: f64,
    /// Bars whose tension could not be reached and stay stress-free.
    pub unreachable: usize,
}

impl EpmReport {
    /// Adds a later mapping's counts to these, keeping the worst residuals.
    pub fn add(&mut self, e: &EpmReport) {
        self.bars += e.bars;
        self.unreachable += e.unreachable;
        self.residual_stress_free = self.residual_stress_free.max(e.residual_stress_free);
        self.residual_mapped = self.residual_mapped.max(e.residual_mapped);
    }
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// One new bar as the mapping sees it: its length, the tensions its law gives for it, and
/// the equation-space gradient of its length.
pub struct Column {
    pub length: f64,
    /// t̂: the tension of the law's steady state at this length (0 if it has none).
    pub homeostatic: f64,
    /// The most compressive tension the mapping may give, just inside the law's reach.
    pub min_force: f64,
    /// (equation, ∂l/∂u) over the bar's free components.
    pub gradient: Vec<(usize, f64)>,
}

/// The new bars of one group of bars with law `M`: the mapping reads them through the
/// `Material` methods `homeostatic_force`, `min_force` and `state_for_force` alone, so
/// any bar group (any law) can be mapped.
pub struct NewBars<'a, M: Material> {
    pub group: &'a mut Group<Bar<M>>,
    /// Indices of the new bars in `group`.
    pub new: &'a [usize],
}

/// What the mapping needs of a group with new bars, whatever its law.
pub trait MappedBars {
    /// The columns of the new bars, in the order of their indices.
    fn columns(&self, x: &[Vector2<f64>], dofs: &DofMap) -> Vec<Column>;
    /// Gives each new bar the state that carries `tensions[j]` at its length
    /// `columns[j].length`; returns how many tensions were out of the law's reach (those
    /// bars keep their state).
    fn set_tensions(&mut self, columns: &[Column], tensions: &[f64]) -> usize;
}

impl<M: Material> MappedBars for NewBars<'_, M> {
    fn columns(&self, x: &[Vector2<f64>], dofs: &DofMap) -> Vec<Column> {
        self.new
            .iter()
            .map(|&i| {
                let (bar, stencil) = (&self.group.elements[i], &self.group.stencils[i]);
                let pts = self.group.points(i, x);
                let length = bar.length_at(&pts);
                Column {
                    length,
                    homeostatic: bar.material.homeostatic_force(length).unwrap_or(0.0),
                    min_force: (1.0 - 1e-9) * bar.material.min_force(length),
                    gradient: length_gradient(x, dofs, bar, stencil),
                }
            })
            .collect()
    }

    fn set_tensions(&mut self, columns: &[Column], tensions: &[f64]) -> usize {
        let mut unreachable = 0;
        for ((&i, c), &t) in self.new.iter().zip(columns).zip(tensions) {
            let bar = &mut self.group.elements[i];
            match bar.material.state_for_force(c.length, t) {
                Some(s) => bar.state = s,
                None => unreachable += 1,
            }
        }
        unreachable
    }
}

/// Equation-space gradient of the length of a bar with stencil `stencil`.
fn length_gradient<M: Material>(
    x: &[Vector2<f64>],
    dofs: &DofMap,
    bar: &Bar<M>,
    stencil: &Stencil,
) -> Vec<(usize, f64)> {
    let mut pts = Vec::new();
    stencil.gather(x, &mut pts);
    let mut local = LocalEval::default();
    local.reset(bar.n_points());
    match bar.length(&pts) {
        Ok((_, gradient, _)) => local.gradient.copy_from_slice(&gradient),
        // A bar of zero length has no direction: NaN, which the mapping's solve reports.
        Err(_) => local.gradient.fill(f64::NAN),
    }
    let (mut g, mut h) = (Vec::new(), Vec::new());
    local.hessian.fill(0.0);
    stencil.scatter(&local, &mut g, &mut h);
    stencil
        .nodes()
        .iter()
        .enumerate()
        .flat_map(|(a, &node)| (0..2).map(move |c| (a, node, c)))
        .filter_map(|(a, node, c)| dofs.equation(node, c).map(|e| (e, g[2 * a + c])))
        .collect()
}

/// Residual at dt = 0 over the free DOFs.
pub(crate) fn residual(built: &mut TissueSystem) -> Result<Vec<f64>, ModelError> {
    let mut r = vec![0.0; built.assembler.dofs().n_free()];
    let x = built.x.clone();
    let (assembler, sets) = built.split();
    assembler.residual(&sets, &x, 0.0, &mut r)?;
    Ok(r)
}

/// Maps the new bars of every group in `groups`, at positions `x` with residual `r0`
/// (stress-free new bars): the tensions minimising ‖R₀ + G t‖² + μ‖t − t̂‖² with
/// t ≥ t_min, each set through its law. Returns (new bars, unreachable tensions).
pub fn map_groups(
    groups: &mut [&mut dyn MappedBars],
    x: &[Vector2<f64>],
    dofs: &DofMap,
    r0: &[f64],
) -> Result<(usize, usize), ModelError> {
    let columns: Vec<Vec<Column>> = groups.iter().map(|g| g.columns(x, dofs)).collect();
    let all: Vec<&Column> = columns.iter().flatten().collect();
    let Some(t) = tensions(&all, r0)? else {
        return Ok((all.len(), 0));
    };
    let mut unreachable = 0;
    let mut first = 0;
    for (g, cols) in groups.iter_mut().zip(&columns) {
        unreachable += g.set_tensions(cols, &t.as_slice()[first..first + cols.len()]);
        first += cols.len();
    }
    Ok((all.len(), unreachable))
}

/// The least-squares tensions of the columns (module documentation), or `None` when the
/// new bars touch no free component.
fn tensions(cols: &[&Column], r0: &[f64]) -> Result<Option<DVector<f64>>, ModelError> {
    let mut rows: BTreeMap<usize, usize> = BTreeMap::new();
    for c in cols {
        for &(e, _) in &c.gradient {
            let n = rows.len();
            rows.entry(e).or_insert(n);
        }
    }
    let (m, n) = (rows.len(), cols.len());
    if m == 0 {
        return Ok(None);
    }
    let mut g = DMatrix::<f64>::zeros(m, n);
    for (j, c) in cols.iter().enumerate() {
        for &(e, v) in &c.gradient {
            g[(rows[&e], j)] += v;
        }
    }
    let mut r_local = DVector::<f64>::zeros(m);
    for (&e, &row) in &rows {
        r_local[row] = r0[e];
    }
    let t_hat = DVector::from_iterator(n, cols.iter().map(|c| c.homeostatic));
    let gtg = g.transpose() * &g;
    let mu = 1e-4 * (gtg.trace() / n as f64).max(f64::MIN_POSITIVE);
    let gtr = g.transpose() * r_local;
    let t_min: Vec<f64> = cols.iter().map(|c| c.min_force).collect();
    active_set(&gtg, &gtr, &t_hat, &t_min, mu).map(Some)
}

/// Active set for the reachable range t ≥ t_min (the largest compression each law can
/// carry): solve on the free bars, pin the violating ones just inside their bound.
fn active_set(
    gtg: &DMatrix<f64>,
    gtr: &DVector<f64>,
    t_hat: &DVector<f64>,
    t_min: &[f64],
    mu: f64,
) -> Result<DVector<f64>, ModelError> {
    let n = t_min.len();
    let mut pinned = vec![false; n];
    let mut t = DVector::<f64>::zeros(n);
    for _ in 0..=n {
        for j in 0..n {
            t[j] = if pinned[j] { t_min[j] } else { 0.0 };
        }
        let idx: Vec<usize> = (0..n).filter(|&j| !pinned[j]).collect();
        if idx.is_empty() {
            break;
        }
        let fixed = gtg * &t;
        let k = idx.len();
        let lhs = DMatrix::from_fn(k, k, |a, b| {
            gtg[(idx[a], idx[b])] + if a == b { mu } else { 0.0 }
        });
        let rhs = DVector::from_fn(k, |a, _| -gtr[idx[a]] - fixed[idx[a]] + mu * t_hat[idx[a]]);
        let sol = lhs
            .cholesky()
            .map(|ch| ch.solve(&rhs))
            .ok_or_else(|| ModelError::Geometry("EPM normal equations are singular".into()))?;
        let mut changed = false;
        for (a, &j) in idx.iter().enumerate() {
            if sol[a] < t_min[j] {
                pinned[j] = true;
                changed = true;
            } else {
                t[j] = sol[a];
            }
        }
        if !changed {
            break;
        }
    }
    Ok(t)
}

/// Sets the states of the tissue's new bars, `built.new_nodal` and `built.new_vertex`, so
/// that the residual is as near as they can bring it to `reference` (the residual before
/// the change, where the state is not an equilibrium; none: zero, equilibrium kept).
pub fn map(built: &mut TissueSystem, reference: Option<&[f64]>) -> Result<EpmReport, ModelError> {
    let mut r0 = residual(built)?;
    if let Some(reference) = reference {
        if reference.len() != r0.len() {
            return Err(ModelError::Geometry(format!(
                "EPM: the reference residual has {} entries, the tissue {} free unknowns",
                reference.len(),
                r0.len()
            )));
        }
        // Equal lengths suffice: a flip changes only interior edges, so the DOF layout
        // (cell centres, then each loop's boundary vertices) is the one the reference has.
        r0.iter_mut().zip(reference).for_each(|(r, q)| *r -= q);
    }
    let mut report = EpmReport {
        bars: built.new_nodal.len() + built.new_vertex.len(),
        residual_stress_free: norm2(&r0),
        residual_mapped: norm2(&r0),
        unreachable: 0,
    };
    if report.bars == 0 {
        return Ok(report);
    }
    let mut nodal = NewBars {
        group: &mut built.nodal,
        new: &built.new_nodal,
    };
    let mut vertex = NewBars {
        group: &mut built.vertex,
        new: &built.new_vertex,
    };
    let dofs = built.assembler.dofs();
    let (_, unreachable) = map_groups(&mut [&mut nodal, &mut vertex], &built.x, dofs, &r0)?;
    report.unreachable = unreachable;
    let mut mapped = residual(built)?;
    if let Some(reference) = reference {
        mapped.iter_mut().zip(reference).for_each(|(r, q)| *r -= q);
    }
    report.residual_mapped = norm2(&mapped);
    Ok(report)
}
