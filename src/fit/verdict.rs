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
//!    threshold by a pairwise test: two effects that the data do not tell apart are not
//!    a claim of either (drag against a slow purse ramp, area growth against
//!    fluidisation were such pairs).
//!
//! The pairwise test is Cox's pair ([`cox_pair`], [`told_apart_at`]) at 2.5 % per side
//! since session 7 ([`SHIPPED_PAIRWISE`]); sessions 5 and 6 used a one-sided Vuong test at
//! 5 % ([`Pairwise::Vuong`]). Vuong's null is that the two models are equally close to
//! the truth, the case of two wrong models; Cox's pair asks which of the two is the
//! truth, calibrated under each (under "the rival is true" the log-likelihood ratio is
//! centred on −D/2, D the χ² the candidate leaves on the rival's noise-free curve). It
//! needs D ≈ 6 for a power of 0.8 where Vuong's needs D ≈ 25. Its price: an effect
//! outside the library that a candidate reproduces to within the noise is claimed more
//! often (the larger wound of the loop's test design: 7.4 % of noise draws at 2.5 % per
//! side, 10.9 % at 5 %, 3.6 % with Vuong's test in session 7; 4.9 % at 2.5 % per side
//! in session 9, where the base itself reproduces that series to χ² 6.7; under the null
//! of no effect 0.4 % with either, docs/DATA_LOOP.md).

use super::selection::ModelFit;
use nalgebra::{DMatrix, DVector};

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
    /// The first candidate would be claimed, but the pairwise test does not tell it from
    /// the second: the data do not tell which of the two it is, and neither is claimed.
    Ambiguous(usize, usize),
    /// No candidate passes the threshold, and the base residual is structured.
    NoCandidate,
}

/// The one-sided 5 % point of the standard normal, for the pairwise tests.
pub const NORMAL_95: f64 = 1.644_853_6;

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

/// Orthonormal basis of the column space of `j` (columns without effect dropped).
pub(crate) fn column_basis(j: &DMatrix<f64>) -> DMatrix<f64> {
    if j.ncols() == 0 {
        return DMatrix::zeros(j.nrows(), 0);
    }
    let svd = j.clone().svd(true, false);
    let u = svd.u.expect("requested U");
    let cut = 1e-10 * svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > cut)
        .collect();
    u.select_columns(&keep)
}

/// `v` with the columns of the orthonormal `q` projected out.
fn residual_of(q: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    v - q * (q.transpose() * v)
}

/// Cox's pair of tests of `winner` against `rival` (both fits to the same frames, with
/// Jacobians at their optima). T = ½(χ²_rival − χ²_winner). In the linearised model, if
/// the winner is the truth the rival's refit leaves its signature s = (I − P_r)Δ with
/// Δ = r_rival − r_winner (the two predictions' difference in σ), and
/// T = ½|s − (I − P_r)ε|² − ½|(I − P_w)ε|²: mean ½(D_w + ρ_w − ρ_r) with D_w = |s|² and ρ the
/// Jacobians' ranks, variance D_w + ½ tr((P_w − P_r)²) for Gaussian ε; symmetrically
/// under the rival, mean ½(ρ_w − ρ_r − D_r). Returns (z of T under the rival, upper
/// tail; z of T under the winner, lower tail): the data reject the rival when the first
/// exceeds the normal point, the winner when the second does.
pub fn cox_pair(winner: &ModelFit, rival: &ModelFit) -> (f64, f64) {
    let rw = DVector::from_column_slice(&winner.fit.best.residuals);
    let rr = DVector::from_column_slice(&rival.fit.best.residuals);
    let t = 0.5 * (rr.norm_squared() - rw.norm_squared());
    let qw = column_basis(&winner.fit.jacobian_u);
    let qr = column_basis(&rival.fit.jacobian_u);
    let delta = &rr - &rw;
    let d_w = residual_of(&qr, &delta).norm_squared();
    let d_r = residual_of(&qw, &delta).norm_squared();
    let (kw, kr) = (qw.ncols() as f64, qr.ncols() as f64);
    // tr((P_w − P_r)²) = ρ_w + ρ_r − 2 |Q_wᵀ Q_r|²_F.
    let overlap = (qw.transpose() * &qr).norm_squared();
    let quadratic = 0.5 * (kw + kr - 2.0 * overlap).max(0.0);
    let z = |mean: f64, var: f64, sign: f64| {
        if var <= 0.0 {
            // No difference between the two fits' predictions: nothing tells them apart.
            return 0.0;
        }
        sign * (t - mean) / var.sqrt()
    };
    (
        z(0.5 * (kw - kr - d_r), d_r + quadratic, 1.0),
        z(0.5 * (d_w + kw - kr), d_w + quadratic, -1.0),
    )
}

