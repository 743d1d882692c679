//! The decision threshold of the loop, calibrated by a parametric bootstrap under the
//! fitted base model: replicate series = base prediction + noise of the stated σ, each
//! refitted with the base model and with every candidate, and the largest ΔBIC recorded.
//! A candidate is claimed only above the (1 − α) quantile of that null distribution, so
//! the rate of false claims of "explained" is at most α over the whole library.
//!
//! The refits of a replicate are Gauss–Newton in the Jacobian of the weighted residual
//! at the base optimum, extended by one column per candidate parameter at its "off" value
//! (one simulation per column) and with each parameter's one-sided bound kept (a rate or
//! a friction cannot go below off: for one parameter the null distribution of its Δχ² is
//! then half a χ²₁ and half 0, as the theory of a parameter on a boundary says; for
//! several, the exact one-sided least squares gives the corresponding mixture). That is exact for the
//! linearised model and costs no further simulation, so thousands of replicates give
//! the 95 % quantile to a fraction of a unit; `tests/data_loop.rs` checks the threshold
//! against full nonlinear refits of simulated replicates.

use super::candidates::Candidate;
use super::optimise::{evaluate, FitResult, Objective, SimCache};
use nalgebra::{DMatrix, DVector};

/// The calibrated threshold and how it was obtained.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// ΔBIC (base − candidate) a candidate must exceed to be claimed.
    pub threshold: f64,
    /// The bound on the rate of false claims it was set for.
    pub false_claim_rate: f64,
    pub replicates: usize,
    /// Per candidate: the share of null replicates in which it alone exceeds the
    /// threshold (its own false-claim rate).
    pub per_candidate_rate: Vec<f64>,
}

