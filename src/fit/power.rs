//! What the loop can decide at a given design, measured before any noisy series is
//! drawn: the rates of its verdicts over noise replicates of one noise-free series, in
//! the linearised model of every fit.
//!
//! A loop run on a noisy series is one draw of its verdict; whether a miss is bad luck,
//! a weak test or an effect that the design cannot show is a question about the
//! verdict's distribution. The loop is run once on the noise-free series (`d`): each
//! fit's weighted residual there, s_m, is the part of the effect that model m cannot
//! absorb (its signature; 0 for the true model), and its Jacobian J_m says what a refit
//! absorbs of the noise. A replicate adds noise ε ~ N(0, I) in weighted units to the
//! data; each refit then leaves r_m = (I − P_m)(s_m − ε), P_m the projection onto J_m's
//! columns (= s_m − (I − P_m) ε at a stationary fit; a parameter held at a bound of its
//! box is kept there when the refit would push it out, as the fit's active set does),
//! and the verdict is drawn on these
//! residuals with the loop's own rule and threshold. No simulation: thousands of
//! replicates cost milliseconds. What it leaves out: the refits' nonlinearity and local
//! optima, and the change of σ with the noisy data (σ is a function of the data).

use super::residual::describe;
use super::selection::{Diagnosis, ModelFit};
use super::verdict::{select, Verdict};
use crate::fit::bootstrap::Gaussian;
use nalgebra::{DMatrix, DVector};

/// Verdict rates over noise replicates.
#[derive(Clone, Debug, PartialEq)]
pub struct VerdictRates {
    pub replicates: usize,
    /// Each verdict met and the share of replicates that drew it, most frequent first.
    pub verdicts: Vec<(Verdict, f64)>,
    /// Share of replicates whose base residual is structured (the verdict's first
    /// condition: without it no effect is claimed).
    pub base_structured: f64,
    /// Per candidate: mean Δχ² (base − candidate) over the replicates.
    pub mean_delta_chi2: Vec<f64>,
    /// Per replicate: its verdict and each candidate's own parameter (its first beyond
    /// the base's) after the linearised refit, as a value: how far a claim's magnitude
    /// strays from the truth at this noise.
    pub draws: Vec<(Verdict, Vec<f64>)>,
}

impl VerdictRates {
    /// The share of replicates whose verdict satisfies `which`.
    pub fn rate(&self, which: impl Fn(&Verdict) -> bool) -> f64 {
        self.verdicts
            .iter()
            .filter(|(v, _)| which(v))
            .map(|(_, r)| r)
            .sum()
    }

    /// The share of replicates whose verdict satisfies `which` and whose candidate `c`
    /// ends at a value that `close` accepts (e.g. within 30 % of the true magnitude).
    pub fn rate_with_value(
        &self,
        which: impl Fn(&Verdict) -> bool,
        c: usize,
        close: impl Fn(f64) -> bool,
    ) -> f64 {
        let hits = self
            .draws
            .iter()
            .filter(|(v, values)| which(v) && close(values[c]))
            .count();
        hits as f64 / self.draws.len().max(1) as f64
    }
}

/// One fit in the linearised model: its noise-free residual and what a refit absorbs.
struct Linearised {
    signature: DVector<f64>,
    jacobian: DMatrix<f64>,
    /// Columns whose parameter sits at a bound, and the sign of the only direction the
    /// refit may move it in.
    held: Vec<(usize, f64)>,
}

impl Linearised {
    fn new(m: &ModelFit) -> Self {
        let f = &m.fit;
        let held = f
            .specs
            .iter()
            .zip(f.values())
            .enumerate()
            .filter_map(|(j, (s, &v))| {
                let (lo, hi) = s.u_bounds();
                let u = s.to_u(v);
                let tol = 1e-9 * (hi - lo).abs().max(1.0);
                if (u - lo).abs() <= tol {
                    Some((j, 1.0))
                } else if (u - hi).abs() <= tol {
                    Some((j, -1.0))
                } else {
                    None
                }
            })
            .collect();
        Self {
            signature: DVector::from_column_slice(&f.best.residuals),
            jacobian: f.jacobian_u.clone(),
            held,
        }
    }

