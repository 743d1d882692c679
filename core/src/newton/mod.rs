//! A Newton–Raphson driver for any system that supplies a residual and a sparse tangent,
//! generic over the linear solve ([`LinearSolve`]). [`solve`] runs to convergence; hosts
//! that drive their own loop call [`Newton::step`] instead.
//!
//! Three globalisations (docs/MODEL.md §10): a backtracking line search on the energy
//! ([`Globalisation::Energy`]) or on ‖R‖ ([`Globalisation::Residual`]), in `line_search`;
//! and a trust region realised by a shift of the tangent ([`Globalisation::TrustRegion`]),
//! in `trust_region`.

mod convergence;
mod curvature;
mod element_bound;
mod error;
mod globalisation;
mod line_search;
mod projection;
mod trust_region;

use convergence::{check_minimum, settled};
pub use error::NewtonError;
pub use globalisation::Globalisation;
pub(crate) use projection::project_blocks;
pub use projection::project_to_semidefinite;

use crate::linsolve::{Factorization, LinearError, LinearSolve, ShiftScan};
use faer::sparse::SparseColMatRef;

/// The error type a [`System`] may return; the driver passes it on untouched.
pub type SystemError = Box<dyn std::error::Error + Send + Sync>;

/// The energy and the tangent a [`System`] returns (the residual written beside it).
pub type Tangent<'a> = (f64, SparseColMatRef<'a, usize, f64>);

/// A nonlinear system R(u) = 0, usually the gradient of an energy.
pub trait System {
    /// Number of unknowns.
    fn dim(&self) -> usize;

    /// Writes R(u) into `r` and returns the energy (NaN when there is none).
    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError>;

    /// Writes R(u) into `r` and returns the energy and ∂R/∂u, both triangles stored.
    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError>;

    /// R, the energy and a convexified tangent at `u`: the tangent's pattern, R and W bit
    /// for bit, with each part's Hessian replaced by a positive semidefinite form where
    /// the system knows one ([`NewtonOptions::convexify`]). None (the default) where it has
    /// none.
    fn convex_tangent(
        &mut self,
        _u: &[f64],
        _r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        None
    }

    /// R, the energy and the projected tangent at `u`: the tangent's pattern, R and W bit
    /// for bit, with each part's exact Hessian replaced by its positive semidefinite part
    /// (the nearest semidefinite matrix, by its eigen-decomposition,
    /// [`project_to_semidefinite`]; [`NewtonOptions::project_hessians`]). None (the
    /// default) where the system has none.
    fn projected_tangent(
        &mut self,
        _u: &[f64],
        _r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        None
    }

    /// Changes exactly when the sparsity pattern of the tangent changes.
    fn pattern_id(&self) -> u64;

    /// The energy alone at `u`, where the system computes it for less than
    /// [`System::residual`] and bit for bit as that call returns it: the `energy`
    /// globalisation's line search then judges its trial points on W alone and leaves the
    /// accepted point's residual to the next [`System::tangent`] ([`Iteration::residual`]).
    /// None (the default) where there is no such path: the line search evaluates R.
    fn energy_only(&mut self, _u: &[f64]) -> Option<Result<f64, SystemError>> {
        None
    }

    /// Number of parts (elements) whose energies sum to W, for the element-wise step bound
    /// of the `energy` globalisation; 0 (the default) where the system has none.
    fn parts(&self) -> usize {
        0
    }

    /// The unknowns part `p` depends on, appended to `out`.
    fn part_unknowns(&self, _p: usize, _out: &mut Vec<usize>) {}

    /// Per part, by how much its energy at `u + du` exceeds the quadratic model of the last
    /// [`System::tangent`] (at `u`); called only where [`System::parts`] is not 0.
    fn part_model_errors(
        &mut self,
        _u: &[f64],
        _du: &[f64],
        _errors: &mut [f64],
    ) -> Result<(), SystemError> {
        Err("the system has no parts".into())
    }
}

