//! Projected Levenberg–Marquardt in a box, with a forward-difference Jacobian whose
//! columns are evaluated in parallel.
//!
//! Bounds are part of the problem, not of a change of variables: a parameter at a bound
//! whose gradient points outwards is held there for the step (an active set), so the
//! exact "off" value of an effect can be reached, kept and left again. The best point
//! evaluated is what the fit returns, so a fit never ends worse than its start.

use nalgebra::{DMatrix, DVector};

mod differences;
use differences::{differences, Evaluated, Steps};
pub use differences::{jacobian, resolved_step};

/// Controls of one Levenberg–Marquardt run.
#[derive(Clone, Copy, Debug)]
pub struct LmOptions {
    /// Accepted steps at most (each costs one Jacobian: one evaluation per parameter).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers χ² by less than this (χ² units: 1 is a 1σ
    /// change of one frame, so 1e-3 is far below what matters for a decision).
    pub chi2_tol: f64,
    /// Stop when the step is below this in every u.
    pub step_tol: f64,
    /// Central differences (two evaluations per parameter instead of one): no O(h)
    /// error in the gradient, for a last refinement where forward differences stall.
    pub central: bool,
    /// Accepted steps between two difference Jacobians; in between, the Jacobian is
    /// updated by Broyden's rank-one secant formula at no simulation. 1 = differences
    /// after every step. A stale Jacobian never ends the run: convergence and a step
    /// without descent are only accepted on a fresh one, and the returned Jacobian is
    /// always a difference one.
    pub refresh_every: usize,
    /// Bound-aware steps ([`bounded_step`]): a parameter whose damped step would leave
    /// the box is put on the bound it crosses and the others' step is solved again with
    /// it held there. Off: the step is clamped to the box, which keeps the others'
    /// components as if the clamped one had moved the whole way (along a ridge, a step
    /// that ends far from the box's minimum); every loop figure up to session 11 was
    /// measured with the clamp.
    pub bound_aware: bool,
    /// Difference steps from the data's resolution ([`resolved_step`]): `Some(c)` steps
    /// each u by c / |J_j| (the change that moves the weighted prediction by c noise σ in
    /// norm, c = 1 the parameter's own standard error with the others held), capped at
    /// the scale's step of [`Bounds::step`] and floored at 1 % of it; a column measured
    /// with a step more than twice its resolved one is measured again at it. `None`:
    /// the scale's fixed step (2 % of a scale parameter), with which every loop figure up
    /// to session 15 was measured; over a 2 % step of ε_w the measured series' χ² changes
    /// by 140–230, so its forward difference carries the curvature and LM stalls
    /// (docs/DATA_LOOP.md, session 16).
    pub resolution: Option<f64>,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            chi2_tol: 1e-3,
            step_tol: 1e-4,
            central: false,
            refresh_every: 1,
            bound_aware: false,
            resolution: None,
        }
    }
}

/// The box of u and the finite-difference step of each u (with
/// [`LmOptions::resolution`], the largest step and the start of the adapted ones).
#[derive(Clone, Debug)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub step: Vec<f64>,
}

impl Bounds {
    fn clamp(&self, u: &mut [f64]) {
        for (j, x) in u.iter_mut().enumerate() {
            *x = x.clamp(self.lo[j], self.hi[j]);
        }
    }
}

#[derive(Clone, Debug)]
pub struct LmOutcome {
    pub u: Vec<f64>,
    pub residuals: Vec<f64>,
    /// Forward-difference Jacobian of the residuals in u at `u`.
    pub jacobian: DMatrix<f64>,
    pub evaluations: usize,
    pub iterations: usize,
    pub termination: String,
    /// The difference steps of that Jacobian (with [`LmOptions::resolution`], the
    /// resolved ones): a further run from `u` can start from them
    /// ([`minimise_from_steps`]) instead of measuring them again.
    pub steps: Vec<f64>,
}

/// Damping below which a step is close to the undamped Gauss–Newton step.
const NEAR_GAUSS_NEWTON: f64 = 1e-2;