    /// The refit's residual for replicate noise `eps`: the data move by σ ε, so the
    /// residual at the fitted point is s − ε, and the refit takes the least-squares step
    /// x = argmin |s − ε + J x|, leaving (s − ε) + J x; a held parameter that x would move
    /// out of its box keeps its value (its column is dropped and the step recomputed,
    /// one pass of the active set). At ε = 0 this is s itself when the fit is stationary.
    fn residual(&self, eps: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let moved = &self.signature - eps;
        let step = least_squares(&self.jacobian, &(-&moved));
        let leaving: Vec<usize> = self
            .held
            .iter()
            .filter(|&&(j, sign)| sign * step[j] < 0.0)
            .map(|&(j, _)| j)
            .collect();
        if leaving.is_empty() {
            return (&moved + &self.jacobian * &step, step);
        }
        let keep: Vec<usize> = (0..self.jacobian.ncols())
            .filter(|j| !leaving.contains(j))
            .collect();
        let reduced = self.jacobian.select_columns(&keep);
        let part = least_squares(&reduced, &(-&moved));
        let mut full = DVector::zeros(self.jacobian.ncols());
        for (&j, x) in keep.iter().zip(part.iter()) {
            full[j] = *x;
        }
        (&moved + reduced * part, full)
    }
}

/// argmin |J x − b| (minimum norm for a rank-deficient J: a column of zeros, i.e. a
/// parameter without effect at this point, absorbs nothing).
fn least_squares(j: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    if j.ncols() == 0 {
        return DVector::zeros(0);
    }
    let svd = j.clone().svd(true, true);
    let cut = 1e-10 * svd.singular_values.max();
    svd.solve(b, cut)
        .unwrap_or_else(|_| DVector::zeros(j.ncols()))
}

/// `m` with the residual `r` (weighted; `sigma` turns it back into % of A(t_ab)): the
/// scores and residual statistics the verdict reads.
fn replicate_fit(m: &ModelFit, r: &DVector<f64>, sigma: &[f64]) -> ModelFit {
    let mut out = m.clone();
    let residuals: Vec<f64> = r.iter().copied().collect();
    let error_percent: Vec<f64> = residuals
        .iter()
        .zip(sigma)
        .map(|(x, s)| 100.0 * x * s)
        .collect();
    out.stats = describe(m.stats.times_min.clone(), error_percent, &residuals, m.k);
    let chi2 = out.stats.chi2;
    let n = out.stats.n as f64;
    out.aic = chi2 + 2.0 * m.k as f64;
    out.bic = chi2 + m.k as f64 * n.ln();
    out.fit.best.residuals = residuals;
    out
}

/// A verdict rule: base fit, candidate fits and threshold to a verdict ([`select`] is the
/// loop's).
pub type Rule = dyn Fn(&ModelFit, &[ModelFit], f64) -> Verdict;

/// The verdict's rates over `replicates` noise draws around the fits of `d`, a loop run
/// on a noise-free series (module documentation), under the loop's rule.
pub fn verdict_rates(d: &Diagnosis, replicates: usize, seed: u64) -> VerdictRates {
    verdict_rates_under(d, replicates, seed, &select)
}

/// [`verdict_rates`] under another `rule` (e.g. an earlier session's, to measure what a
/// change of the rule does at the same design).
pub fn verdict_rates_under(
    d: &Diagnosis,
    replicates: usize,
    seed: u64,
    rule: &Rule,
) -> VerdictRates {
    let sigma = &d.objective.sigma[1..];
    let threshold = d.calibration.threshold;
    rates_for(
        &d.base,
        &d.candidates,
        sigma,
        threshold,
        replicates,
        seed,
        rule,
    )
}

