//! Time stepping with cut-backs for any system that evolves by implicit steps.
//!
//! A model whose state moves on in time (viscous bars, growth, remodelling) implements
//! [`Evolving`]: it hands out the incremental problem of one step, says whether a
//! converged solution is admissible, commits it, and may change its topology between
//! steps. [`step`] solves one step with Newton and, where that fails or the solution is
//! refused, retries it as two half steps, recursively, at most
//! [`StepOptions::max_cuts`] halvings deep (the cut-back of MOOSE's and deal.II's time
//! steppers). [`advance`] steps over an interval and remeshes after every step.
//!
//! Cutting is recursive, not adaptive: a step of Δt that needed a cut is still reported
//! as one step, its halves are solved one after the other, and the next step starts again
//! at the Δt the caller asks for. A step that fails at Δt = 0 (an instantaneous response)
//! is not cut, since halving it gives the same problem.

use crate::linsolve::LinearSolve;
use crate::newton::{self, NewtonOptions, System, SystemError};
use thiserror::Error;

/// A system that evolves by implicit time steps.
///
/// The driver calls, for each attempt at a step of length `dt`: [`Evolving::step_system`]
/// (and Newton on it), then [`Evolving::accept`] with the converged unknowns, and once a
/// step is accepted [`Evolving::commit`]. Until `accept` succeeds the committed state must
/// be untouched, so that a failed attempt needs no undo.
pub trait Evolving {
    /// The incremental problem of one step, usually a [`crate::element_system::ElementSystem`]
    /// borrowing the model's assembler and sets.
    type Step<'a>: System
    where
        Self: 'a;
    /// What a remesh changed; `()` for a system whose topology is fixed.
    type Remesh;

    /// The incremental problem of a step of length `dt` from the committed state, and the
    /// unknowns Newton starts from (usually the current positions).
    fn step_system(&mut self, dt: f64) -> Result<(Self::Step<'_>, Vec<f64>), SystemError>;

    /// Takes the converged unknowns `u` of a step of length `dt` as the end-of-step state,
    /// or refuses them with the reason (the driver then cuts the step), leaving the state
    /// as it was. Refuse what the residual cannot see: an inverted element, a step too
    /// large for the accuracy wanted.
    fn accept(&mut self, u: &[f64], dt: f64) -> Result<(), String>;

    /// Stores the internal state reached at the end of the accepted step (rest lengths,
    /// previous positions of viscous terms). An error here ends the run: it is not retried.
    fn commit(&mut self, dt: f64) -> Result<(), SystemError>;

    /// Changes the topology after a committed step at time `time`, by the model's own
    /// rules, and says what changed.
    fn remesh(&mut self, time: f64) -> Result<Self::Remesh, SystemError>;
}

/// The Newton tolerances of each attempt and how deep a step may be cut.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOptions {
    pub newton: NewtonOptions,
    /// Halvings of Δt allowed below the step asked for (0: no cut-back).
    pub max_cuts: usize,
    /// Newton iterations allowed to an attempt with nothing to fall back on: a Δt = 0
    /// solve, which cannot be cut, or a step already `max_cuts` halvings deep (at least
    /// `newton.max_iterations`). Elsewhere a solve that needs many iterations is cut,
    /// since smaller steps converge in fewer; a last attempt that is still lowering the
    /// energy steadily is better let run than stopped. An instantaneous response of a
    /// disordered tissue to its ablation takes 35–38 (docs/ROBUSTNESS.md, session 8).
    pub final_attempt_iterations: usize,
}

impl StepOptions {
    /// `newton` for each attempt and `max_cuts` halvings, the rest as by default.
    pub fn new(newton: NewtonOptions, max_cuts: usize) -> Self {
        Self {
            newton,
            max_cuts,
            ..Self::default()
        }
    }
}

impl Default for StepOptions {
    fn default() -> Self {
        Self {
            newton: NewtonOptions::default(),
            max_cuts: 5,
            final_attempt_iterations: 100,
        }
    }
}

/// What one (possibly subdivided) time step took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    pub newton_iterations: usize,
    /// ‖R‖∞ at the end of the last sub-step.
    pub residual: f64,
    /// Number of sub-steps the step was split into (1 when no cut was needed).
    pub substeps: usize,
    /// Deepest halving of Δt that was needed.
    pub cuts: usize,
}

#[derive(Debug, Error)]
pub enum StepError {
    /// The step failed at every Δt down to `max_cuts` halvings (at once for Δt = 0).
    #[error("{}: {reason}", describe_step(*time, *dt, *cuts))]
    Failed {
        /// Start and length of the sub-step that failed last.
        time: f64,
        dt: f64,
        cuts: usize,
        reason: String,
    },
    #[error("commit of the step at t = {time} s (dt = {dt} s): {source}")]
    Commit {
        time: f64,
        dt: f64,
        source: SystemError,
    },
    #[error("remesh at t = {time} s: {source}")]
    Remesh { time: f64, source: SystemError },
    #[error("`{name}` = {value} is invalid: expected {expect}")]
    Argument {
        name: &'static str,
        value: f64,
        expect: &'static str,
    },
}