fn chi2(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// The damped Gauss–Newton step over the free parameters; `None` if the damped normal
/// matrix is not positive definite (then more damping is needed).
fn damped_step(jac: &DMatrix<f64>, r: &[f64], free: &[usize], lambda: f64) -> Option<Vec<f64>> {
    let jf = jac.select_columns(free);
    let rv = DVector::from_column_slice(r);
    let a = jf.transpose() * &jf;
    let g = jf.transpose() * rv;
    let scale = a.diagonal().max().max(1e-300);
    let mut m = a.clone();
    for k in 0..free.len() {
        // Marquardt's scaling, with a floor so that a column without effect (a
        // parameter invisible at this point) does not make the matrix singular.
        m[(k, k)] += lambda * a[(k, k)].max(1e-9 * scale);
    }
    let step = m.cholesky()?.solve(&(-g));
    let mut full = vec![0.0; jac.ncols()];
    for (k, &j) in free.iter().enumerate() {
        full[j] = step[k];
    }
    Some(full)
}

/// The damped step over `free` with every parameter whose step would leave the box put
/// on the bound it crosses, and the step of the others solved again with those held
/// there (the residual shifted by their part of the linear model). Each pass holds at
/// least one more parameter, so there are at most `free.len()` passes; for λ → 0 on a
/// linear problem whose held set is the box minimum's, the step lands on that minimum,
/// which a clamped step does not when the held parameter is correlated with the others.
pub fn bounded_step(
    jac: &DMatrix<f64>,
    r: &[f64],
    u: &[f64],
    b: &Bounds,
    free: &[usize],
    lambda: f64,
) -> Option<Vec<f64>> {
    let mut free = free.to_vec();
    let mut held = vec![0.0; u.len()];
    loop {
        if free.is_empty() {
            return Some(held);
        }
        let shift = jac * DVector::from_column_slice(&held);
        let shifted: Vec<f64> = r.iter().zip(shift.iter()).map(|(a, c)| a + c).collect();
        let mut step = damped_step(jac, &shifted, &free, lambda)?;
        let crossing: Vec<usize> = free
            .iter()
            .copied()
            .filter(|&j| u[j] + step[j] > b.hi[j] || u[j] + step[j] < b.lo[j])
            .collect();
        if crossing.is_empty() {
            // The damped step is 0 for every parameter not free, held ones included.
            for (x, h) in step.iter_mut().zip(&held) {
                *x += h;
            }
            return Some(step);
        }
        for &j in &crossing {
            held[j] = (u[j] + step[j]).clamp(b.lo[j], b.hi[j]) - u[j];
        }
        free.retain(|j| !crossing.contains(j));
    }
}

/// Parameters a step may move: not at a bound that the gradient pushes against.
fn free_set(jac: &DMatrix<f64>, r: &[f64], u: &[f64], b: &Bounds) -> Vec<usize> {
    let g = jac.transpose() * DVector::from_column_slice(r);
    (0..u.len())
        .filter(|&j| !((u[j] <= b.lo[j] && g[j] > 0.0) || (u[j] >= b.hi[j] && g[j] < 0.0)))
        .collect()
}

/// Broyden's rank-one update of `jac` for the step `s` that changed the residuals by `dr`:
/// the secant condition J·s = Δr holds afterwards, directions orthogonal to s keep their
/// columns.
fn broyden_update(jac: &mut DMatrix<f64>, s: &[f64], dr: &[f64]) {
    let s = DVector::from_column_slice(s);
    let ss = s.norm_squared();
    if ss <= 0.0 {
        return;
    }
    let mismatch = DVector::from_column_slice(dr) - &*jac * &s;
    *jac += mismatch * s.transpose() / ss;
}

/// One damped trial sequence from `u`: the first step that lowers χ², with the damping
/// adapted; `Err(true)` if the step fell below the tolerance, `Err(false)` if no damping
/// gave descent.
#[allow(clippy::too_many_arguments)]
fn descend<F>(
    f: &F,
    b: &Bounds,
    jac: &DMatrix<f64>,
    u: &[f64],
    r: &[f64],
    c2: f64,
    lambda: &mut f64,
    opts: &LmOptions,
    evaluations: &mut usize,
) -> Result<(Vec<f64>, Vec<f64>, f64), bool>
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    let free = free_set(jac, r, u, b);
    for _ in 0..12 {
        let step = if opts.bound_aware {
            bounded_step(jac, r, u, b, &free, *lambda)
        } else {
            damped_step(jac, r, &free, *lambda)
        };
        let Some(step) = step else {
            *lambda *= 10.0;
            continue;
        };
        let mut ut: Vec<f64> = u.iter().zip(&step).map(|(a, d)| a + d).collect();
        b.clamp(&mut ut);
        if ut.iter().zip(u).all(|(a, c)| (a - c).abs() < opts.step_tol) {
            return Err(true);
        }
        let rt = f(&ut);
        *evaluations += 1;
        let ct = chi2(&rt);
        if ct < c2 {
            *lambda = (*lambda / 3.0).max(1e-9);
            return Ok((ut, rt, ct));
        }
        *lambda *= 4.0;
    }
    Err(false)
}

