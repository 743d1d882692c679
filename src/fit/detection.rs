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
//!
//! The same grid says what the series *asks* of an effect ([`Alignment`]): a base
//! residual r_b = (I − P_b) r0 that is not noise is removed by an effect only as far as
//! its signature points against it; the linearised refit at magnitude m leaves
//! r_b + s(m), s(m) = (I − P_b)(r(m) − r(off)), so it removes
//! |r_b|² − |r_b + s(m)|² of χ², at most |r_b|² cos² with cos the angle between s and −r_b.

use super::bootstrap::power;
use super::candidates::Candidate;
use super::optimise::{evaluate, FitResult, Objective, SimCache};
use super::residual::{in_phase, PHASES};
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
    /// How this side's signature lies against the base residual.
    pub alignment: Alignment,
    /// The grid the limit is read from: (value, signature χ²) at each of the [`GRID`]
    /// magnitudes, in increasing magnitude.
    pub grid: Vec<(f64, f64)>,
}

impl SideLimit {
    /// One line of this side of candidate `name`: bound, smallest detectable value, the
    /// alignment with the residual (overall and by phase) and the most χ² it removes.
    pub fn line(&self, name: &str) -> String {
        format!(
            "{name} towards {:.3e}: smallest {:?}, cos {:.3} (by phase {:?}), best gain {:.3}",
            self.bound,
            self.smallest,
            self.alignment.cosine,
            self.alignment.by_phase,
            self.alignment.best_gain
        )
    }
}

/// How an effect's signature (one side of off) lies against the base fit's residual:
/// what of the residual's shape the effect could take, in the linearised refit.
#[derive(Clone, Debug, PartialEq)]
pub struct Alignment {
    /// cos of the angle between the signature at the grid's first magnitude (a quarter
    /// of the log range from off: the effect's direction as it leaves off, for a
    /// signature that keeps its shape) and −r_b: 1 removes the residual's shape, 0 is
    /// unrelated to it, < 0 adds to it.
    pub cosine: f64,
    /// The same cosine over each phase's frames ([`PHASES`]; 0 for a phase without
    /// frames or signature): where the effect goes the residual's way and where not.
    pub by_phase: Vec<f64>,
    /// The largest χ² the linearised refit removes at any grid magnitude of this side
    /// (≤ 0: every magnitude makes the fit worse).
    pub best_gain: f64,
    /// χ² of the base residual after the linearised refit, |r_b|²: what any effect
    /// could remove at most.
    pub residual_chi2: f64,
}

impl Alignment {
    /// From the base residual `rb` (the base Jacobian projected out), the signatures
    /// `signatures` at increasing magnitudes, and each frame's time [min].
    pub fn new(rb: &DVector<f64>, signatures: &[DVector<f64>], times_min: &[f64]) -> Self {
        let cos = |a: &DVector<f64>, b: &DVector<f64>, keep: &dyn Fn(usize) -> bool| {
            let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
            for i in (0..a.len()).filter(|&i| keep(i)) {
                ab += a[i] * b[i];
                aa += a[i] * a[i];
                bb += b[i] * b[i];
            }
            if aa > 0.0 && bb > 0.0 {
                ab / (aa * bb).sqrt()
            } else {
                0.0
            }
        };
        let wanted = -rb;
        let first = signatures.first().cloned().unwrap_or_else(|| rb * 0.0);
        let by_phase = PHASES
            .iter()
            .map(|&(_, a, b)| cos(&first, &wanted, &|i| in_phase(times_min[i], a, b)))
            .collect();
        let residual_chi2 = rb.norm_squared();
        Self {
            cosine: cos(&first, &wanted, &|_| true),
            by_phase,
            best_gain: signatures
                .iter()
                .map(|s| residual_chi2 - (rb + s).norm_squared())
                .fold(f64::NEG_INFINITY, f64::max),
            residual_chi2,
        }
    }

    /// The cos a signature needs for the linearised refit to remove `needed` of χ²
    /// from this residual (`None`: more than the whole residual).
    pub fn cosine_needed(&self, needed: f64) -> Option<f64> {
        (needed <= self.residual_chi2).then(|| (needed / self.residual_chi2).sqrt())
    }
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
    let times_min: Vec<f64> = obj.data.times_s[1..].iter().map(|t| t / 60.0).collect();
    let grid = Grid {
        q: &q,
        r0: &r0,
        rb: &r0 - &q * (q.transpose() * &r0),
        times_min: &times_min,
    };
    candidates
        .iter()
        .map(|c| Detection {
            name: c.name.clone(),
            sides: sides(obj, cache, base, c, &grid, needed),
        })
        .collect()
}