fn describe_step(time: f64, dt: f64, cuts: usize) -> String {
    if dt == 0.0 {
        format!("the instantaneous (Δt = 0) solve at t = {time} s failed")
    } else {
        format!("step at t = {time} s with dt = {dt} s failed after {cuts} cuts")
    }
}

/// One attempt at a step: Newton on the step's system, then the model's own check.
fn attempt<E: Evolving, L: LinearSolve>(
    system: &mut E,
    dt: f64,
    newton: &NewtonOptions,
    linear: &mut L,
) -> Result<newton::NewtonReport, String> {
    let (report, u) = {
        let (mut step, mut u) = system.step_system(dt).map_err(|e| e.to_string())?;
        let report = newton::solve(&mut step, &mut u, newton, linear).map_err(|e| e.to_string())?;
        (report, u)
    };
    system.accept(&u, dt)?;
    Ok(report)
}

/// Advances `system` from `time` by `dt` and commits: an attempt that fails or is refused
/// is retried as two half steps, each of which may be cut again, down to
/// `options.max_cuts` halvings.
pub fn step<E: Evolving, L: LinearSolve>(
    system: &mut E,
    time: f64,
    dt: f64,
    options: &StepOptions,
    linear: &mut L,
) -> Result<StepReport, StepError> {
    if !(dt.is_finite() && dt >= 0.0) {
        return Err(StepError::Argument {
            name: "dt",
            value: dt,
            expect: "finite and >= 0",
        });
    }
    step_with_cuts(system, time, dt, options, linear, 0)
}

fn step_with_cuts<E: Evolving, L: LinearSolve>(
    system: &mut E,
    time: f64,
    dt: f64,
    options: &StepOptions,
    linear: &mut L,
    depth: usize,
) -> Result<StepReport, StepError> {
    let last = depth >= options.max_cuts || dt == 0.0;
    let final_newton;
    let newton = if last && options.final_attempt_iterations > options.newton.max_iterations {
        final_newton = NewtonOptions {
            max_iterations: options.final_attempt_iterations,
            ..options.newton.clone()
        };
        &final_newton
    } else {
        &options.newton
    };
    match attempt(system, dt, newton, linear) {
        Ok(report) => {
            system
                .commit(dt)
                .map_err(|source| StepError::Commit { time, dt, source })?;
            Ok(StepReport {
                newton_iterations: report.iterations(),
                residual: report.final_residual,
                substeps: 1,
                cuts: depth,
            })
        }
        Err(reason) if last => Err(StepError::Failed {
            time,
            dt,
            cuts: depth,
            reason,
        }),
        Err(_) => {
            let half = dt / 2.0;
            let a = step_with_cuts(system, time, half, options, linear, depth + 1)?;
            let b = step_with_cuts(system, time + half, half, options, linear, depth + 1)?;
            Ok(StepReport {
                newton_iterations: a.newton_iterations + b.newton_iterations,
                residual: b.residual,
                substeps: a.substeps + b.substeps,
                cuts: a.cuts.max(b.cuts),
            })
        }
    }
}

/// The steps of an [`advance`], each with what the remesh after it changed.
#[derive(Debug)]
pub struct Advance<R> {
    /// The time reached: the end of the interval.
    pub time: f64,
    pub steps: Vec<(StepReport, R)>,
}

/// Steps from `time` to `end` in steps of `dt` (the last one shortened to land on `end`),
/// remeshing after each committed step.
pub fn advance<E: Evolving, L: LinearSolve>(
    system: &mut E,
    time: f64,
    end: f64,
    dt: f64,
    options: &StepOptions,
    linear: &mut L,
) -> Result<Advance<E::Remesh>, StepError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(StepError::Argument {
            name: "dt",
            value: dt,
            expect: "finite and > 0",
        });
    }
    if !(time.is_finite() && end.is_finite() && end >= time) {
        return Err(StepError::Argument {
            name: "end",
            value: end,
            expect: "finite and not before the start time",
        });
    }
    let mut steps = Vec::new();
    let mut t = time;
    // Steps are counted from the start, not summed, so that no rounding drift adds a
    // sliver of a step at the end; an interval a whole number of steps long up to
    // rounding has that number of steps.
    let n = ((end - time) / dt - 1e-9).ceil().max(0.0) as usize;
    for k in 1..=n {
        let next = if k == n { end } else { time + k as f64 * dt };
        let report = step(system, t, next - t, options, linear)?;
        t = next;
        let remesh = system
            .remesh(t)
            .map_err(|source| StepError::Remesh { time: t, source })?;
        steps.push((report, remesh));
    }
    Ok(Advance { time: t, steps })
}
