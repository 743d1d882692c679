//! What a series could have shown: for each candidate effect and each side of its "off"
//! value, the smallest magnitude whose signature in A(t) a claim would find with the
//! power [`POWER`], at the fitted base model.
//!
//! "No claim" is evidence against an effect only above that magnitude. An effect whose
//! every magnitude inside its bounds the base parameters absorb (the preferred-area rate
//! under the far field, docs/DATA_LOOP.md) is *not identifiable from A(t)* on this
//! series, and the loop says so instead of letting "none needed" read as "absent".
//!
//! The signature of magnitude m is what the base's refit cannot absorb of the effect:
//! |(I − P_b)(r(m) − r(off))|², r the weighted residual with the base parameters at their
//! optimum, P_b the projection onto the base Jacobian's columns (linearised absorption:
//! a nonlinear refit can absorb more, so the limit is a lower bound). It is evaluated at
//! [`GRID`] magnitudes evenly spaced on the effect's log scale up to its bound (one
//! simulation each), and the smallest detectable magnitude is interpolated between the
//! grid points with √signature linear in the magnitude (exact for a signature linear in
//! it).

use super::bootstrap::power;
use super::candidates::Candidate;
use super::optimise::{evaluate, FitResult, Objective, SimCache};
use super::verdict::column_basis;
use nalgebra::{DMatrix, DVector};

/// The power a claim must have for a magnitude to count as detectable.
pub const POWER: f64 = 0.8;

/// Magnitudes per side at which the signature is evaluated.
pub const GRID: usize = 4;

/// One side of one candidate's "off" value.
#[derive(Clone, Debug, PartialEq)]
pub struct SideLimit {
    /// The bound of the effect's range on this side.
    pub bound: f64,
    /// The signature (χ², noise units) at the bound.
    pub reach: f64,
    /// The smallest detectable magnitude's value (off + signed magnitude), or `None`
    /// when no magnitude up to the bound is.
    pub smallest: Option<f64>,
}

/// A candidate's detection limits, one per side of off its range has.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub name: String,
    pub sides: Vec<SideLimit>,
}

impl Detection {
    /// No magnitude inside the bounds is detectable on either side.
    pub fn identifiable(&self) -> bool {
        self.sides.iter().any(|s| s.smallest.is_some())
    }

    /// Whether a magnitude with value `v` would be detectable (on its side of off).
    pub fn detects(&self, off: f64, v: f64) -> bool {
        self.sides.iter().any(|s| {
            (s.bound - off).signum() == (v - off).signum()
                && s.smallest
                    .is_some_and(|m| (v - off).abs() >= (m - off).abs())
        })
    }
}

