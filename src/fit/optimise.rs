//! Weighted least squares over simulations: Levenberg–Marquardt (the `levenberg-marquardt`
//! crate) with a forward-difference Jacobian whose columns are simulated in parallel,
//! and a multi-start wrapper.

use super::observation::{simulate, weighted_residuals, NoiseModel, Trajectory};
use super::params::{apply, ParamSpec};
use crate::config::Config;
use crate::data::Series;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Everything a fit needs besides the parameters.
#[derive(Clone, Debug)]
pub struct Objective {
    /// The configuration every trial starts from (resolution, protocol, fixed parameters).
    pub config: Config,
    pub data: Series,
    pub sigma: Vec<f64>,
    pub noise: NoiseModel,
}

impl Objective {
    pub fn new(config: Config, data: Series, noise: NoiseModel) -> Self {
        let sigma = noise.sigmas(&data);
        Self {
            config,
            data,
            sigma,
            noise,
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
    /// Best χ² evaluated so far and, when reporting, the start and last report time.
    progress: Mutex<Progress>,
}

#[derive(Default)]
struct Progress {
    report: bool,
    best_chi2: Option<f64>,
    started: Option<std::time::Instant>,
    last: Option<std::time::Instant>,
}

impl SimCache {
    /// A cache that prints a line to stderr every few seconds while the loop runs:
    /// simulations done and the best χ² so far, so a minutes-long loop is not silent.
    pub fn reporting() -> SimCache {
        let c = SimCache::default();
        let mut p = c.progress.lock().expect("progress lock");
        p.report = true;
        p.started = Some(std::time::Instant::now());
        drop(p);
        c
    }

    /// Records an evaluated χ², and reports if due.
    pub fn note_chi2(&self, chi2: f64) {
        let mut p = self.progress.lock().expect("progress lock");
        if chi2.is_finite() && p.best_chi2.is_none_or(|b| chi2 < b) {
            p.best_chi2 = Some(chi2);
        }
        if !p.report {
            return;
        }
        let now = std::time::Instant::now();
        if p.last
            .is_some_and(|l| now.duration_since(l).as_secs_f64() < 5.0)
        {
            return;
        }
        p.last = Some(now);
        let elapsed = p
            .started
            .map_or(0.0, |s| now.duration_since(s).as_secs_f64());
        let best = p
            .best_chi2
            .map_or("none yet".to_owned(), |b| format!("{b:.1}"));
        eprintln!(
            "{} simulations in {elapsed:.0} s, best χ² so far {best}",
            self.count()
        );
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
        residuals: vec![super::observation::PENALTY; obj.n_obs()],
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
            let residuals = weighted_residuals(&prediction, &obj.data, &obj.sigma);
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

struct Problem<'a> {
    obj: &'a Objective,
    cache: &'a SimCache,
    specs: &'a [ParamSpec],
    z: DVector<f64>,
    best: Mutex<Option<Evaluation>>,
}

impl Problem<'_> {
    fn values(&self, z: &DVector<f64>) -> Vec<f64> {
        self.specs
            .iter()
            .zip(z.iter())
            .map(|(s, &z)| s.from_z(z))
            .collect()
    }

    fn eval_z(&self, z: &DVector<f64>) -> Evaluation {
        let e = evaluate(self.obj, self.cache, self.specs, &self.values(z));
        let mut best = self.best.lock().expect("best lock");
        if best.as_ref().is_none_or(|b| e.chi2() < b.chi2()) {
            *best = Some(e.clone());
        }
        e
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, z: &DVector<f64>) {
        self.z.copy_from(z);
    }

    fn params(&self) -> DVector<f64> {
        self.z.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        Some(DVector::from_vec(self.eval_z(&self.z).residuals))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let base = self.eval_z(&self.z).residuals;
        let cols: Vec<Vec<f64>> = (0..self.z.len())
            .into_par_iter()
            .map(|j| {
                let h = self.specs[j].fd_step(self.z[j]);
                let mut zp = self.z.clone();
                zp[j] += h;
                let r = self.eval_z(&zp).residuals;
                r.iter().zip(&base).map(|(a, b)| (a - b) / h).collect()
            })
            .collect();
        Some(DMatrix::from_fn(base.len(), cols.len(), |i, j| cols[j][i]))
    }
}

/// The outcome of one least-squares fit.
#[derive(Clone, Debug)]
pub struct FitResult {
    pub specs: Vec<ParamSpec>,
    pub best: Evaluation,
    /// Jacobian of the weighted residuals with respect to u (ln value for scale
    /// parameters) at the optimum.
    pub jacobian_u: DMatrix<f64>,
    pub termination: String,
    /// Starts tried and the χ² each ended at.
    pub start_chi2: Vec<f64>,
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
pub struct LmOptions {
    /// Approximate budget of accepted-or-rejected trial steps (each one simulation, plus
    /// a Jacobian of one simulation per parameter after each accepted step).
    pub max_steps: usize,
}

/// Levenberg–Marquardt from each start in parallel; the best end point wins. Returns
/// the fit with the Jacobian in u at the optimum (one more Jacobian, mostly cached).
pub fn fit(
    obj: &Objective,
    cache: &SimCache,
    specs: &[ParamSpec],
    starts: &[Vec<f64>],
    opts: LmOptions,
) -> FitResult {
    let n = specs.len();
    let runs: Vec<(Evaluation, String)> = starts
        .par_iter()
        .map(|start| {
            let z = DVector::from_iterator(n, specs.iter().zip(start).map(|(s, &v)| s.to_z(v)));
            let problem = Problem {
                obj,
                cache,
                specs,
                z,
                best: Mutex::new(None),
            };
            let lm = LevenbergMarquardt::new()
                .with_patience(opts.max_steps.div_ceil(n + 1).max(1))
                .with_ftol(1e-4)
                .with_xtol(1e-4)
                .with_stepbound(1.0);
            let (problem, report) = lm.minimize(problem);
            let best = problem.best.into_inner().expect("best lock");
            let best = best.unwrap_or_else(|| evaluate(obj, cache, specs, start));
            (best, format!("{:?}", report.termination))
        })
        .collect();
    let start_chi2 = runs.iter().map(|(e, _)| e.chi2()).collect();
    let (best, termination) = runs
        .into_iter()
        .min_by(|a, b| a.0.chi2().total_cmp(&b.0.chi2()))
        .expect("at least one start");
    let jacobian_u = jacobian_u(obj, cache, specs, &best);
    FitResult {
        specs: specs.to_vec(),
        best,
        jacobian_u,
        termination,
        start_chi2,
    }
}

/// Forward differences in u at an evaluated point (5 % for scale parameters).
pub fn jacobian_u(
    obj: &Objective,
    cache: &SimCache,
    specs: &[ParamSpec],
    at: &Evaluation,
) -> DMatrix<f64> {
    let cols: Vec<Vec<f64>> = (0..specs.len())
        .into_par_iter()
        .map(|j| {
            let s = &specs[j];
            let u = s.to_u(at.values[j]);
            let (lo, hi) = (s.to_u(s.lo), s.to_u(s.hi));
            let h0 = if s.scale == super::params::Scale::Log {
                0.05
            } else {
                0.02 * (hi - lo)
            };
            // Step away from a bound rather than across it.
            let h = if u + h0 > hi { -h0 } else { h0 };
            let mut v = at.values.clone();
            v[j] = match s.scale {
                super::params::Scale::Log => (u + h).exp(),
                super::params::Scale::Linear => u + h,
            };
            let r = evaluate(obj, cache, specs, &v).residuals;
            r.iter()
                .zip(&at.residuals)
                .map(|(a, b)| (a - b) / h)
                .collect()
        })
        .collect();
    DMatrix::from_fn(at.residuals.len(), specs.len(), |i, j| cols[j][i])
}