/// [`verdict_rates_under`] for given fits, weights and threshold.
pub fn rates_for(
    base: &ModelFit,
    candidates: &[ModelFit],
    sigma: &[f64],
    threshold: f64,
    replicates: usize,
    seed: u64,
    rule: &Rule,
) -> VerdictRates {
    let lin_base = Linearised::new(base);
    let lin: Vec<Linearised> = candidates.iter().map(Linearised::new).collect();
    let n = lin_base.signature.len();
    let mut rng = Gaussian::new(seed);
    let mut tally: Vec<(Verdict, usize)> = Vec::new();
    let mut structured = 0;
    let mut delta = vec![0.0; candidates.len()];
    let mut draws = Vec::with_capacity(replicates);
    for _ in 0..replicates {
        let eps = DVector::from_fn(n, |_, _| rng.sample());
        let b = replicate_fit(base, &lin_base.residual(&eps).0, sigma);
        let mut values = Vec::with_capacity(candidates.len());
        let cs: Vec<ModelFit> = candidates
            .iter()
            .zip(&lin)
            .map(|(c, l)| {
                let (r, step) = l.residual(&eps);
                values.push(own_value(c, base.k, &step));
                replicate_fit(c, &r, sigma)
            })
            .collect();
        structured += usize::from(b.stats.structured());
        for (acc, c) in delta.iter_mut().zip(&cs) {
            *acc += b.stats.chi2 - c.stats.chi2;
        }
        let v = rule(&b, &cs, threshold);
        match tally.iter_mut().find(|(w, _)| *w == v) {
            Some((_, k)) => *k += 1,
            None => tally.push((v.clone(), 1)),
        }
        draws.push((v, values));
    }
    tally.sort_by_key(|t| std::cmp::Reverse(t.1));
    let share = |k: usize| k as f64 / replicates.max(1) as f64;
    VerdictRates {
        replicates,
        verdicts: tally.into_iter().map(|(v, k)| (v, share(k))).collect(),
        base_structured: share(structured),
        mean_delta_chi2: delta
            .into_iter()
            .map(|x| x / replicates.max(1) as f64)
            .collect(),
        draws,
    }
}