/// The winner is told apart from the rival by Cox's pair: the rival is rejected as the
/// truth at 5 % and the winner is not (the measured alternative to Vuong's test, see
/// the module's documentation).
pub fn told_apart(winner: &ModelFit, rival: &ModelFit) -> bool {
    told_apart_at(winner, rival, NORMAL_95)
}

/// [`told_apart`] with each of the two tests at the one-sided normal point `z` (1.645 for
/// 5 % per side, 1.960 for 2.5 %).
pub fn told_apart_at(winner: &ModelFit, rival: &ModelFit, z: f64) -> bool {
    let (against_rival, against_winner) = cox_pair(winner, rival);
    against_rival > z && against_winner <= z
}

/// How condition (iv) tells the best candidate from a rival that also passes the
/// threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pairwise {
    /// One-sided Vuong test at 5 %: the best must be closer to the data than the rival
    /// (the rule of sessions 5 and 6).
    Vuong,
    /// Cox's pair ([`told_apart_at`]) with each test at this one-sided normal point.
    Cox(f64),
}

/// The loop's pairwise test: Cox's pair at 2.5 % per side (session 7, docs/DATA_LOOP.md):
/// two candidates that mimic each other to within the noise are claimed (either of them)
/// in at most about 2 × 2.5 % of noise draws.
pub const SHIPPED_PAIRWISE: Pairwise = Pairwise::Cox(NORMAL_975);

/// The one-sided 2.5 % point of the standard normal.
pub const NORMAL_975: f64 = 1.959_964;

impl Pairwise {
    /// `winner` is told apart from `rival` by this test.
    pub fn tells_apart(self, winner: &ModelFit, rival: &ModelFit) -> bool {
        match self {
            Pairwise::Vuong => {
                let (w, r) = (&winner.fit.best.residuals, &rival.fit.best.residuals);
                vuong_z(w, r, winner.k, rival.k) >= NORMAL_95
            }
            Pairwise::Cox(z) => told_apart_at(winner, rival, z),
        }
    }
}

/// The verdict, by the four conditions of the module's documentation, with the loop's
/// pairwise test.
pub fn select(base: &ModelFit, candidates: &[ModelFit], threshold: f64) -> Verdict {
    select_with(base, candidates, threshold, SHIPPED_PAIRWISE)
}