/// Tolerances. Converged when ‖R‖∞ ≤ `abs_tol` + `rel_tol`·‖R₀‖∞ and the last Newton
/// increment has ‖Δu‖∞ ≤ `increment_tol` (or at once, if R₀ already meets the first test).
#[derive(Clone, Debug, PartialEq)]
pub struct NewtonOptions {
    pub rel_tol: f64,
    pub abs_tol: f64,
    pub increment_tol: f64,
    pub max_iterations: usize,
    /// Halvings of the step allowed in the backtracking line search; for the trust region,
    /// the rejected trial steps allowed in one iteration.
    pub line_search_steps: usize,
    /// Sufficient-decrease constant c of ‖R(u + αΔu)‖ ≤ (1 − cα)‖R(u)‖ (and of Armijo on
    /// W); for the trust region, the least ratio of actual to predicted decrease accepted.
    pub armijo: f64,
    /// Energies of the last this many iterates, the current one included, of which the
    /// largest is the reference of the Armijo test on W (Grippo, Lampariello & Lucidi
    /// 1986); 1 is the monotone test W(u + αΔu) ≤ W(u) + cαRᵀΔu.
    pub nonmonotone_window: usize,
    /// The element-wise step bound of the `energy` globalisation (`element_bound`): where
    /// the full step fails because a few elements leave their quadratic models, damp their
    /// unknowns and solve again rather than shortening every unknown's step. On by default
    /// (docs/MODEL.md §10): without it the shifted Newton stalls at kinks of non-convex
    /// energies (the 95- and 396-cell tyssue sheets); on the wound model's default run it
    /// leaves A(t) unchanged (docs/PERFORMANCE.md).
    pub element_bound: bool,
    /// Start the shift scan at a quarter of the last iteration's shift instead of τ₀
    /// (fewer factorisations per indefinite iteration: 16 / 21 / 43 iterations on the
    /// tyssue sheets instead of 19 / 39 / 58). On by default since session 7, after the
    /// robustness tests, the data loop's CI set, the quick stress matrix (0 stops, 18 of
    /// 19 rows identical) and the default run (identical) (docs/MODEL.md §10).
    pub shift_warm_start: bool,
    /// Factor between successive shifts τ of the `energy` globalisation's scan for a
    /// positive definite K + τD (Nocedal & Wright's Algorithm 3.3 uses 2). Measured on the
    /// tyssue sheets (95 / 396 / 1589 cells; docs/PERFORMANCE.md), with the element bound
    /// and the warm start on: 2 took 20 / 35 / 76 iterations, 4 took 16 / 21 / 43 and 8
    /// took 20 / 31 / 35 (session 4); with the element bound alone, 4 (the default) takes
    /// 19 / 39 / 58.
    /// Must be a finite number above 1 (else the error `InvalidOption`).
    pub shift_growth: f64,
    /// Full Newton steps that may be taken without decrease when the line search finds
    /// none (a watchdog): near a degenerate geometry the residual often has to rise once
    /// before the quadratic phase.
    pub nonmonotone_steps: usize,
    pub globalisation: Globalisation,
    /// Where the tangent K is not positive definite at τ = 0, take the direction from the
    /// system's convexified tangent ([`System::convex_tangent`]: each element's Hessian
    /// made semidefinite in closed form) instead of shifting K by τD, so that an
    /// indefinite element bends its own unknowns' step rather than every unknown's. For
    /// the `energy` globalisation with the element bound, whose damping is then not
    /// carried out of a convexified iteration (session 14); off by default (docs/MODEL.md
    /// §10, sessions 13–14).
    pub convexify: bool,
    /// Under `convexify`, the convexified tangent is the system's projected one
    /// ([`System::projected_tangent`]: each element's exact Hessian projected onto its
    /// positive semidefinite part by its eigen-decomposition) instead of
    /// [`System::convex_tangent`]'s closed forms; nothing without `convexify`. Off by
    /// default (docs/MODEL.md §10, session 17).
    pub project_hessians: bool,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            rel_tol: 1e-8,
            abs_tol: 1e-10,
            increment_tol: 1e-10,
            max_iterations: 30,
            line_search_steps: 12,
            armijo: 1e-4,
            nonmonotone_steps: 1,
            nonmonotone_window: 1,
            element_bound: true,
            shift_warm_start: true,
            shift_growth: 4.0,
            globalisation: Globalisation::Energy,
            convexify: false,
            project_hessians: false,
        }
    }
}

