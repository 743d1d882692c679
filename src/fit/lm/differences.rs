//! Difference Jacobians of [`super`]: forward or central, with the scale's fixed step or
//! steps from the data's resolution ([`super::LmOptions::resolution`]).

use super::{chi2, Bounds};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Forward differences at `u` (stepping inwards at an upper bound), columns in parallel.
pub fn jacobian<F>(f: &F, b: &Bounds, u: &[f64], r: &[f64]) -> DMatrix<f64>
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    let fixed = Steps {
        h: b.step.clone(),
        resolution: None,
    };
    differences(f, b, &fixed, u, r, false, f64::INFINITY).jac
}

/// A point evaluated on the way (a difference Jacobian's shifted point) and its
/// residuals.
pub(super) type Evaluated = (Vec<f64>, Vec<f64>);

/// The difference step of each u, and the rule that adapts it
/// ([`LmOptions::resolution`]).
#[derive(Clone, Debug)]
pub(super) struct Steps {
    pub(super) h: Vec<f64>,
    pub(super) resolution: Option<f64>,
}

/// The step in u that moves the weighted residuals by `c` in norm along a column of norm
/// `norm`, within [1 %, 100 %] of the scale's step `cap`: the parameter's resolution by
/// the data. A smaller step measures the same slope where the residual is linear over
/// a standard error, and a larger one measures curvature that the fit's linear model
/// does not have (a column of no effect keeps the cap).
pub fn resolved_step(c: f64, norm: f64, cap: f64) -> f64 {
    if norm > 0.0 && norm.is_finite() {
        (c / norm).clamp(0.01 * cap, cap)
    } else {
        cap
    }
}

/// A difference Jacobian, the points it evaluated and the steps for the next one.
pub(super) struct Differences {
    pub(super) jac: DMatrix<f64>,
    pub(super) better: Option<Evaluated>,
    pub(super) steps: Vec<f64>,
    pub(super) evaluations: usize,
}

/// One column by forward or, where both sides are inside the box and `central`, central
/// differences with step `h`, and the points evaluated.
fn column<F>(
    f: &F,
    b: &Bounds,
    u: &[f64],
    r: &[f64],
    j: usize,
    h: f64,
    central: bool,
) -> (Vec<f64>, Vec<Evaluated>)
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    let shifted = |h: f64| {
        let mut up = u.to_vec();
        up[j] += h;
        let rr = f(&up);
        (up, rr)
    };
    let fits_up = u[j] + h <= b.hi[j];
    if central && fits_up && u[j] - h >= b.lo[j] {
        let (p, m) = (shifted(h), shifted(-h));
        let col = p.1.iter().zip(&m.1).map(|(a, c)| (a - c) / (2.0 * h));
        return (col.collect(), vec![p, m]);
    }
    let h = if fits_up { h } else { -h };
    let p = shifted(h);
    let col = p.1.iter().zip(r).map(|(a, c)| (a - c) / h).collect();
    (col, vec![p])
}

/// Forward or, where both sides are inside the box, central differences; and the
/// shifted point of lowest χ² if it is more than `min_gain` below χ² at `u` (a smooth χ²
/// gives gains of order gradient × step, which `min_gain` keeps from stepping along the
/// axes near an optimum; but χ² is not smooth everywhere:
/// a remodelling event that moves with the parameters makes it jump, and a shifted point
/// can be far lower than any damped step finds). With a resolution rule, a column whose
/// resolved step is below half the step it was measured with is measured again at it
/// (at most twice).
pub(super) fn differences<F>(
    f: &F,
    b: &Bounds,
    steps: &Steps,
    u: &[f64],
    r: &[f64],
    central: bool,
    min_gain: f64,
) -> Differences
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    let cols: Vec<(Vec<f64>, Vec<Evaluated>, f64)> = (0..u.len())
        .into_par_iter()
        .map(|j| {
            let mut h = steps.h[j];
            let (mut col, mut pts) = column(f, b, u, r, j, h, central);
            let Some(c) = steps.resolution else {
                return (col, pts, h);
            };
            for pass in 0..3 {
                let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
                let want = resolved_step(c, norm, b.step[j]);
                if pass == 2 || want >= 0.5 * h {
                    return (col, pts, want);
                }
                h = want;
                let (c2, p2) = column(f, b, u, r, j, h, central);
                col = c2;
                pts.extend(p2);
            }
            unreachable!("the loop returns on its last pass")
        })
        .collect();
    let jac = DMatrix::from_fn(r.len(), u.len(), |i, j| cols[j].0[i]);
    let here = chi2(r);
    let steps = cols.iter().map(|c| c.2).collect();
    let evaluations = cols.iter().map(|c| c.1.len()).sum();
    // The first of equal χ² (columns in order): deterministic whatever the threads did.
    let better = cols
        .into_iter()
        .flat_map(|(_, pts, _)| pts)
        .filter(|(_, rr)| chi2(rr) < here - min_gain)
        .fold(None::<Evaluated>, |best, p| match best {
            Some(b) if chi2(&b.1) <= chi2(&p.1) => Some(b),
            _ => Some(p),
        });
    Differences {
        jac,
        better,
        steps,
        evaluations,
    }
}
