//! The loop's verdict from the base fit, the candidates' refits and the calibrated
//! threshold (docs/DATA_LOOP.md, "Selection").
//!
//! A claim ("this effect explains the residual") needs four things, each of which guards
//! against a failure measured on synthetic series:
//! 1. the base residual is structured: what is consistent with noise needs no effect
//!    (a near-threshold ΔBIC on such a series was a false claim on a series outside
//!    the library);
//! 2. the best candidate lowers BIC by more than the bootstrap threshold (at most the
//!    stated rate of false claims when the base model is true);
//! 3. what the candidate leaves is unstructured;
//! 4. the candidate is told apart from every other candidate that also passes the
//!    threshold by a one-sided Vuong test at the same rate: two effects whose fits are
//!    equally close to the data are not a claim of either (drag against a slow purse
//!    ramp, area growth against fluidisation were such pairs).

use super::selection::ModelFit;

/// What the loop concluded.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The base residual is consistent with noise: no effect is needed (a candidate may
    /// still lower BIC a little; nothing is there for it to explain).
    NoneNeeded,
    /// This candidate passes the calibrated threshold, leaves an unstructured residual and
    /// fits better than every other candidate that passes: the claim.
    Explained(usize),
    /// This candidate passes the threshold, but the residual it leaves is still
    /// structured: it helps, it does not explain.
    Improves(usize),
    /// The first candidate would be claimed, but the second fits the data as well (Vuong
    /// test): the data do not tell which of the two it is, and neither is claimed.
    Ambiguous(usize, usize),
    /// No candidate passes the threshold, and the base residual is structured.
    NoCandidate,
}

/// The one-sided 5 % point of the standard normal, for the Vuong test.
const VUONG_Z: f64 = 1.644_853_6;

/// Vuong's statistic for two non-nested fits to the same frames, weighted residuals `a`
/// and `b` with `ka` and `kb` parameters: the log-likelihood ratio in favour of `a`,
/// BIC-corrected, over its standard error √n·ω, where ω² is the variance of the
/// frame-wise log-likelihood differences. Asymptotically standard normal when the two
/// are equally close to the truth; large and positive when `a` is closer.
pub fn vuong_z(a: &[f64], b: &[f64], ka: usize, kb: usize) -> f64 {
    let n = a.len();
    if n < 2 || b.len() != n {
        return 0.0;
    }
    // Frame-wise ln L_a − ln L_b under the Gaussian noise model.
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(x, y)| 0.5 * (y * y - x * x))
        .collect();
    let nf = n as f64;
    let mean = d.iter().sum::<f64>() / nf;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / nf;
    let lr = nf * mean - 0.5 * (ka as f64 - kb as f64) * nf.ln();
    if var <= 0.0 {
        return if lr > 0.0 { f64::INFINITY } else { 0.0 };
    }
    lr / (nf * var).sqrt()
}

