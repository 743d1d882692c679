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
//! is not cut, since halving it gives the same problem. An instantaneous response whose
//! end state the model refuses can instead be followed along its way: the driver stops at
//! a fraction of the way that is still admissible, lets the model update its
//! discretisation there ([`Evolving::remesh_along`]) and solves on from that state.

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
    /// large for the accuracy wanted. The driver may call it again before a commit, to
    /// find how far along a refused instantaneous response the state stays admissible:
    /// each call takes its `u` afresh.
    fn accept(&mut self, u: &[f64], dt: f64) -> Result<(), String>;

    /// Stores the internal state reached at the end of the accepted step (rest lengths,
    /// previous positions of viscous terms). An error here ends the run: it is not retried.
    fn commit(&mut self, dt: f64) -> Result<(), SystemError>;

    /// Changes the topology after a committed step at time `time`, by the model's own
    /// rules, and says what changed.
    fn remesh(&mut self, time: f64) -> Result<Self::Remesh, SystemError>;

    /// Updates the discretisation at the current state, which lies part of the way along
    /// an instantaneous (Δt = 0) response whose end state [`Evolving::accept`] refused
    /// (a mesh that the response tangles, where the connectivity would have followed the
    /// motion). The state was accepted there but not committed: it is not an equilibrium.
    /// Only what keeps the discretisation valid may change (a mesh's connectivity, not the
    /// model's physical events), and the internal variables are mapped so that the
    /// residual stays what it was. Returns the number of changes; 0, the default, changes
    /// nothing and leaves the refusal standing.
    fn remesh_along(&mut self) -> Result<usize, SystemError> {
        Ok(0)
    }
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
    /// How many times an instantaneous (Δt = 0) response whose end state is refused may
    /// stop part of the way and let the model update its discretisation there
    /// ([`Evolving::remesh_along`]) before the refusal stands (0: it stands at once).
    pub max_remeshes_along: usize,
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
            max_remeshes_along: 8,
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
    /// Discretisation updates made part of the way along a refused instantaneous
    /// response ([`Evolving::remesh_along`]).
    pub remeshes_along: usize,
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

/// Why an attempt at a step failed.
enum AttemptError {
    /// No converged solution.
    Solve(String),
    /// A converged solution that the model refused.
    Refused(Refusal),
}

impl AttemptError {
    fn reason(self) -> String {
        match self {
            Self::Solve(reason) | Self::Refused(Refusal { reason, .. }) => reason,
        }
    }
}

/// One attempt at a step: Newton on the step's system, then the model's own check.
fn attempt<E: Evolving, L: LinearSolve>(
    system: &mut E,
    dt: f64,
    newton: &NewtonOptions,
    linear: &mut L,
) -> Result<newton::NewtonReport, AttemptError> {
    let (report, start, u) = {
        let solve = |e: &dyn std::fmt::Display| AttemptError::Solve(e.to_string());
        let (mut step, mut u) = system.step_system(dt).map_err(|e| solve(&e))?;
        let start = u.clone();
        let report = newton::solve(&mut step, &mut u, newton, linear).map_err(|e| solve(&e))?;
        (report, start, u)
    };
    match system.accept(&u, dt) {
        Ok(()) => Ok(report),
        Err(reason) => Err(AttemptError::Refused(Refusal {
            reason,
            start,
            end: u,
            iterations: report.iterations(),
        })),
    }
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
                remeshes_along: 0,
            })
        }
        Err(AttemptError::Refused(refused)) if dt == 0.0 && options.max_remeshes_along > 0 => {
            follow_response(system, time, refused, newton, options, linear)
        }
        Err(e) if last => Err(StepError::Failed {
            time,
            dt,
            cuts: depth,
            reason: e.reason(),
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
                remeshes_along: a.remeshes_along + b.remeshes_along,
            })
        }
    }
}

/// A converged solution `end`, reached from `start` in `iterations`, that the model
/// refused for `reason`.
struct Refusal {
    reason: String,
    start: Vec<f64>,
    end: Vec<f64>,
    iterations: usize,
}

/// How far along an admissible stretch of a refused response the driver stops to remesh:
/// short of the first inadmissible state by a margin, as interior-point methods stay a
/// fraction short of their boundary, so that the elements there are still sound.
const FRACTION_TO_BOUNDARY: f64 = 0.9;