/// What every side's grid is measured against: the base Jacobian's orthonormal basis,
/// the base residual before and after it is projected out, and the frames' times.
struct Grid<'a> {
    q: &'a DMatrix<f64>,
    r0: &'a DVector<f64>,
    rb: DVector<f64>,
    times_min: &'a [f64],
}

fn sides(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    cand: &Candidate,
    g: &Grid,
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
            let signed: Vec<(f64, DVector<f64>)> = (1..=GRID)
                .map(|k| {
                    let v = p.from_u(u_off + k as f64 / GRID as f64 * (end - u_off));
                    let mut values = base.values().to_vec();
                    values.push(v);
                    values.extend(cand.off_values()[1..].iter().copied());
                    let r = DVector::from_column_slice(
                        &evaluate(obj, cache, &specs, &values).residuals,
                    );
                    let d = r - g.r0;
                    ((v - off).abs(), &d - g.q * (g.q.transpose() * &d))
                })
                .collect();
            let grid: Vec<(f64, f64)> =
                signed.iter().map(|(m, s)| (*m, s.norm_squared())).collect();
            let signatures: Vec<DVector<f64>> = signed.into_iter().map(|(_, s)| s).collect();
            let sign = (p.from_u(end) - off).signum();
            SideLimit {
                bound: p.from_u(end),
                reach: grid.last().map_or(0.0, |g| g.1),
                smallest: smallest_magnitude(&grid, needed).map(|m| off + sign * m),
                alignment: Alignment::new(&g.rb, &signatures, g.times_min),
                grid: grid.iter().map(|&(m, s)| (off + sign * m, s)).collect(),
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

    fn unrelated() -> Alignment {
        Alignment {
            cosine: 0.0,
            by_phase: vec![0.0; PHASES.len()],
            best_gain: 0.0,
            residual_chi2: 0.0,
        }
    }

    /// A residual that is +1 in the early closure and −1 in the late one (model above,
    /// then below the data), 4 frames each.
    fn two_phase_residual() -> (DVector<f64>, Vec<f64>) {
        let times = vec![10.0, 15.0, 20.0, 25.0, 35.0, 40.0, 45.0, 50.0];
        let r = DVector::from_fn(8, |i, _| if i < 4 { 1.0 } else { -1.0 });
        (r, times)
    }

    #[test]
    fn an_effect_shaped_like_the_residual_takes_it_and_others_do_not() {
        let (rb, times) = two_phase_residual();
        // The residual's own shape, reversed, at half and at full size: cos 1, the full
        // size removes all of it.
        let mirror = [&rb * -0.5, &rb * -1.0, &rb * -1.5];
        let a = Alignment::new(&rb, &mirror, &times);
        assert!((a.cosine - 1.0).abs() < 1e-12, "{a:?}");
        assert!((a.residual_chi2 - 8.0).abs() < 1e-12);
        assert!((a.best_gain - 8.0).abs() < 1e-12, "{a:?}");
        assert!((a.by_phase[1] - 1.0).abs() < 1e-12 && (a.by_phase[2] - 1.0).abs() < 1e-12);
        assert_eq!(a.by_phase[0], 0.0, "no recoil frames");
        // An effect that only lowers the model (right early, wrong late): cos 0 overall,
        // +1 and −1 by phase, and every magnitude makes the fit worse.
        let lower = [
            DVector::from_element(8, -0.5),
            DVector::from_element(8, -1.0),
        ];
        let b = Alignment::new(&rb, &lower, &times);
        assert!(b.cosine.abs() < 1e-12, "{b:?}");
        assert!((b.by_phase[1] - 1.0).abs() < 1e-12 && (b.by_phase[2] + 1.0).abs() < 1e-12);
        assert!((b.best_gain + 2.0).abs() < 1e-12, "{b:?}");
        // A partial match: a signature on the late frames only, cos 1/√2, removes at
        // most |r_b|²/2 = 4.
        let late = DVector::from_fn(8, |i, _| if i < 4 { 0.0 } else { 1.0 });
        let c = Alignment::new(
            &rb,
            &[
                late * 0.5,
                DVector::from_fn(8, |i, _| if i < 4 { 0.0 } else { 1.0 }),
            ],
            &times,
        );
        assert!((c.cosine - 0.5f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!((c.best_gain - 4.0).abs() < 1e-12, "{c:?}");
        assert!((c.cosine_needed(4.0).unwrap() - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(c.cosine_needed(9.0), None);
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
                    alignment: unrelated(),
                    grid: Vec::new(),
                },
                SideLimit {
                    bound: 3e-4,
                    reach: 3.0,
                    smallest: None,
                    alignment: unrelated(),
                    grid: Vec::new(),
                },
            ],
        };
        assert!(d.identifiable());
        assert!(d.detects(0.0, -2.8e-4) && !d.detects(0.0, -1e-4));
        assert!(!d.detects(0.0, 2.9e-4));
    }
}