/// One Newton iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct Iteration {
    /// ‖R‖∞ after the update: from the line search's residual evaluation, or, where it
    /// accepted the update on [`System::energy_only`], from the next evaluation's tangent
    /// (NaN until then: after the last [`Newton::step`] of a host's own loop).
    pub residual: f64,
    /// The energy after the update (NaN when the system has none).
    pub energy: f64,
    /// ‖αΔu‖∞ of the accepted update.
    pub increment: f64,
    /// Accepted line-search step α (1 for the trust region).
    pub step: f64,
    /// Shift τ of the accepted direction's K + τD (0 for the tangent itself).
    pub shift: f64,
    pub factorization: Factorization,
    /// Numeric factorisations done in this iteration (shift retries included).
    pub factorizations: usize,
    /// Residual evaluations done in this iteration (line-search or trial steps).
    pub evaluations: usize,
    /// Whether the direction came from the convexified tangent
    /// ([`NewtonOptions::convexify`]).
    pub convexified: bool,
}

/// What happened in a solve, returned on success and inside every error.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewtonReport {
    pub initial_residual: f64,
    pub final_residual: f64,
    pub energy: f64,
    pub converged: bool,
    pub history: Vec<Iteration>,
}

impl NewtonReport {
    pub fn iterations(&self) -> usize {
        self.history.len()
    }

    /// Ratios log‖R_{k+1}‖ / log‖R_k‖ (≈ 2 under quadratic convergence).
    pub fn convergence_orders(&self) -> Vec<f64> {
        let r: Vec<f64> = std::iter::once(self.initial_residual)
            .chain(self.history.iter().map(|h| h.residual))
            .collect();
        r.windows(3)
            .map(|w| (w[2] / w[1]).ln() / (w[1] / w[0]).ln())
            .collect()
    }
}

pub(crate) fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

pub(crate) fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Relative change of W below which a step is judged on ‖R‖ instead: the round-off of a
/// sum of many element energies (measured: Armijo on W fails at ‖R‖ ~ 1e-5 on a 331-cell
/// tissue with a floor at machine precision).
pub(crate) const ENERGY_NOISE: f64 = 1e-10;

/// Predicted decrease, relative to W, below which a solve whose residual is within
/// tolerance is converged: no step can lower W measurably at this level.
const FLAT_DECREMENT: f64 = 64.0 * f64::EPSILON;

/// Relative shift at which a tangent that is not positive definite but becomes so is taken
/// as singular (a null space, such as rigid-body modes not removed) rather than indefinite.
const NULL_SPACE_SHIFT: f64 = 1e-10;

/// What [`Newton::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// `u` meets the tolerances; nothing was changed.
    Converged,
    /// One update was accepted into `u`.
    Stepped,
}

/// The state of one Newton solve across its iterations: the report so far, work vectors,
/// and what the globalisation carries from one iteration to the next.
pub struct Newton {
    pub report: NewtonReport,
    r: Vec<f64>,
    trial: Vec<f64>,
    trial_r: Vec<f64>,
    nonmonotone_left: usize,
    /// −Rᵀ Δu of the last accepted step: the energy decrease its quadratic model predicted.
    last_decrement: f64,
    region: trust_region::Region,
    damping: element_bound::Damping,
    /// The Lanczos start the shift scan's bound carries between iterations.
    ritz: Vec<f64>,
    evaluated: bool,
    /// The system returned no convexified tangent ([`NewtonOptions::convexify`]).
    no_convex_tangent: bool,
}

/// The residual test's outcome at the current iterate.
struct Test {
    on_energy: bool,
    tol: f64,
}

impl Newton {
    pub fn new(dim: usize, options: &NewtonOptions) -> Self {
        Self {
            report: NewtonReport::default(),
            r: vec![0.0; dim],
            trial: vec![0.0; dim],
            trial_r: vec![0.0; dim],
            nonmonotone_left: options.nonmonotone_steps,
            last_decrement: f64::INFINITY,
            region: trust_region::Region::default(),
            damping: element_bound::Damping::default(),
            ritz: Vec::new(),
            evaluated: false,
            no_convex_tangent: false,
        }
    }