/// Candidate `m`'s own parameter (column `k`, after the base's) moved by the linearised
/// refit's `step` in u, as a value (NaN for a fit without it).
fn own_value(m: &ModelFit, k: usize, step: &DVector<f64>) -> f64 {
    match (m.fit.specs.get(k), m.fit.values().get(k)) {
        (Some(spec), Some(&v)) => spec.from_u(spec.to_u(v) + step[k]),
        _ => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::params::ParamSpec;

    /// A fit with noise-free residual `s`, Jacobian `j` and parameter values `values` of
    /// linear parameters in [0, 10].
    fn fit_of(s: Vec<f64>, j: DMatrix<f64>, values: Vec<f64>) -> ModelFit {
        let k = j.ncols();
        let mut m = crate::fit::verdict::tests::fitted(s, j, k);
        m.fit.specs = (0..k)
            .map(|i| ParamSpec::linear(&format!("p{i}"), 0.0, 10.0, ""))
            .collect();
        m.fit.best.values = values;
        m
    }

    /// Base: a constant level (one column). The truth adds a slow trend of amplitude
    /// `a` σ that the base cannot absorb; candidate 0 is the trend's own column (the true
    /// effect, nothing left), candidate 1 a column orthogonal to it that absorbs nothing
    /// of the trend.
    fn trend_case(a: f64) -> (ModelFit, Vec<ModelFit>) {
        let n = 40;
        let level = DMatrix::from_element(n, 1, 1.0);
        let raw: Vec<f64> = (0..n).map(|i| (i as f64 / 6.0).sin()).collect();
        let mean = raw.iter().sum::<f64>() / n as f64;
        let trend: Vec<f64> = raw.iter().map(|x| x - mean).collect();
        let zigzag: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let with = |col: &[f64]| {
            let mut j = level.clone().resize_horizontally(2, 0.0);
            j.set_column(1, &DVector::from_column_slice(col));
            j
        };
        let s: Vec<f64> = trend.iter().map(|x| a * x).collect();
        let base = fit_of(s.clone(), level.clone(), vec![5.0]);
        let true_effect = fit_of(vec![0.0; n], with(&trend), vec![5.0, 5.0]);
        let other = fit_of(s, with(&zigzag), vec![5.0, 0.0]);
        (base, vec![true_effect, other])
    }

    #[test]
    fn a_large_signature_is_claimed_and_none_is_not() {
        let sigma = vec![0.01; 40];
        let (base, cands) = trend_case(3.0);
        let r = rates_for(&base, &cands, &sigma, 1.0, 2000, 1, &select);
        let found = r.rate(|v| *v == Verdict::Explained(0));
        assert!(found > 0.9, "{r:?}");
        assert!(r.base_structured > 0.95, "{r:?}");
        // The true effect's mean Δχ² is about its signature's χ² (≈ 9·20) plus one.
        let lambda = base.stats.chi2;
        assert!(
            (r.mean_delta_chi2[0] - lambda - 1.0).abs() < 0.1 * lambda,
            "{r:?}"
        );
        // No effect: a claim needs a structured base residual by chance first.
        let (base, cands) = trend_case(0.0);
        let r = rates_for(&base, &cands, &sigma, 1.0, 2000, 2, &select);
        assert!(
            r.rate(|v| matches!(v, Verdict::Explained(_))) < 0.05,
            "{r:?}"
        );
        assert!(r.rate(|v| *v == Verdict::NoneNeeded) > 0.9, "{r:?}");
    }

    /// The linearised refit's value of the true effect's parameter scatters around the
    /// truth with the least-squares standard error 1/|trend| (the level absorbs nothing
    /// of the mean-free trend column), so a claim within 1.96 of it happens in ≈ 95 % of
    /// the claimed draws.
    #[test]
    fn the_refitted_magnitude_scatters_by_its_standard_error() {
        let sigma = vec![0.01; 40];
        let (base, cands) = trend_case(3.0);
        let se = 1.0 / cands[0].fit.jacobian_u.column(1).norm();
        let r = rates_for(&base, &cands, &sigma, 1.0, 4000, 4, &select);
        let values: Vec<f64> = r.draws.iter().map(|(_, v)| v[0]).collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
            / (values.len() - 1) as f64)
            .sqrt();
        assert!((mean - 5.0).abs() < 0.1 * se, "{mean} {se}");
        assert!((sd / se - 1.0).abs() < 0.05, "{sd} {se}");
        let claimed = r.rate(|v| *v == Verdict::Explained(0));
        let close = r.rate_with_value(
            |v| *v == Verdict::Explained(0),
            0,
            |v| (v - 5.0).abs() <= 1.96 * se,
        );
        assert!((close / claimed - 0.95).abs() < 0.015, "{close} {claimed}");
    }

    #[test]
    fn a_parameter_at_its_bound_absorbs_only_the_noise_on_its_allowed_side() {
        let sigma = vec![0.01; 40];
        let (base, mut cands) = trend_case(0.0);
        // Candidate 1's effect at 0, the lower bound of its box: it may only grow.
        let at_bound = &cands[1];
        let free = fit_of(
            at_bound.fit.best.residuals.clone(),
            at_bound.fit.jacobian_u.clone(),
            vec![5.0, 5.0],
        );
        cands.push(free);
        let r = rates_for(&base, &cands, &sigma, 1.0, 4000, 3, &select);
        // A free column absorbs χ²₁ of noise on average, a held one half of that.
        assert!((r.mean_delta_chi2[2] - 1.0).abs() < 0.1, "{r:?}");
        assert!((r.mean_delta_chi2[1] - 0.5).abs() < 0.08, "{r:?}");
    }
}