/// A deterministic normal generator (SplitMix64 and Box–Muller): the library has no
/// random-number dependency, and the calibration must be reproducible.
pub struct Gaussian(u64);

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // 53 random bits in (0, 1].
        ((z >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    pub fn sample(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// One candidate's directions in the linearised model, one per extra parameter.
struct Direction {
    /// Its Jacobian columns with the base directions projected out.
    w: Vec<DVector<f64>>,
    /// Per column: the parameter can only grow from off (off at the lower bound).
    one_sided: Vec<bool>,
}

impl Direction {
    /// Δχ² of the candidate's linearised refit to replicate noise `eps` (residual −ε).
    fn delta_chi2(&self, eps: &DVector<f64>) -> f64 {
        if let [w] = self.w.as_slice() {
            let ww = w.norm_squared();
            if ww <= 0.0 {
                return 0.0;
            }
            let p = w.dot(eps);
            // The refit moves by δ = −wᵀ(−ε)/wᵀw = p/ww in u; a one-sided effect cannot
            // move below off.
            return if self.one_sided[0] && p < 0.0 {
                0.0
            } else {
                p * p / ww
            };
        }
        // Several parameters: least squares with the one-sided ones kept ≥ 0. The
        // constrained optimum is the unconstrained one on its set of free columns, so
        // the best Δχ² over the subsets whose solution is feasible is exact.
        let m = self.w.len();
        (1..1usize << m)
            .filter_map(|set| self.subset_gain(set, eps))
            .fold(0.0, f64::max)
    }

    /// Δχ² = εᵀW c of the least-squares refit on the columns in `set` (bit mask), or
    /// `None` if a one-sided coefficient would go below off (or the columns are
    /// dependent).
    fn subset_gain(&self, set: usize, eps: &DVector<f64>) -> Option<f64> {
        let cols: Vec<usize> = (0..self.w.len()).filter(|j| set >> j & 1 == 1).collect();
        let w = DMatrix::from_columns(&cols.iter().map(|&j| self.w[j].clone()).collect::<Vec<_>>());
        let b = w.transpose() * eps;
        let c = (w.transpose() * &w).cholesky()?.solve(&b);
        if cols
            .iter()
            .zip(c.iter())
            .any(|(&j, &cj)| self.one_sided[j] && cj < 0.0)
        {
            return None;
        }
        Some(b.dot(&c))
    }

    fn extra(&self) -> usize {
        self.w.len()
    }
}

/// The candidate's Jacobian columns at the base optimum with the effect off, forward
/// differences (inwards from off), one per extra parameter (one simulation each), and
/// whether each parameter is one-sided.
fn candidate_columns(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    cand: &Candidate,
) -> (Vec<DVector<f64>>, Vec<bool>) {
    let mut specs = base.specs.clone();
    specs.extend(cand.params.iter().cloned());
    let off = cand.off_values();
    cand.params
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let (lo, _) = p.u_bounds();
            let u_off = p.to_u(p.off_value());
            let h = p.fd_step();
            let mut extra = off.clone();
            extra[j] = p.from_u(u_off + h);
            let values: Vec<f64> = base.values().iter().chain(&extra).copied().collect();
            let r = evaluate(obj, cache, &specs, &values).residuals;
            let col = DVector::from_iterator(
                r.len(),
                r.iter().zip(&base.best.residuals).map(|(a, b)| (a - b) / h),
            );
            (col, (u_off - lo).abs() < 1e-12)
        })
        .unzip()
}

/// Projects the columns of `basis` out of `v` (QR of the base Jacobian).
fn project_out(basis: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    if basis.ncols() == 0 {
        return v.clone();
    }
    let q = basis.clone().qr().q();
    v - &q * (q.transpose() * v)
}

/// Calibrates the threshold for the base fit `base` and `candidates` so that at most
/// `rate` of null replicates make any claim.
pub fn calibrate(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    candidates: &[Candidate],
    replicates: usize,
    rate: f64,
    seed: u64,
) -> Calibration {
    let n = base.best.residuals.len();
    let dirs: Vec<Direction> = candidates
        .iter()
        .map(|c| {
            let (cols, one_sided) = candidate_columns(obj, cache, base, c);
            Direction {
                w: cols
                    .iter()
                    .map(|col| project_out(&base.jacobian_u, col))
                    .collect(),
                one_sided,
            }
        })
        .collect();
    let ln_n = (n as f64).ln();
    let mut rng = Gaussian::new(seed);
    let per_replicate: Vec<Vec<f64>> = (0..replicates)
        .map(|_| {
            let eps = DVector::from_fn(n, |_, _| rng.sample());
            dirs.iter()
                .map(|d| d.delta_chi2(&eps) - d.extra() as f64 * ln_n)
                .collect()
        })
        .collect();
    let mut maxima: Vec<f64> = per_replicate
        .iter()
        .map(|r| r.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        .collect();
    maxima.sort_by(f64::total_cmp);
    // The smallest value exceeded by at most `rate` of the replicates; a claim also needs
    // BIC to favour the candidate at all.
    let k = ((1.0 - rate) * replicates as f64).ceil() as usize;
    let threshold = maxima
        .get(k.min(replicates.saturating_sub(1)))
        .copied()
        .unwrap_or(0.0)
        .max(0.0);
    let per_candidate_rate = (0..dirs.len())
        .map(|c| {
            per_replicate.iter().filter(|r| r[c] > threshold).count() as f64
                / replicates.max(1) as f64
        })
        .collect();
    Calibration {
        threshold,
        false_claim_rate: maxima.iter().filter(|&&m| m > threshold).count() as f64
            / replicates.max(1) as f64,
        replicates,
        per_candidate_rate,
    }
}

/// The standard normal distribution function (Abramowitz–Stegun 7.1.26 on erf, error
/// < 1.5e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    0.5 * (1.0 + erf.copysign(x))
}

/// Power of the claim for a one-parameter effect whose noise-free Δχ² is `lambda`: the
/// probability that χ²₁ with that non-centrality exceeds `threshold + ln n` (the ΔBIC
/// threshold in χ² units).
pub fn power(lambda: f64, threshold: f64, n: usize) -> f64 {
    let t = (threshold + (n as f64).ln()).max(0.0).sqrt();
    let s = lambda.max(0.0).sqrt();
    normal_cdf(s - t) + normal_cdf(-s - t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_moments() {
        let mut g = Gaussian::new(7);
        let x: Vec<f64> = (0..20000).map(|_| g.sample()).collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.03,
            "{mean} {var}"
        );
    }

    #[test]
    fn normal_cdf_and_power_match_known_values() {
        assert!((normal_cdf(1.959_964) - 0.975).abs() < 1e-6);
        assert!((normal_cdf(-1.0) - 0.158_655_25).abs() < 1e-6);
        // No effect: the power is the two-sided tail of χ²₁ beyond the threshold.
        let p0 = power(0.0, 3.841_459 - (20f64).ln(), 20);
        assert!((p0 - 0.05).abs() < 1e-5, "{p0}");
        assert!(power(30.0, 3.0, 20) > 0.99);
    }

    #[test]
    fn a_one_sided_direction_has_half_its_replicates_at_zero() {
        let d = Direction {
            w: vec![DVector::from_vec(vec![1.0, 2.0, -1.0])],
            one_sided: vec![true],
        };
        let mut g = Gaussian::new(3);
        let zeros = (0..4000)
            .filter(|_| d.delta_chi2(&DVector::from_fn(3, |_, _| g.sample())) == 0.0)
            .count();
        assert!((zeros as f64 / 4000.0 - 0.5).abs() < 0.03, "{zeros}");
    }

    #[test]
    fn two_one_sided_directions_give_the_boundary_mixture_and_the_constrained_optimum() {
        // Orthogonal one-sided columns: Δχ² is ¼ χ²₀ + ½ χ²₁ + ¼ χ²₂ under the null
        // (zero in a quarter of the replicates, mean 1).
        let d = Direction {
            w: vec![
                DVector::from_vec(vec![1.0, 0.0, 0.0, 2.0]),
                DVector::from_vec(vec![0.0, 3.0, -1.0, 0.0]),
            ],
            one_sided: vec![true, true],
        };
        let mut g = Gaussian::new(11);
        let draws: Vec<f64> = (0..8000)
            .map(|_| d.delta_chi2(&DVector::from_fn(4, |_, _| g.sample())))
            .collect();
        let zeros = draws.iter().filter(|&&x| x == 0.0).count() as f64 / 8000.0;
        let mean = draws.iter().sum::<f64>() / 8000.0;
        assert!((zeros - 0.25).abs() < 0.02, "{zeros}");
        assert!((mean - 1.0).abs() < 0.06, "{mean}");
        // Correlated columns, one one-sided: against projected coordinate descent on
        // |ε − W c|² with c₀ ≥ 0 (a convex problem, so descent reaches the optimum).
        let w = vec![
            DVector::from_vec(vec![1.0, 0.5, -0.3, 0.8, 0.1]),
            DVector::from_vec(vec![0.9, 0.7, 0.2, 0.4, -0.6]),
        ];
        let d = Direction {
            w: w.clone(),
            one_sided: vec![true, false],
        };
        for _ in 0..200 {
            let eps = DVector::from_fn(5, |_, _| g.sample());
            let mut c = [0.0f64; 2];
            for _ in 0..5000 {
                for j in 0..2 {
                    let other = &w[1 - j] * c[1 - j];
                    let cj = w[j].dot(&(&eps - other)) / w[j].norm_squared();
                    c[j] = if j == 0 { cj.max(0.0) } else { cj };
                }
            }
            let fitted = &w[0] * c[0] + &w[1] * c[1];
            let gain = eps.norm_squared() - (&eps - fitted).norm_squared();
            let got = d.delta_chi2(&eps);
            assert!((got - gain).abs() < 1e-8 * (1.0 + gain), "{got} {gain}");
        }
    }
}
