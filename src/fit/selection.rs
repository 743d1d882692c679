//! The data loop: base fit, residual analysis, a refit with each candidate effect, and
//! model selection by BIC under the stated Gaussian noise model.

use super::bootstrap::{calibrate, Calibration};
use super::candidates::{shipped_library, Candidate};
use super::detection::{detection_limits, Detection};
use super::observation::NoiseModel;
use super::optimise::{evaluate, fit, jacobian_u, FitOptions, FitResult, Objective, SimCache};
use super::params::{base_params, ParamSpec};
use super::residual::{analyse, identifiability, Identifiability, ResidualStats};
pub use super::verdict::{select, Verdict};
use crate::config::Config;
use crate::data::Series;
use rayon::prelude::*;
use std::time::Instant;

/// Settings of the loop. [`LoopOptions::shipped`] is what `epimech diagnose` runs.
#[derive(Clone, Debug)]
pub struct LoopOptions {
    /// Rings of the disc every fit simulates (the measured curve is relative, so a
    /// smaller patch than the default run changes the boundary's distance, not the
    /// units: see docs/DATA_LOOP.md).
    pub rings: usize,
    /// Step during closure [s], if not the configuration's.
    pub closure_dt: Option<f64>,
    pub base: Vec<ParamSpec>,
    /// Multiplicative factors on the configuration's values, one vector per start
    /// (linear parameters: the factor multiplies, so the offset always starts at 0).
    pub start_factors: Vec<Vec<f64>>,
    /// The base fit: the starts above, plus space-filling ones.
    pub base_fit: FitOptions,
    /// Each candidate's refit from the base optimum (starts: [`Candidate::starts`] with
    /// this many per side of off).
    pub candidate_fit: FitOptions,
    pub candidate_starts_per_side: usize,
    /// The base refit from the candidates' base parameters (`repolish_base`): the
    /// base χ² every ΔBIC, the calibration and the residual an effect must explain are
    /// read at, so it is run to convergence rather than to a budget.
    pub base_refit: FitOptions,
    pub noise: NoiseModel,
    /// Null replicates of the calibration and the false-claim rate it is set for.
    pub replicates: usize,
    pub false_claim_rate: f64,
    pub candidates: Vec<Candidate>,
}

impl LoopOptions {
    pub fn shipped() -> Self {
        let base = base_params(true);
        let one = vec![1.0; base.len()];
        // Table 1 closes a small disc in about 11 min while the data take over an hour:
        // the other start is slower (lower ε_w, γ).
        let slow = vec![1.0, 1.0, 0.5, 0.5, 0.7, 1.0];
        Self {
            // Under the far field the curve hardly depends on the patch's size (Table 1,
            // closure Δt 20 s, 63 min: max |ΔA/A(t_ab)| against 10 rings 0.014 at 5
            // rings, 0.005 at 7, below the 2 % floor of σ); a 5-ring run costs half a
            // 7-ring one, and the verdict on the measured series is the same
            // (docs/DATA_LOOP.md).
            rings: 5,
            closure_dt: Some(20.0),
            base,
            start_factors: vec![one, slow],
            // A simulation of this tissue takes ≈ 2 s: the budget is set for ≈ 500 of
            // them (item 7: ≤ 10 min on 2 cores), hence fewer starts than the tests use;
            // secant Jacobians between difference ones (every third accepted step) make
            // an iteration cost ≈ 3.5 simulations instead of 8.
            // The scale's difference steps: resolved ones (`FitOptions::resolved`) move the
            // measured series' refit from 16.715 to 16.398 but end 0.15 and 0.81 higher
            // on two of three generated series (docs/DATA_LOOP.md, session 16); with secant
            // updates between resolved Jacobians and the polish reusing their steps the
            // measured refit costs half (241 evaluations against 456) but two generated
            // series end higher (session 17).
            base_fit: FitOptions {
                space_filling: 8,
                refine_best: 1,
                polish: false,
                ..FitOptions::local(8).refreshing_every(3)
            },
            candidate_fit: FitOptions::local(5).refreshing_every(3),
            candidate_starts_per_side: 1,
            // Item 1's converged options (a difference Jacobian every step, then the
            // central-difference polish) with bound-aware steps, from the two lowest
            // candidates' base points; until session 11 the candidates' 5-step budget,
            // which ended at its iteration limit on the measured series
            // (docs/DATA_LOOP.md, session 12).
            base_refit: FitOptions {
                polish: true,
                ..FitOptions::local(20)
            }
            .bound_aware(),
            noise: NoiseModel::default(),
            replicates: 4000,
            false_claim_rate: 0.05,
            candidates: shipped_library(),
        }
    }
}

