//! Weighted least squares over simulations: space-filling starts, then the projected
//! Levenberg–Marquardt of [`super::lm`] from the best of them and from the given starts.

use super::lm::{self, Bounds, LmOptions};
use super::observation::{
    patch_capacity, simulate, weighted_residuals, FrameCosts, NoiseModel, Trajectory,
};
use super::params::{apply, ParamSpec};
use super::progress::{Progress, Sink};
use crate::config::Config;
use crate::data::Series;
use nalgebra::DMatrix;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Everything a fit needs besides the parameters.
#[derive(Clone, Debug)]
pub struct Objective {
    /// The configuration every trial starts from (resolution, protocol, fixed parameters).
    pub config: Config,
    pub data: Series,
    pub sigma: Vec<f64>,
    pub noise: NoiseModel,
    /// What a frame costs that a run does not predict (more than any complete run's misfit).
    pub costs: FrameCosts,
}

impl Objective {
    pub fn new(config: Config, data: Series, noise: NoiseModel) -> Self {
        let sigma = noise.sigmas(&data);
        // A configuration whose tissue cannot be built fails every run; the data's own
        // range then bounds the (unused) complete runs.
        let capacity = patch_capacity(&config).unwrap_or(0.0);
        let costs = FrameCosts::new(&data, &sigma, capacity);
        Self {
            config,
            data,
            sigma,
            noise,
            costs,
        }
    }

    /// Frames that enter χ² (all but the normalisation frame).
    pub fn n_obs(&self) -> usize {
        self.data.len().saturating_sub(1)
    }
}

/// Simulations shared by every fit of one loop: a trial that sets the same simulated
/// parameters (e.g. an offset-only Jacobian column, or a candidate refit starting from
/// the base optimum) is not run twice.
#[derive(Default)]
pub struct SimCache {
    runs: Mutex<HashMap<String, Arc<Result<Trajectory, String>>>>,
    pub simulations: AtomicUsize,
    pub seconds: Mutex<f64>,
    /// Best χ² evaluated so far, the stage, and where progress lines go (if anywhere).
    progress: Mutex<Progress>,
}

impl SimCache {
    /// A cache that prints a line to stderr every 5 s while the loop runs: stage,
    /// simulations done and the best χ² so far, so a minutes-long loop is not silent.
    pub fn reporting() -> SimCache {
        SimCache::reporting_to(Box::new(|l: &str| eprintln!("{l}")), Duration::from_secs(5))
    }

    /// A cache that writes progress lines to `sink`: one at each stage, and one with
    /// the simulations done and the best χ² at most every `every` (item 7).
    pub fn reporting_to(sink: Sink, every: Duration) -> SimCache {
        SimCache {
            progress: Mutex::new(Progress::to(sink, every)),
            ..SimCache::default()
        }
    }

    /// Records an evaluated χ², and reports if due.
    pub fn note_chi2(&self, chi2: f64) {
        // The count is read under the lock, so the lines' counts never go down.
        let mut p = self.progress.lock().expect("progress lock");
        p.note_chi2(chi2, self.count());
    }

    /// Names the loop's current stage, with a line at once when reporting.
    pub fn stage(&self, what: &str) {
        // The count is read under the lock, so the lines' counts never go down.
        let mut p = self.progress.lock().expect("progress lock");
        p.stage(what, self.count());
    }

    pub fn trajectory(&self, config: &Config) -> Arc<Result<Trajectory, String>> {
        let key = config_key(config);
        if let Some(t) = self.runs.lock().expect("cache lock").get(&key) {
            return t.clone();
        }
        let start = std::time::Instant::now();
        let t = Arc::new(simulate(config));
        *self.seconds.lock().expect("timer lock") += start.elapsed().as_secs_f64();
        self.simulations.fetch_add(1, Ordering::Relaxed);
        self.runs.lock().expect("cache lock").insert(key, t.clone());
        t
    }

    /// Total wall time spent inside simulations, summed over threads [s].
    pub fn sim_seconds(&self) -> f64 {
        *self.seconds.lock().expect("timer lock")
    }

    pub fn count(&self) -> usize {
        self.simulations.load(Ordering::Relaxed)
    }
}

fn config_key(c: &Config) -> String {
    // The TOML text is an exact image of every setting (shortest round-trip floats).
    toml::to_string(c).unwrap_or_else(|_| format!("{c:?}"))
}