/// Points of the grid on which the first refused fraction of a response is looked for,
/// before it is bisected: admissibility need not be monotone along the way (a triangle's
/// area is quadratic in the fraction), and a bisection alone finds *a* boundary.
const ADMISSIBLE_GRID: usize = 16;

/// Bisections of the admissible fraction of a refused response.
const ADMISSIBLE_BISECTIONS: usize = 40;

/// The point a fraction `s` of the way from `start` to `end`.
fn along(start: &[f64], end: &[f64], s: f64) -> Vec<f64> {
    start
        .iter()
        .zip(end)
        .map(|(a, b)| a + s * (b - a))
        .collect()
}

/// The fraction of the straight way from `start` to `end` up to which the model accepts
/// the state: the first refused point of an [`ADMISSIBLE_GRID`]-point grid, bisected
/// [`ADMISSIBLE_BISECTIONS`] times against the grid point before it (0 when not even the
/// start is accepted). A refused stretch narrower than the grid's spacing can be missed;
/// the caller's own check of the state it stops at catches that.
fn admissible_fraction<E: Evolving>(system: &mut E, start: &[f64], end: &[f64]) -> f64 {
    if system.accept(start, 0.0).is_err() {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for k in 1..ADMISSIBLE_GRID {
        let s = k as f64 / ADMISSIBLE_GRID as f64;
        if system.accept(&along(start, end, s), 0.0).is_err() {
            hi = s;
            break;
        }
        lo = s;
    }
    for _ in 0..ADMISSIBLE_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if system.accept(&along(start, end, mid), 0.0).is_ok() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// A refused instantaneous response followed along its way: the state moves to
/// [`FRACTION_TO_BOUNDARY`] of the admissible stretch of the straight way from the start
/// to the refused end, the model updates its discretisation there (nothing is committed
/// first), and the response is solved again from that state, at most
/// `options.max_remeshes_along` times. The way is straight because a Δt = 0 response has
/// no path of its own: it is an equilibrium. A failure before any update leaves the state
/// where the response started; after an update the model is remeshed and cannot be taken
/// back, so a failure then leaves it uncommitted at the state the update was made at.
fn follow_response<E: Evolving, L: LinearSolve>(
    system: &mut E,
    time: f64,
    mut refused: Refusal,
    newton: &NewtonOptions,
    options: &StepOptions,
    linear: &mut L,
) -> Result<StepReport, StepError> {
    let fail = |reason: String| StepError::Failed {
        time,
        dt: 0.0,
        cuts: 0,
        reason,
    };
    let origin = refused.start.clone();
    // Before any update the state can be put back where the response started (accepted
    // there once already), as a failed attempt leaves it.
    let give_up = |system: &mut E, remeshed: bool, reason: String| {
        if !remeshed {
            let _ = system.accept(&origin, 0.0);
        }
        fail(reason)
    };
    let mut iterations = 0;
    for remeshes in 1..=options.max_remeshes_along {
        let remeshed = remeshes > 1;
        iterations += refused.iterations;
        let s = FRACTION_TO_BOUNDARY * admissible_fraction(system, &refused.start, &refused.end);
        if s == 0.0
            || system
                .accept(&along(&refused.start, &refused.end, s), 0.0)
                .is_err()
        {
            return Err(give_up(system, remeshed, refused.reason));
        }
        let changes = system
            .remesh_along()
            .map_err(|source| StepError::Remesh { time, source })?;
        if changes == 0 {
            return Err(give_up(system, remeshed, refused.reason));
        }
        match attempt(system, 0.0, newton, linear) {
            Ok(report) => {
                system.commit(0.0).map_err(|source| StepError::Commit {
                    time,
                    dt: 0.0,
                    source,
                })?;
                return Ok(StepReport {
                    newton_iterations: iterations + report.iterations(),
                    residual: report.final_residual,
                    substeps: 1,
                    cuts: 0,
                    remeshes_along: remeshes,
                });
            }
            Err(AttemptError::Refused(again)) => refused = again,
            Err(e) => return Err(fail(e.reason())),
        }
    }
    Err(fail(refused.reason))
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