    fn iteration(&self) -> usize {
        self.report.history.len()
    }

    /// A failed linear solve at the current iteration, with the report so far.
    fn linear_error(&self, source: LinearError) -> NewtonError {
        NewtonError::Linear {
            iteration: self.iteration(),
            source,
            report: self.report.clone(),
        }
    }

    /// A failed evaluation of the system at the current iteration, with the report so far.
    fn evaluation_error(&self, source: SystemError) -> NewtonError {
        NewtonError::Evaluation {
            iteration: self.iteration(),
            source,
            report: self.report.clone(),
        }
    }

    /// What the shift scan takes from the last iteration: its shift as the scan's start
    /// (0 before the first, or when `shift_warm_start` is off), and whether it needed one.
    fn shift_scan(&self, options: &NewtonOptions) -> ShiftScan {
        let last = self.report.history.last().map_or(0.0, |h| h.shift);
        ShiftScan {
            hint: if options.shift_warm_start { last } else { 0.0 },
            growth: options.shift_growth,
            expect_indefinite: last > 0.0,
        }
    }

    /// The reference energy of the Armijo test: the largest of the last
    /// `nonmonotone_window` energies, the current one included.
    fn reference_energy(&self, options: &NewtonOptions) -> f64 {
        let w = options.nonmonotone_window.max(1) - 1;
        let h = &self.report.history;
        h[h.len().saturating_sub(w)..]
            .iter()
            .map(|i| i.energy)
            .fold(self.report.energy, f64::max)
    }

