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