/// One evaluated parameter vector.
#[derive(Clone, Debug)]
pub struct Evaluation {
    pub values: Vec<f64>,
    pub residuals: Vec<f64>,
    pub prediction: Vec<Option<f64>>,
    pub trajectory: Option<Arc<Trajectory>>,
    pub failure: Option<String>,
}

impl Evaluation {
    pub fn chi2(&self) -> f64 {
        self.residuals.iter().map(|r| r * r).sum()
    }
}

/// Simulates `values` of `specs` and compares with the data.
pub fn evaluate(
    obj: &Objective,
    cache: &SimCache,
    specs: &[ParamSpec],
    values: &[f64],
) -> Evaluation {
    let offset = specs
        .iter()
        .zip(values)
        .find(|(s, _)| s.is_offset())
        .map_or(0.0, |(_, &v)| v);
    let failed = |msg: String| Evaluation {
        values: values.to_vec(),
        residuals: vec![obj.costs.missing; obj.n_obs()],
        prediction: vec![None; obj.data.len()],
        trajectory: None,
        failure: Some(msg),
    };
    let config = match apply(&obj.config, specs, values) {
        Ok(c) => c,
        Err(e) => return failed(e),
    };
    match &*cache.trajectory(&config) {
        Err(e) => failed(e.clone()),
        Ok(t) => {
            let prediction = t.observe(&obj.data.times_s, offset);
            let residuals = weighted_residuals(&prediction, &obj.data, &obj.sigma, &obj.costs);
            cache.note_chi2(residuals.iter().map(|r| r * r).sum());
            Evaluation {
                values: values.to_vec(),
                residuals,
                prediction,
                trajectory: Some(Arc::new(t.clone())),
                failure: t.failure.clone(),
            }
        }
    }
}

/// The outcome of one least-squares fit.
#[derive(Clone, Debug)]
pub struct FitResult {
    pub specs: Vec<ParamSpec>,
    pub best: Evaluation,
    /// Jacobian of the weighted residuals with respect to u (ln value for scale
    /// parameters, the magnitude's u for an effect) at the optimum.
    pub jacobian_u: DMatrix<f64>,
    pub termination: String,
    /// Starts refined by Levenberg–Marquardt and the χ² each ended at.
    pub start_chi2: Vec<f64>,
    /// Objective evaluations of this fit (simulations or cache hits) and its wall time.
    pub evaluations: usize,
    pub seconds: f64,
}

impl FitResult {
    pub fn chi2(&self) -> f64 {
        self.best.chi2()
    }
    pub fn values(&self) -> &[f64] {
        &self.best.values
    }
    pub fn value(&self, key: &str) -> Option<f64> {
        self.specs
            .iter()
            .position(|s| s.key == key)
            .map(|i| self.best.values[i])
    }
}

/// Controls of a fit.
#[derive(Clone, Copy, Debug)]
pub struct FitOptions {
    pub lm: LmOptions,
    /// Halton points of the parameter box evaluated before refining (one evaluation
    /// each), and how many of the best of them Levenberg–Marquardt refines besides the
    /// given starts.
    pub space_filling: usize,
    pub refine_best: usize,
    /// Restart from the best end point with central differences.
    pub polish: bool,
    /// With resolved steps ([`LmOptions::resolution`]): the polish starts from the
    /// resolved steps the best run ended with, instead of the scale's step (session 17).
    pub reuse_steps: bool,
}

impl FitOptions {
    /// Refine the given starts only.
    pub fn local(max_iterations: usize) -> Self {
        Self {
            lm: LmOptions {
                max_iterations,
                ..LmOptions::default()
            },
            space_filling: 0,
            refine_best: 0,
            polish: false,
            reuse_steps: false,
        }
    }

    /// Bound-aware steps ([`LmOptions::bound_aware`]) instead of clamped ones.
    pub fn bound_aware(self) -> Self {
        Self {
            lm: LmOptions {
                bound_aware: true,
                ..self.lm
            },
            ..self
        }
    }

    /// Difference steps from the data's resolution ([`LmOptions::resolution`]): each u
    /// moved by `c` noise σ of weighted prediction, at most the scale's step.
    pub fn resolved(self, c: f64) -> Self {
        Self {
            lm: LmOptions {
                resolution: Some(c),
                ..self.lm
            },
            ..self
        }
    }