/// The fit of one model (base or base + candidate) with its scores.
#[derive(Clone, Debug)]
pub struct ModelFit {
    pub name: String,
    pub fit: FitResult,
    pub stats: ResidualStats,
    pub ident: Identifiability,
    pub k: usize,
    pub aic: f64,
    pub bic: f64,
    pub seconds: f64,
}

impl ModelFit {
    pub fn new(name: &str, obj: &Objective, fit: FitResult, seconds: f64) -> Self {
        let stats = analyse(obj, &fit);
        let ident = identifiability(&fit);
        let k = fit.specs.len();
        let n = stats.n as f64;
        let chi2 = fit.chi2();
        Self {
            name: name.into(),
            aic: chi2 + 2.0 * k as f64,
            bic: chi2 + k as f64 * n.ln(),
            fit,
            stats,
            ident,
            k,
            seconds,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Diagnosis {
    pub base: ModelFit,
    pub candidates: Vec<ModelFit>,
    pub calibration: Calibration,
    /// Per candidate, the smallest magnitude this series could show ([`Detection`]).
    pub detection: Vec<Detection>,
    pub verdict: Verdict,
    pub simulations: usize,
    pub sim_seconds: f64,
    pub wall_seconds: f64,
    pub options: LoopOptions,
    pub objective: Objective,
}

impl Diagnosis {
    /// The candidate the verdict names, if any.
    pub fn chosen(&self) -> Option<&ModelFit> {
        match self.verdict {
            Verdict::Explained(i) | Verdict::Improves(i) | Verdict::Ambiguous(i, _) => {
                self.candidates.get(i)
            }
            _ => None,
        }
    }

    /// ΔBIC = base − candidate (positive favours the candidate).
    pub fn delta_bic(&self, i: usize) -> f64 {
        self.base.bic - self.candidates[i].bic
    }
}

/// The configuration every trial of the loop starts from.
pub fn fit_config(config: &Config, data: &Series, opts: &LoopOptions) -> Config {
    let mut c = config.clone();
    c.tissue.rings = opts.rings;
    let max_offset = opts
        .base
        .iter()
        .filter(|s| s.is_offset())
        .fold(0.0f64, |m, s| m.max(s.hi));
    let last = data.times_s.last().copied().unwrap_or(0.0);
    if let Some(dt) = opts.closure_dt {
        c.protocol.closure_dt = dt;
    }
    c.protocol.t_end = last + max_offset + 2.0 * c.protocol.closure_dt.max(1.0);
    c
}

/// The configuration's values of the base parameters times each start's factors (a
/// parameter the configuration lacks starts mid-range), within their bounds.
pub fn base_starts(obj: &Objective, opts: &LoopOptions) -> Vec<Vec<f64>> {
    opts.start_factors
        .iter()
        .map(|f| {
            opts.base
                .iter()
                .zip(f)
                .map(|(s, &k)| {
                    let v = s.read(&obj.config).unwrap_or(0.5 * (s.lo + s.hi)) * k;
                    v.clamp(s.lo, s.hi)
                })
                .collect()
        })
        .collect()
}

/// Fits the base parameters only.
pub fn fit_base(obj: &Objective, cache: &SimCache, opts: &LoopOptions) -> ModelFit {
    cache.stage("base fit");
    let t = Instant::now();
    let f = fit(
        obj,
        cache,
        &opts.base,
        &base_starts(obj, opts),
        opts.base_fit,
    );
    ModelFit::new("base", obj, f, t.elapsed().as_secs_f64())
}

/// Refits base + candidate from the base optimum with the effect off, and from the
/// most promising of the candidate's other starts. The off start is the base model
/// itself, and the refit keeps the best point it evaluates, so the candidate's χ² is
/// never above the base's.
///
/// The other starts ([`Candidate::starts`], `per_side` on each side of off on the log
/// scale) are first evaluated with the base parameters at the optimum and at each of
/// `base_starts` (the base fit's own starts; one simulation each, in parallel);
/// Levenberg–Marquardt then runs from off and from the best of them only. The screening
/// chooses where a continuous refit starts, never where it ends: it finds a basin that
/// the gradient at off does not point to (e.g. a ramp time shorter than a step is
/// invisible) at the cost of one refit instead of one per start. The base starts are
/// there because the base optimum may have absorbed the effect into a base parameter at
/// its bound (on drag 1000 the base ends at γ_V = 1e-3, and the drag refit from there
/// stops at 254 with χ² 11.1 on the noise-free series); on that series they did not
/// change the result (docs/DATA_LOOP.md, session 6).
pub fn fit_candidate(
    obj: &Objective,
    cache: &SimCache,
    base: &FitResult,
    base_starts: &[Vec<f64>],
    cand: &Candidate,
    opts: FitOptions,
    per_side: usize,
) -> ModelFit {
    let t = Instant::now();
    let mut specs = base.specs.clone();
    specs.extend(cand.params.iter().cloned());
    let extras = cand.starts(per_side);
    let with = |b: &[f64], extra: &[f64]| -> Vec<f64> { b.iter().chain(extra).copied().collect() };
    let mut starts = vec![with(base.values(), &extras[0])];
    let others: Vec<Vec<f64>> = std::iter::once(base.values())
        .chain(base_starts.iter().map(|b| b.as_slice()))
        .flat_map(|b| extras[1..].iter().map(move |e| with(b, e)))
        .collect();
    let screening = others.len();
    let screened = others
        .into_par_iter()
        .map(|v| (evaluate(obj, cache, &specs, &v).chi2(), v))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    starts.extend(screened.map(|(_, v)| v));
    let mut f = fit(obj, cache, &specs, &starts, opts);
    f.evaluations += screening;
    f.seconds = t.elapsed().as_secs_f64();
    ModelFit::new(&cand.name, obj, f, t.elapsed().as_secs_f64())
}

/// Every candidate's refit from the base fit `base` (in parallel), with a progress line
/// as each ends.
pub fn fit_candidates(
    obj: &Objective,
    cache: &SimCache,
    opts: &LoopOptions,
    base: &ModelFit,
) -> Vec<ModelFit> {
    let starts = base_starts(obj, opts);
    let done = std::sync::atomic::AtomicUsize::new(0);
    opts.candidates
        .par_iter()
        .map(|c| {
            let m = fit_candidate(
                obj,
                cache,
                &base.fit,
                &starts,
                c,
                opts.candidate_fit,
                opts.candidate_starts_per_side,
            );
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            cache.stage(&format!(
                "candidate refits ({k} of {}; {} ended at χ² {:.2})",
                opts.candidates.len(),
                c.name,
                m.fit.chi2()
            ));
            m
        })
        .collect()
}

/// The whole loop.
pub fn diagnose(data: &Series, config: &Config, opts: &LoopOptions) -> Diagnosis {
    diagnose_with(data, config, opts, &SimCache::default())
}

/// [`diagnose`] with a given cache, e.g. [`SimCache::reporting`] for progress lines.
pub fn diagnose_with(
    data: &Series,
    config: &Config,
    opts: &LoopOptions,
    cache: &SimCache,
) -> Diagnosis {
    let wall = Instant::now();
    let obj = Objective::new(fit_config(config, data, opts), data.clone(), opts.noise);
    let base = fit_base(&obj, cache, opts);
    cache.stage(&format!("base χ² {:.2}; candidate refits", base.fit.chi2()));
    let candidates = fit_candidates(&obj, cache, opts, &base);
    let (base, candidates) = repolish_base(&obj, cache, opts, base, candidates);
    cache.stage("calibration (parametric bootstrap under the base fit)");
    let calibration = calibrate(
        &obj,
        cache,
        &base.fit,
        &opts.candidates,
        opts.replicates,
        opts.false_claim_rate,
        0x5eed,
    );
    let verdict = select(&base, &candidates, calibration.threshold);
    cache.stage("detection limits of every candidate at the base fit");
    let detection = detection_limits(
        &obj,
        cache,
        &base.fit,
        &opts.candidates,
        calibration.threshold,
    );
    Diagnosis {
        base,
        candidates,
        calibration,
        detection,
        verdict,
        simulations: cache.count(),
        sim_seconds: cache.sim_seconds(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        options: opts.clone(),
        objective: obj,
    }
}

/// A candidate's refit also moves the base parameters, and may find a lower base χ²
/// than the base fit did (then its ΔBIC would credit the effect with the base's
/// misfit). The base is refitted from every candidate's base parameters; if that lowers
/// it, each candidate keeps the better of its own optimum and the new base optimum with
/// the effect off (a point of its own parameter space), so it stays nested.
fn repolish_base(
    obj: &Objective,
    cache: &SimCache,
    opts: &LoopOptions,
    base: ModelFit,
    candidates: Vec<ModelFit>,
) -> (ModelFit, Vec<ModelFit>) {
    cache.stage("base refit from the candidates' base parameters");
    let k = base.k;
    // The base model at each candidate's base parameters (one simulation each); the
    // refit starts from the two lowest.
    let mut screened: Vec<(f64, Vec<f64>)> = candidates
        .par_iter()
        .map(|c| {
            let v = c.fit.values()[..k].to_vec();
            (evaluate(obj, cache, &opts.base, &v).chi2(), v)
        })
        .collect();
    screened.sort_by(|a, b| a.0.total_cmp(&b.0));
    let starts: Vec<Vec<f64>> = screened.into_iter().take(2).map(|(_, v)| v).collect();
    let t = Instant::now();
    let refit = fit(obj, cache, &opts.base, &starts, opts.base_refit);
    if refit.chi2() >= base.fit.chi2() {
        return (base, candidates);
    }
    let new_base = ModelFit::new("base", obj, refit, base.seconds + t.elapsed().as_secs_f64());
    let candidates = candidates
        .into_iter()
        .zip(&opts.candidates)
        .map(|(m, cand)| {
            if m.fit.chi2() <= new_base.fit.chi2() {
                return m;
            }
            let mut f = m.fit.clone();
            let values: Vec<f64> = new_base
                .fit
                .values()
                .iter()
                .copied()
                .chain(cand.off_values())
                .collect();
            f.best = evaluate(obj, cache, &f.specs, &values);
            f.jacobian_u = jacobian_u(obj, cache, &f.specs, &f.best);
            f.termination = "the base refit ended lower: effect off at the new base optimum".into();
            ModelFit::new(&m.name, obj, f, m.seconds)
        })
        .collect();
    (new_base, candidates)
}

/// Refuses a series the loop cannot use, before any simulation: frames before ablation
/// (the first frame is the reference A(t_ab)), a reference area that is not positive, and
/// fewer residuals (every frame after the first) than the `k` fitted parameters plus
/// one, since χ²/(n − k) and the residual tests need a positive number of degrees of
/// freedom (and the Jacobian's SVD a non-empty matrix).
pub fn check_data(data: &Series, k: usize) -> Result<(), String> {
    let src = &data.source;
    let Some(&t0) = data.times_s.first() else {
        return Err(format!("{src}: no frames"));
    };
    if t0 < 0.0 {
        return Err(format!(
            "{src}: the first frame is at {} min, before ablation; times are after \
             ablation (≥ 0), and the first frame is the reference area A(t_ab)",
            t0 / 60.0
        ));
    }
    if data.values[0] <= 0.0 {
        return Err(format!(
            "{src}: the first frame's area is {} %, but every frame is compared relative \
             to it; it must be > 0",
            100.0 * data.values[0]
        ));
    }
    let n = data.times_s.len() - 1;
    if n <= k {
        return Err(format!(
            "{src}: {} frames give n = {n} residuals (the first frame is the reference) for \
             k = {k} fitted parameters; the fit needs n > k, i.e. at least {} frames",
            data.times_s.len(),
            k + 2
        ));
    }
    Ok(())
}

/// The most parameters any fit of the loop has: the base, plus the largest candidate.
pub fn max_parameters(opts: &LoopOptions) -> usize {
    opts.base.len()
        + opts
            .candidates
            .iter()
            .map(|c| c.params.len())
            .max()
            .unwrap_or(0)
}