/// The Jacobian a run steps with: differences, or secant-updated since the last ones.
struct Linearisation {
    jac: DMatrix<f64>,
    /// The difference steps the next Jacobian starts from.
    steps: Steps,
    /// Whether `jac` is a difference Jacobian at the current point.
    fresh: bool,
    since_refresh: usize,
    evaluations: usize,
}

impl Linearisation {
    /// Difference Jacobian at `u`; returns a shifted point below χ² at `u`, if any.
    fn refresh<F>(
        &mut self,
        f: &F,
        b: &Bounds,
        u: &[f64],
        r: &[f64],
        opts: &LmOptions,
    ) -> Option<Evaluated>
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        let d = differences(f, b, &self.steps, u, r, opts.central, opts.chi2_tol);
        self.jac = d.jac;
        self.steps.h = d.steps;
        self.evaluations += d.evaluations;
        self.fresh = true;
        self.since_refresh = 0;
        d.better
    }
}

/// A run in progress: the current point, its residuals and χ², the Jacobian it steps
/// with, the damping and the steps taken so far.
struct Search {
    u: Vec<f64>,
    r: Vec<f64>,
    c2: f64,
    lin: Linearisation,
    lambda: f64,
    iterations: usize,
}

impl Search {
    /// At `u0` in the box, with a difference Jacobian there (and at a lower shifted point
    /// of it, if any).
    fn start<F>(f: &F, b: &Bounds, u0: &[f64], h0: &[f64], opts: &LmOptions) -> Search
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        let mut u = u0.to_vec();
        b.clamp(&mut u);
        let r = f(&u);
        let c2 = chi2(&r);
        let lin = Linearisation {
            jac: DMatrix::zeros(0, 0),
            steps: Steps {
                h: h0.to_vec(),
                resolution: opts.resolution,
            },
            fresh: false,
            since_refresh: 0,
            evaluations: 1,
        };
        let mut search = Search {
            u,
            r,
            c2,
            lin,
            lambda: 1e-3,
            iterations: 0,
        };
        search.refresh_and_take_better(f, b, opts);
        search
    }

    /// A difference Jacobian at the current point, and a move to a lower shifted point
    /// of it, if any (returns true).
    fn refresh_and_take_better<F>(&mut self, f: &F, b: &Bounds, opts: &LmOptions) -> bool
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        let better = self.lin.refresh(f, b, &self.u, &self.r, opts);
        self.take_better(better)
    }

    /// Moves to a lower point that a difference Jacobian evaluated (a step along one
    /// axis): the Jacobian already satisfies the secant condition along it, so it is
    /// kept, marked stale.
    fn take_better(&mut self, better: Option<Evaluated>) -> bool {
        let Some((ub, rb)) = better else {
            return false;
        };
        self.c2 = chi2(&rb);
        (self.u, self.r) = (ub, rb);
        self.lin.fresh = false;
        self.lin.since_refresh = 1;
        true
    }

    /// Moves to the accepted step's point `(ut, rt)`, with a difference Jacobian there
    /// when due (and then to a lower shifted point of it, if any: returns true) or a
    /// secant update.
    fn accept<F>(&mut self, f: &F, b: &Bounds, opts: &LmOptions, ut: Vec<f64>, rt: Vec<f64>) -> bool
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        self.lin.since_refresh += 1;
        let better = if self.lin.since_refresh >= opts.refresh_every.max(1) {
            self.lin.refresh(f, b, &ut, &rt, opts)
        } else {
            let s: Vec<f64> = ut.iter().zip(&self.u).map(|(a, c)| a - c).collect();
            let dr: Vec<f64> = rt.iter().zip(&self.r).map(|(a, c)| a - c).collect();
            broyden_update(&mut self.lin.jac, &s, &dr);
            self.lin.fresh = false;
            None
        };
        self.c2 = chi2(&rt);
        (self.u, self.r) = (ut, rt);
        self.take_better(better)
    }

    /// One damped step from the current point: `None` to go on, or why the run may
    /// stop (which only a difference Jacobian may confirm).
    fn iterate<F>(&mut self, f: &F, b: &Bounds, opts: &LmOptions) -> Option<&'static str>
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        if free_set(&self.lin.jac, &self.r, &self.u, b).is_empty() {
            return Some("converged: every parameter held at a bound");
        }
        let trial = descend(
            f,
            b,
            &self.lin.jac,
            &self.u,
            &self.r,
            self.c2,
            &mut self.lambda,
            opts,
            &mut self.lin.evaluations,
        );
        match trial {
            Ok((ut, rt, ct)) => {
                self.iterations += 1;
                let gain = self.c2 - ct;
                let moved_on = self.accept(f, b, opts, ut, rt);
                // A small gain only means convergence near the Gauss–Newton step: with
                // heavy damping the step is short and so is its gain, far from the
                // optimum.
                (!moved_on && gain < opts.chi2_tol && self.lambda <= NEAR_GAUSS_NEWTON)
                    .then_some("converged: χ² decrease below tolerance")
            }
            Err(true) => Some("converged: step below tolerance"),
            Err(false) => Some("converged: no descent along the damped steps"),
        }
    }

    /// The outcome, with a difference Jacobian at the returned point; a lower shifted
    /// point found on the way is taken (a few times at most, then kept as it is).
    fn finish<F>(mut self, f: &F, b: &Bounds, opts: &LmOptions, termination: &str) -> LmOutcome
    where
        F: Fn(&[f64]) -> Vec<f64> + Sync,
    {
        for _ in 0..3 {
            if self.lin.fresh {
                break;
            }
            self.refresh_and_take_better(f, b, opts);
        }
        if !self.lin.fresh {
            self.lin.refresh(f, b, &self.u, &self.r, opts);
        }
        LmOutcome {
            u: self.u,
            residuals: self.r,
            jacobian: self.lin.jac,
            evaluations: self.lin.evaluations,
            iterations: self.iterations,
            termination: termination.to_owned(),
            steps: self.lin.steps.h,
        }
    }
}