    /// Evaluates R, W and K at `u`, and says whether `u` is converged (None) or which
    /// tolerance the next step works to.
    fn evaluate<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        options: &NewtonOptions,
        linear: &mut L,
        step: bool,
    ) -> Result<Option<Test>, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        let iteration = self.iteration();
        self.check_dimension(system.dim(), u)?;
        let pattern = system.pattern_id();
        let has_parts = system.parts() > 0;
        let (energy, k) = match system.tangent(u, &mut self.r) {
            Ok(v) => v,
            Err(source) => return Err(self.evaluation_error(source)),
        };
        let scan = self.shift_scan(options);
        let (converged, Test { on_energy, tol }) = self.record_evaluation(energy, options);
        if converged {
            let report = &mut self.report;
            report.converged = true;
            let shifted = report
                .history
                .last()
                .is_some_and(|h| h.factorization == Factorization::ShiftedCholesky);
            if !shifted {
                return Ok(None);
            }
            let minimum = check_minimum(linear, pattern, k, &self.r, iteration, &self.report);
            let test = Test { on_energy, tol };
            return self.leave_a_saddle(minimum, system, u, options, linear, step.then_some(test));
        }
        if !step {
            return Ok(Some(Test { on_energy, tol }));
        }
        let test = Test { on_energy, tol };
        let bounded = options.globalisation == Globalisation::Energy
            && on_energy
            && options.element_bound
            && has_parts;
        let attempt = if (options.globalisation == Globalisation::TrustRegion && on_energy)
            || bounded
        {
            // The trust region solves with K several times between evaluations of R.
            let symbolic = k
                .symbolic()
                .to_owned()
                .map_err(|e| self.linear_error(LinearError::Symbolic(format!("{e:?}"))))?;
            let values = k.val().to_vec();
            let k = SparseColMatRef::new(symbolic.as_ref(), &values);
            if bounded {
                self.bounded_step(system, u, k.as_ref(), pattern, options, linear, &test)
            } else {
                self.trust_region_step(system, u, k.as_ref(), pattern, options, linear, &test)
            }
        } else {
            let dir =
                line_search::direction(linear, pattern, k, &self.r, &test, &scan, &mut self.ritz)
                    .map_err(|source| self.linear_error(source))?;
            self.line_search_step(system, u, dir, options, &test)
        };
        let it = match attempt {
            // No step lowers W measurably along shifted directions: a saddle is near, and
            // the way off it is its unstable mode (curvature.rs).
            Err(e @ NewtonError::LineSearch { .. }) if on_energy => {
                match self.negative_curvature_step(system, u, options, linear)? {
                    Some(it) => it,
                    None => return Err(e),
                }
            }
            other => other?,
        };
        self.report.history.push(it);
        Ok(Some(test))
    }

    /// `u` and the residual's buffer have the system's dimension `dim`.
    fn check_dimension(&self, dim: usize, u: &[f64]) -> Result<(), NewtonError> {
        if u.len() != dim || self.r.len() != dim {
            return Err(NewtonError::Dimension { len: u.len(), dim });
        }
        Ok(())
    }

    /// Records the residual (R in `self.r`) and the energy of an evaluation in the report;
    /// returns whether the iterate passes the convergence tests, and the test the next
    /// step works to.
    fn record_evaluation(&mut self, energy: f64, options: &NewtonOptions) -> (bool, Test) {
        let report = &mut self.report;
        let res = norm_inf(&self.r);
        // An update accepted on the energy alone has its residual from this evaluation:
        // the tangent's R is the residual's bit for bit.
        if let Some(last) = report.history.last_mut().filter(|h| h.residual.is_nan()) {
            last.residual = res;
        }
        if !self.evaluated {
            report.initial_residual = res;
            self.evaluated = true;
        }
        report.final_residual = res;
        report.energy = energy;
        let tol = options.abs_tol + options.rel_tol * report.initial_residual;
        let on_energy = options.globalisation != Globalisation::Residual && energy.is_finite();
        let h = &report.history;
        let settled = settled(h, tol, options, on_energy, self.last_decrement, energy);
        (res <= tol && settled, Test { on_energy, tol })
    }

    /// After a converged iterate's check for a minimum (`minimum`): on a saddle (R = 0,
    /// not a minimum) with `step` (the test of the next step) on the energy, leaves it
    /// along the unstable mode and goes on; otherwise converged (None) or the error.
    fn leave_a_saddle<S, L>(
        &mut self,
        minimum: Result<(), NewtonError>,
        system: &mut S,
        u: &[f64],
        options: &NewtonOptions,
        linear: &mut L,
        step: Option<Test>,
    ) -> Result<Option<Test>, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        match (minimum, step) {
            (Err(NewtonError::NotAMinimum { .. }), Some(test)) if test.on_energy => {
                if let Some(it) = self.negative_curvature_step(system, u, options, linear)? {
                    self.report.converged = false;
                    self.report.history.push(it);
                    return Ok(Some(test));
                }
                Err(NewtonError::NotAMinimum {
                    report: self.report.clone(),
                })
            }
            (other, _) => other.map(|()| None),
        }
    }

    /// One Newton iteration from `u`: evaluates R and K there and, unless `u` is already
    /// converged, accepts one globalised update into `u`.
    pub fn step<S, L>(
        &mut self,
        system: &mut S,
        u: &mut [f64],
        options: &NewtonOptions,
        linear: &mut L,
    ) -> Result<Status, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        match self.evaluate(system, u, options, linear, true)? {
            None => Ok(Status::Converged),
            Some(_) => {
                u.copy_from_slice(&self.trial);
                Ok(Status::Stepped)
            }
        }
    }

    /// Whether `u` meets the tolerances, without stepping.
    pub fn is_converged<S, L>(
        &mut self,
        system: &mut S,
        u: &[f64],
        options: &NewtonOptions,
        linear: &mut L,
    ) -> Result<bool, NewtonError>
    where
        S: System + ?Sized,
        L: LinearSolve + ?Sized,
    {
        Ok(self.evaluate(system, u, options, linear, false)?.is_none())
    }
}

/// Solves R(u) = 0 from the initial guess in `u`, which holds the solution on success and
/// the last accepted iterate on failure.
pub fn solve<S, L>(
    system: &mut S,
    u: &mut [f64],
    options: &NewtonOptions,
    linear: &mut L,
) -> Result<NewtonReport, NewtonError>
where
    S: System + ?Sized,
    L: LinearSolve + ?Sized,
{
    let mut newton = Newton::new(system.dim(), options);
    for _ in 0..options.max_iterations {
        if newton.step(system, u, options, linear)? == Status::Converged {
            return Ok(newton.report);
        }
    }
    if newton.is_converged(system, u, options, linear)? {
        return Ok(newton.report);
    }
    Err(NewtonError::MaxIterations {
        report: newton.report,
    })
}