/// The non-centrality a claim needs for power `p`: the smallest λ with
/// [`power`](super::bootstrap::power)(λ, threshold, n) ≥ p (bisection).
pub fn required_signature(p: f64, threshold: f64, n: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while power(hi, threshold, n) < p {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if power(mid, threshold, n) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The smallest magnitude (distance from off) whose signature reaches `needed`, from
/// signatures at increasing magnitudes (`grid`: (magnitude, signature), first above 0),
/// with √signature linear in the magnitude between neighbours and 0 at off.
pub fn smallest_magnitude(grid: &[(f64, f64)], needed: f64) -> Option<f64> {
    let target = needed.sqrt();
    let mut prev = (0.0, 0.0);
    for &(m, s) in grid {
        let root = s.max(0.0).sqrt();
        if root >= target {
            let t = (target - prev.1) / (root - prev.1);
            return Some(prev.0 + t * (m - prev.0));
        }
        // A signature that falls with the magnitude (e.g. a saturating effect) keeps
        // the largest √signature seen as the floor of the next interval.
        if root > prev.1 {
            prev = (m, root);
        } else {
            prev.0 = m;
        }
    }
    None
}

/// The detection limits of every candidate at the base fit `base`, for a claim at
/// `threshold` (the calibrated one).
pub fn detection_limits(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    candidates: &[Candidate],
    threshold: f64,
) -> Vec<Detection> {
    let needed = required_signature(POWER, threshold, obj.n_obs());
    let q = column_basis(&base.jacobian_u);
    let r0 = DVector::from_column_slice(&base.best.residuals);
    candidates
        .iter()
        .map(|c| Detection {
            name: c.name.clone(),
            sides: sides(obj, cache, base, c, &q, &r0, needed),
        })
        .collect()
}

fn sides(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    cand: &Candidate,
    q: &DMatrix<f64>,
    r0: &DVector<f64>,
    needed: f64,
) -> Vec<SideLimit> {
    let mut specs = base.specs.clone();
    specs.extend(cand.params.iter().cloned());
    let p = &cand.params[0];
    let off = p.off_value();
    let u_off = p.to_u(off);
    let (a, b) = p.u_bounds();
    [a, b]
        .into_iter()
        .filter(|end| (end - u_off).abs() > 1e-12)
        .map(|end| {
            let grid: Vec<(f64, f64)> = (1..=GRID)
                .map(|k| {
                    let v = p.from_u(u_off + k as f64 / GRID as f64 * (end - u_off));
                    let mut values = base.values().to_vec();
                    values.push(v);
                    values.extend(cand.off_values()[1..].iter().copied());
                    let r = DVector::from_column_slice(
                        &evaluate(obj, cache, &specs, &values).residuals,
                    );
                    let d = r - r0;
                    (
                        (v - off).abs(),
                        (&d - q * (q.transpose() * &d)).norm_squared(),
                    )
                })
                .collect();
            let sign = (p.from_u(end) - off).signum();
            SideLimit {
                bound: p.from_u(end),
                reach: grid.last().map_or(0.0, |g| g.1),
                smallest: smallest_magnitude(&grid, needed).map(|m| off + sign * m),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_required_signature_gives_the_power_asked() {
        let (threshold, n) = (1.2, 40);
        let l = required_signature(0.8, threshold, n);
        assert!((power(l, threshold, n) - 0.8).abs() < 1e-9);
        // Normal approximation: √λ ≈ √(threshold + ln n) + z_0.8 (the far tail is tiny).
        let approx = ((threshold + (n as f64).ln()).sqrt() + 0.841_621).powi(2);
        assert!((l - approx).abs() < 0.05 * approx, "{l} {approx}");
    }

    #[test]
    fn the_smallest_magnitude_interpolates_a_linear_signature_exactly() {
        // Signature (2m)²: √s = 2m, so s = 9 is reached at m = 1.5.
        let grid: Vec<(f64, f64)> = [0.5, 1.0, 2.0, 4.0]
            .iter()
            .map(|&m| (m, 4.0 * m * m))
            .collect();
        let m = smallest_magnitude(&grid, 9.0).unwrap();
        assert!((m - 1.5).abs() < 1e-12, "{m}");
        // Below the first grid point, from off.
        assert!((smallest_magnitude(&grid, 0.25).unwrap() - 0.25).abs() < 1e-12);
        // Never reached inside the range: none.
        assert_eq!(smallest_magnitude(&grid, 65.0), None);
        // A saturating signature that first rises, dips and then crosses.
        let dip = [(1.0, 4.0), (2.0, 1.0), (3.0, 16.0)];
        let m = smallest_magnitude(&dip, 9.0).unwrap();
        assert!(m > 2.0 && m < 3.0, "{m}");
    }

    #[test]
    fn detection_reads_each_side_of_off() {
        let d = Detection {
            name: "area".into(),
            sides: vec![
                SideLimit {
                    bound: -3e-4,
                    reach: 12.0,
                    smallest: Some(-2.5e-4),
                },
                SideLimit {
                    bound: 3e-4,
                    reach: 3.0,
                    smallest: None,
                },
            ],
        };
        assert!(d.identifiable());
        assert!(d.detects(0.0, -2.8e-4) && !d.detects(0.0, -1e-4));
        assert!(!d.detects(0.0, 2.9e-4));
    }
}