/// Minimises Σ f(u)² over the box from `u0`.
pub fn minimise<F>(f: &F, b: &Bounds, u0: &[f64], opts: LmOptions) -> LmOutcome
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    minimise_from_steps(f, b, u0, &b.step, opts)
}

/// [`minimise`] with the first difference Jacobian's steps `h0` (each within the scale's
/// step of `b`; without [`LmOptions::resolution`] the scale's step is what a fixed-step
/// run should pass): a run continued from an earlier one's end point reuses that run's
/// resolved steps ([`LmOutcome::steps`]) instead of measuring each column at the scale's
/// step and again at its resolved one.
pub fn minimise_from_steps<F>(
    f: &F,
    b: &Bounds,
    u0: &[f64],
    h0: &[f64],
    opts: LmOptions,
) -> LmOutcome
where
    F: Fn(&[f64]) -> Vec<f64> + Sync,
{
    let mut search = Search::start(f, b, u0, h0, &opts);
    let termination = loop {
        if search.iterations >= opts.max_iterations {
            break "iteration limit";
        }
        match search.iterate(f, b, &opts) {
            None => {}
            // Only a difference Jacobian may end the run: the secant one may be what
            // failed, so retry on differences.
            Some(_) if !search.lin.fresh => {
                if search.refresh_and_take_better(f, b, &opts) {
                    search.iterations += 1;
                }
                search.lambda = search.lambda.min(1e-3);
            }
            Some(why) => break why,
        }
    };
    search.finish(f, b, &opts, termination)
}

/// `count` points of the Halton sequence in the box (bases 2, 3, 5, …): a deterministic
/// space-filling set of starts.
pub fn halton_points(b: &Bounds, count: usize) -> Vec<Vec<f64>> {
    const PRIMES: [u64; 10] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29];
    (1..=count as u64)
        .map(|i| {
            (0..b.lo.len())
                .map(|j| {
                    let base = PRIMES[j % PRIMES.len()];
                    b.lo[j] + (b.hi[j] - b.lo[j]) * radical_inverse(i, base)
                })
                .collect()
        })
        .collect()
}

fn radical_inverse(mut i: u64, base: u64) -> f64 {
    let (mut x, mut f) = (0.0, 1.0 / base as f64);
    while i > 0 {
        x += f * (i % base) as f64;
        i /= base;
        f /= base as f64;
    }
    x
}

#[cfg(test)]
mod tests;