/// The verdict, by the four conditions of the module's documentation.
pub fn select(base: &ModelFit, candidates: &[ModelFit], threshold: f64) -> Verdict {
    let passes = |c: &ModelFit| base.bic - c.bic > threshold;
    let best = candidates
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.bic.total_cmp(&b.1.bic));
    if !base.stats.structured() {
        return Verdict::NoneNeeded;
    }
    let Some((i, c)) = best.filter(|(_, c)| passes(c)) else {
        return Verdict::NoCandidate;
    };
    if c.stats.structured() {
        return Verdict::Improves(i);
    }
    let rival = candidates
        .iter()
        .enumerate()
        .filter(|&(j, o)| j != i && passes(o))
        .map(|(j, o)| {
            let z = vuong_z(&c.fit.best.residuals, &o.fit.best.residuals, c.k, o.k);
            (j, z)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1));
    match rival {
        Some((j, z)) if z < VUONG_Z => Verdict::Ambiguous(i, j),
        _ => Verdict::Explained(i),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::bootstrap::Gaussian;

    /// A fit with these weighted residuals and `k` parameters (BIC over n frames).
    fn model(r: Vec<f64>, k: usize) -> ModelFit {
        use crate::fit::optimise::{Evaluation, FitResult};
        use crate::fit::residual::{lag1, runs_test, Identifiability, ResidualStats};
        let n = r.len();
        let chi2: f64 = r.iter().map(|x| x * x).sum();
        let (runs, runs_expected, runs_z) = runs_test(&r);
        let stats = ResidualStats {
            times_min: (1..=n).map(|i| i as f64).collect(),
            error_percent: r.clone(),
            rms_percent: 0.0,
            max_percent: 0.0,
            chi2,
            n,
            k,
            phases: Vec::new(),
            runs,
            runs_expected,
            runs_z,
            lag1: lag1(&r),
        };
        let fit = FitResult {
            specs: Vec::new(),
            best: Evaluation {
                values: Vec::new(),
                residuals: r,
                prediction: Vec::new(),
                trajectory: None,
                failure: None,
            },
            jacobian_u: nalgebra::DMatrix::zeros(n, 0),
            termination: String::new(),
            start_chi2: Vec::new(),
            evaluations: 0,
            seconds: 0.0,
        };
        ModelFit {
            name: String::new(),
            fit,
            stats,
            ident: Identifiability {
                singular_values: Vec::new(),
                directions: Vec::new(),
                sigma_u: Vec::new(),
                ridges: Vec::new(),
                determined: Vec::new(),
            },
            k,
            aic: chi2 + 2.0 * k as f64,
            bic: chi2 + k as f64 * (n as f64).ln(),
            seconds: 0.0,
        }
    }

    #[test]
    fn a_claim_needs_structure_to_explain_and_a_clear_winner() {
        let mut g = Gaussian::new(5);
        let n = 40;
        let noise = |g: &mut Gaussian| (0..n).map(|_| g.sample()).collect::<Vec<f64>>();
        // A base that misses a slow trend: one long excursion of 2 σ.
        let trend: Vec<f64> = (0..n).map(|i| 2.0 * (i as f64 / 6.0).sin()).collect();
        let e = noise(&mut g);
        let base = model(trend.iter().zip(&e).map(|(t, x)| t + x).collect(), 2);
        assert!(base.stats.structured());
        let good = model(e.clone(), 3);
        let half: Vec<f64> = trend.iter().zip(&e).map(|(t, x)| 0.6 * t + x).collect();
        let worse = model(half, 3);
        let useless = model(base.fit.best.residuals.clone(), 3);
        assert_eq!(
            select(&base, &[useless.clone(), good.clone(), worse], 1.0),
            Verdict::Explained(1)
        );
        // Another candidate that fits as well: no claim of either.
        let twin = model(noise(&mut g), 3);
        assert!(matches!(
            select(&base, &[good.clone(), twin], 1.0),
            Verdict::Ambiguous(..)
        ));
        // A candidate that leaves structure improves, it does not explain.
        assert_eq!(
            select(&base, &[worse_fit(&trend, &e)], 1.0),
            Verdict::Improves(0)
        );
        // Nothing passes the threshold.
        assert_eq!(select(&base, &[useless], 1e6), Verdict::NoCandidate);
        // A base residual that is noise needs nothing, whatever a candidate's ΔBIC.
        let quiet = model(noise(&mut g).iter().map(|x| 1.2 * x).collect(), 2);
        assert!(!quiet.stats.structured());
        assert_eq!(select(&quiet, &[good], 0.0), Verdict::NoneNeeded);
    }

    /// A candidate that removes most of the trend but leaves a structured third of it.
    fn worse_fit(trend: &[f64], e: &[f64]) -> ModelFit {
        model(
            trend
                .iter()
                .zip(e)
                .map(|(t, x)| 0.5 * t + 0.3 * x)
                .collect(),
            3,
        )
    }

    #[test]
    fn vuong_tells_a_closer_fit_from_an_equal_one() {
        let mut g = Gaussian::new(11);
        let n = 40;
        let noise: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let other: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        // Two fits that differ only by noise of the same size: |z| of order 1.
        assert!(vuong_z(&noise, &other, 3, 3).abs() < 3.0);
        // The same fit: no evidence either way.
        assert_eq!(vuong_z(&noise, &noise, 3, 3), 0.0);
        // One fit leaves a systematic error of 1.5 σ on every frame: clearly worse.
        let off: Vec<f64> = noise.iter().map(|x| x + 1.5).collect();
        let z = vuong_z(&noise, &off, 3, 3);
        assert!(z > VUONG_Z, "{z}");
        assert!(vuong_z(&off, &noise, 3, 3) < -VUONG_Z);
        // A parameter more costs ln n / 2 of log-likelihood.
        let penalised = vuong_z(&noise, &other, 4, 3);
        assert!(penalised < vuong_z(&noise, &other, 3, 3));
    }
}