/// [`select`] with the pairwise test of condition (iv) given.
pub fn select_with(
    base: &ModelFit,
    candidates: &[ModelFit],
    threshold: f64,
    pairwise: Pairwise,
) -> Verdict {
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
    // The closest rival by BIC that the test does not tell apart.
    let mut rivals: Vec<(usize, &ModelFit)> = candidates
        .iter()
        .enumerate()
        .filter(|&(j, o)| j != i && passes(o))
        .collect();
    rivals.sort_by(|a, b| a.1.bic.total_cmp(&b.1.bic));
    match rivals
        .into_iter()
        .find(|(_, o)| !pairwise.tells_apart(c, o))
    {
        Some((j, _)) => Verdict::Ambiguous(i, j),
        None => Verdict::Explained(i),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fit::bootstrap::Gaussian;

    /// A fit with these weighted residuals and `k` parameters (BIC over n frames).
    fn model(r: Vec<f64>, k: usize) -> ModelFit {
        let n = r.len();
        fitted(r, DMatrix::zeros(n, 0), k)
    }

    /// A fit with these weighted residuals, Jacobian and `k` parameters (none of them
    /// named: the verdict reads residuals, Jacobians and scores only).
    pub(crate) fn fitted(r: Vec<f64>, jacobian: DMatrix<f64>, k: usize) -> ModelFit {
        use crate::fit::optimise::{Evaluation, FitResult};
        use crate::fit::residual::{describe, Identifiability};
        let n = r.len();
        let stats = describe((1..=n).map(|i| i as f64).collect(), r.clone(), &r, k);
        let chi2 = stats.chi2;
        let fit = FitResult {
            specs: Vec::new(),
            best: Evaluation {
                values: Vec::new(),
                residuals: r,
                prediction: Vec::new(),
                trajectory: None,
                failure: None,
            },
            jacobian_u: jacobian,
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
        assert!(z > NORMAL_95, "{z}");
        assert!(vuong_z(&off, &noise, 3, 3) < -NORMAL_95);
        // A parameter more costs ln n / 2 of log-likelihood.
        let penalised = vuong_z(&noise, &other, 4, 3);
        assert!(penalised < vuong_z(&noise, &other, 3, 3));
    }

    /// The least-squares fit of y by the columns of `j`: its residual (model − data)
    /// and Jacobian.
    fn least_squares_fit(j: &DMatrix<f64>, y: &DVector<f64>) -> ModelFit {
        let q = column_basis(j);
        let r = -residual_of(&q, y);
        fitted(r.iter().copied().collect(), j.clone(), j.ncols())
    }

    /// Two linear designs of 40 frames that share a level and differ in their shape, a
    /// slow wave and a ramp: (wave design, ramp design, ramp).
    fn wave_and_ramp() -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let n = 40;
        let wave = DVector::from_fn(n, |i, _| (i as f64 / 5.0).sin());
        let ramp = DVector::from_fn(n, |i, _| i as f64 / n as f64);
        let design = |c: &DVector<f64>| {
            let mut j = DMatrix::from_element(n, 2, 1.0);
            j.set_column(1, c);
            j
        };
        (design(&wave), design(&ramp), ramp)
    }

    /// Two linear models that share a level and differ in their shape (a slow wave
    /// against a ramp), data from the second at amplitude `a`: the share of replicates
    /// in which the data reject the true model, and in which the false model is claimed
    /// against it.
    fn pair_rates(a: f64, seed: u64) -> (f64, f64) {
        let (jw, jr, ramp) = wave_and_ramp();
        let n = ramp.len();
        let mut g = Gaussian::new(seed);
        let (mut true_rejected, mut wrong) = (0, 0);
        let reps = 2000;
        for _ in 0..reps {
            let y = &ramp * a + DVector::from_fn(n, |_, _| g.sample());
            let (false_fit, true_fit) = (least_squares_fit(&jw, &y), least_squares_fit(&jr, &y));
            let (_, against_true) = cox_pair(&true_fit, &false_fit);
            true_rejected += usize::from(against_true > NORMAL_95);
            wrong += usize::from(told_apart(&false_fit, &true_fit));
        }
        let share = |k: usize| k as f64 / reps as f64;
        (share(true_rejected), share(wrong))
    }

    /// A truth outside both candidates that each reproduces to χ² 3 on its clean curve
    /// (as relaxation and area shrinkage reproduce the larger wound, docs/DATA_LOOP.md),
    /// while the two differ from each other: the share of noise draws in which the rule
    /// claims either of them with the pairwise test `pairwise`.
    fn mimic_claims(pairwise: Pairwise) -> f64 {
        let n = 40;
        let x = |i: usize| i as f64 / n as f64;
        let level = DMatrix::from_element(n, 1, 1.0);
        let with = |f: &dyn Fn(f64) -> f64| {
            let mut j = DMatrix::from_element(n, 2, 1.0);
            j.set_column(1, &DVector::from_fn(n, |i, _| f(x(i))));
            j
        };
        let (ja, jb) = (with(&|t| t), with(&|t| t * t));
        let shape = DVector::from_fn(n, |i, _| 0.5 * (x(i) + x(i) * x(i)));
        let left = residual_of(&column_basis(&ja), &shape).norm_squared();
        let truth = shape * (3.0 / left).sqrt();
        let mut g = Gaussian::new(21);
        let reps = 4000;
        let claims = (0..reps)
            .filter(|_| {
                let y = &truth + DVector::from_fn(n, |_, _| g.sample());
                let base = least_squares_fit(&level, &y);
                let cands = [least_squares_fit(&ja, &y), least_squares_fit(&jb, &y)];
                let v = select_with(&base, &cands, 1.0, pairwise);
                matches!(v, Verdict::Explained(_))
            })
            .count();
        claims as f64 / reps as f64
    }

    /// The price of the Cox pair's power (docs/DATA_LOOP.md, session 7): a candidate that
    /// reproduces an out-of-library truth to within the noise is consistent with the
    /// data, and once the rival is rejected it is claimed; Vuong's test asks whether it is
    /// closer than the rival and claims such a mimic far less often. A stricter level
    /// per side claims it less often than 5 % per side.
    #[test]
    fn a_mimic_is_claimed_more_often_by_the_cox_pair_than_by_vuong() {
        let (shipped, five, vuong) = (
            mimic_claims(SHIPPED_PAIRWISE),
            mimic_claims(Pairwise::Cox(NORMAL_95)),
            mimic_claims(Pairwise::Vuong),
        );
        assert!(
            vuong < 0.5 * shipped && shipped < five,
            "2.5 % per side {shipped}, 5 % {five}, Vuong {vuong}"
        );
    }

    #[test]
    fn cox_pair_rejects_the_truth_at_its_rate_and_tells_what_vuong_cannot() {
        // The false model's signature on the true curve: D = a²·|(I − P_wave) ramp|².
        // (At a = 0 both models are true, with a coefficient 0: only the rejection rate
        // is asked.)
        for (a, seed) in [(0.0, 1), (6.0, 2), (12.0, 3)] {
            let (rejected, wrong) = pair_rates(a, seed);
            assert!(rejected < 0.08, "a {a}: truth rejected in {rejected}");
            assert!(
                a == 0.0 || wrong < 0.03,
                "a {a}: false model claimed in {wrong}"
            );
        }
        // Power: the false model rejected as the truth, for the true one claimed.
        let power = |a: f64| {
            let (jw, jr, ramp) = wave_and_ramp();
            let n = ramp.len();
            let mut g = Gaussian::new(9);
            let d = a * a * residual_of(&column_basis(&jw), &ramp).norm_squared();
            let reps = 2000;
            let (mut cox, mut vuong) = (0, 0);
            for _ in 0..reps {
                let y = &ramp * a + DVector::from_fn(n, |_, _| g.sample());
                let (t, f) = (least_squares_fit(&jr, &y), least_squares_fit(&jw, &y));
                cox += usize::from(told_apart(&t, &f));
                let z = vuong_z(&t.fit.best.residuals, &f.fit.best.residuals, 2, 2);
                vuong += usize::from(z > NORMAL_95);
            }
            (d, cox as f64 / reps as f64, vuong as f64 / reps as f64)
        };
        // A signature D = 6: the normal approximation gives the Cox pair a power of
        // Φ(√D − 1.645·√(1 + 1/D)) ≈ 0.73 less the ≈ 5 % of true-model rejections (the
        // quadratic part of T is skewed: 0.61 measured with this seed), Vuong's test
        // Φ(√D/2 − 1.645) ≈ 0.34 at most (its ω also carries the s⁴ terms: 0.17).
        let a = (6.0 / power(1.0).0).sqrt();
        let (d, cox, vuong) = power(a);
        assert!((d - 6.0).abs() < 1e-9);
        assert!(cox > 0.5 && cox > 2.0 * vuong, "D {d}: {cox} {vuong}");
    }
}
