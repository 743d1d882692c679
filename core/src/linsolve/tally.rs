//! [`TallyingSolver`]: the default solver with every call counted and timed, for tests and
//! benches that watch what the Newton driver asks of its linear solve — one wrapper in
//! place of a forwarding `impl LinearSolve` in each of them.

use super::{Factorization, LinearError, LinearSolve, LinearSolver};
use faer::sparse::SparseColMatRef;
use std::time::{Duration, Instant};

/// Calls of one kind and their total time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tally {
    pub calls: usize,
    pub time: Duration,
}

impl Tally {
    /// One call more, begun at `since`.
    pub fn add(&mut self, since: Instant) {
        self.calls += 1;
        self.time += since.elapsed();
    }

    pub fn ms(&self) -> f64 {
        1e3 * self.time.as_secs_f64()
    }
}

/// [`LinearSolver`] with its calls tallied: the factorisations that did a symbolic
/// analysis first, the numeric ones that succeeded and those that failed (a shift too
/// small, or an error), the solves with the last factor and the inverse blocks. With
/// `reuse` false it keeps no factor for the driver: [`LinearSolve::resolve`] and
/// [`LinearSolve::inverse_block`] answer false as the trait's defaults do (so every
/// re-solve factorises), untallied.
#[derive(Clone)]
pub struct TallyingSolver {
    pub inner: LinearSolver,
    pub reuse: bool,
    pub analysed: Tally,
    pub succeeded: Tally,
    pub failed: Tally,
    pub resolved: Tally,
    /// Values of the right-hand sides the solves with the last factor solved.
    pub resolved_values: usize,
    pub inverse_blocks: Tally,
    /// Unknowns of the inverse blocks asked for.
    pub block_unknowns: usize,
}

impl Default for TallyingSolver {
    fn default() -> Self {
        Self::new(LinearSolver::new())
    }
}

impl TallyingSolver {
    /// `inner` with nothing tallied yet, its re-solves used.
    pub fn new(inner: LinearSolver) -> Self {
        Self {
            inner,
            reuse: true,
            analysed: Tally::default(),
            succeeded: Tally::default(),
            failed: Tally::default(),
            resolved: Tally::default(),
            resolved_values: 0,
            inverse_blocks: Tally::default(),
            block_unknowns: 0,
        }
    }

    /// The calls that factorised (with or without a symbolic analysis, succeeded or not).
    pub fn factorising_calls(&self) -> usize {
        self.analysed.calls + self.succeeded.calls + self.failed.calls
    }

    fn tally(&mut self, since: Instant, symbolic_before: usize, ok: bool) {
        let tally = if self.inner.symbolic_count > symbolic_before {
            &mut self.analysed
        } else if ok {
            &mut self.succeeded
        } else {
            &mut self.failed
        };
        tally.add(since);
    }
}

impl LinearSolve for TallyingSolver {
    fn solve(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        rhs: &mut [f64],
    ) -> Result<Factorization, LinearError> {
        let (t, before) = (Instant::now(), self.inner.symbolic_count);
        let out = self.inner.solve(pattern, a, rhs);
        self.tally(t, before, out.is_ok());
        out
    }

    fn solve_shifted(
        &mut self,
        pattern: u64,
        a: SparseColMatRef<'_, usize, f64>,
        tau: f64,
        rhs: &mut [f64],
    ) -> Result<bool, LinearError> {
        let (t, before) = (Instant::now(), self.inner.symbolic_count);
        let out = self.inner.solve_shifted(pattern, a, tau, rhs);
        self.tally(t, before, matches!(out, Ok(true)));
        out
    }

    fn resolve(&mut self, pattern: u64, rhs: &mut [f64]) -> Result<bool, LinearError> {
        if !self.reuse {
            return Ok(false);
        }
        let t = Instant::now();
        let out = self.inner.resolve(pattern, rhs);
        self.resolved.add(t);
        self.resolved_values += rhs.len();
        out
    }

    fn inverse_block(
        &mut self,
        pattern: u64,
        unknowns: &[usize],
        out: &mut [f64],
    ) -> Result<bool, LinearError> {
        if !self.reuse {
            return Ok(false);
        }
        let t = Instant::now();
        let result = self.inner.inverse_block(pattern, unknowns, out);
        self.inverse_blocks.add(t);
        self.block_unknowns += unknowns.len();
        result
    }
}