    /// The polish starts from the best run's resolved steps ([`FitOptions::reuse_steps`]).
    pub fn reusing_steps(self) -> Self {
        Self {
            reuse_steps: true,
            ..self
        }
    }

    /// Difference Jacobians every `every` accepted steps, secant updates in between
    /// ([`LmOptions::refresh_every`]).
    pub fn refreshing_every(self, every: usize) -> Self {
        Self {
            lm: LmOptions {
                refresh_every: every,
                ..self.lm
            },
            ..self
        }
    }
}

fn bounds(specs: &[ParamSpec]) -> Bounds {
    let (lo, hi) = specs.iter().map(|s| s.u_bounds()).unzip();
    Bounds {
        lo,
        hi,
        step: specs.iter().map(|s| s.fd_step()).collect(),
    }
}

fn to_values(specs: &[ParamSpec], u: &[f64]) -> Vec<f64> {
    specs.iter().zip(u).map(|(s, &u)| s.from_u(u)).collect()
}

/// Levenberg–Marquardt from each given start and from the best space-filling points, in
/// parallel; the best end point wins. `starts` are values, not u.
pub fn fit(
    obj: &Objective,
    cache: &SimCache,
    specs: &[ParamSpec],
    starts: &[Vec<f64>],
    opts: FitOptions,
) -> FitResult {
    let clock = std::time::Instant::now();
    let b = bounds(specs);
    let residuals = |u: &[f64]| evaluate(obj, cache, specs, &to_values(specs, u)).residuals;
    let mut starts_u: Vec<Vec<f64>> = starts
        .iter()
        .map(|v| specs.iter().zip(v).map(|(s, &x)| s.to_u(x)).collect())
        .collect();
    let mut evaluations = 0;
    if opts.space_filling > 0 {
        let mut screened: Vec<(f64, Vec<f64>)> = lm::halton_points(&b, opts.space_filling)
            .into_par_iter()
            .map(|u| (residuals(&u).iter().map(|r| r * r).sum(), u))
            .collect();
        evaluations += screened.len();
        screened.sort_by(|a, c| a.0.total_cmp(&c.0));
        starts_u.extend(screened.into_iter().take(opts.refine_best).map(|(_, u)| u));
    }
    let runs: Vec<lm::LmOutcome> = starts_u
        .par_iter()
        .map(|u0| lm::minimise(&residuals, &b, u0, opts.lm))
        .collect();
    evaluations += runs.iter().map(|r| r.evaluations).sum::<usize>();
    let chi2 = |r: &lm::LmOutcome| r.residuals.iter().map(|x| x * x).sum::<f64>();
    let start_chi2 = runs.iter().map(chi2).collect();
    let mut best = runs
        .into_iter()
        .min_by(|a, c| chi2(a).total_cmp(&chi2(c)))
        .expect("at least one start");
    if opts.polish {
        // Forward differences carry an O(h) error that can stop LM short of the
        // optimum along a curved ridge; a restart with central differences removes it.
        let central = LmOptions {
            central: true,
            ..opts.lm
        };
        // With resolved steps, the end point's own steps start the polish (the scale's
        // step would measure each column twice more before it is resolved again).
        let h0 = if opts.lm.resolution.is_some() && opts.reuse_steps {
            best.steps.clone()
        } else {
            b.step.clone()
        };
        let polished = lm::minimise_from_steps(&residuals, &b, &best.u, &h0, central);
        evaluations += polished.evaluations;
        if chi2(&polished) <= chi2(&best) {
            best = polished;
        }
    }
    FitResult {
        specs: specs.to_vec(),
        best: evaluate(obj, cache, specs, &to_values(specs, &best.u)),
        jacobian_u: best.jacobian,
        termination: format!("{} after {} iterations", best.termination, best.iterations),
        start_chi2,
        evaluations,
        seconds: clock.elapsed().as_secs_f64(),
    }
}

/// Forward differences in u at an evaluated point (stepping inwards at an upper bound).
pub fn jacobian_u(
    obj: &Objective,
    cache: &SimCache,
    specs: &[ParamSpec],
    at: &Evaluation,
) -> DMatrix<f64> {
    let u: Vec<f64> = specs
        .iter()
        .zip(&at.values)
        .map(|(s, &v)| s.to_u(v))
        .collect();
    let residuals = |u: &[f64]| evaluate(obj, cache, specs, &to_values(specs, u)).residuals;
    lm::jacobian(&residuals, &bounds(specs), &u, &at.residuals)
}
