//! `--breakdown`: where a relaxation's time goes. The system and the linear solver are
//! wrapped so that each call the Newton driver makes through their traits is counted and
//! timed; what the driver does itself (the Lanczos bound of the shift scan, the element
//! bound's copies of K, the vector updates) is the solve's time less these. Instrumentation
//! only: the wrapped calls are the same calls in the same order, so the iterates are too.

use epimech_core::linsolve::{Tally, TallyingSolver};
use epimech_core::newton::{System, SystemError, Tangent};
use faer::sparse::SparseColMatRef;
use std::time::{Duration, Instant};

/// The default linear solver with its calls tallied (the core's wrapper).
pub type TimedSolver = TallyingSolver;

/// A system whose trait calls are tallied.
pub struct TimedSystem<'s, S: System> {
    pub inner: &'s mut S,
    pub tangent: Tally,
    pub convex_tangent: Tally,
    pub residual: Tally,
    pub energy: Tally,
    pub model_errors: Tally,
}

impl<'s, S: System> TimedSystem<'s, S> {
    pub fn new(inner: &'s mut S) -> Self {
        Self {
            inner,
            tangent: Tally::default(),
            convex_tangent: Tally::default(),
            residual: Tally::default(),
            energy: Tally::default(),
            model_errors: Tally::default(),
        }
    }
}

impl<S: System> System for TimedSystem<'_, S> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    fn residual(&mut self, u: &[f64], r: &mut [f64]) -> Result<f64, SystemError> {
        let t = Instant::now();
        let e = self.inner.residual(u, r);
        self.residual.add(t);
        e
    }

    fn tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Result<(f64, SparseColMatRef<'_, usize, f64>), SystemError> {
        let t = Instant::now();
        let out = self.inner.tangent(u, r);
        self.tangent.add(t);
        out
    }

    fn convex_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        let t = Instant::now();
        let out = self.inner.convex_tangent(u, r);
        self.convex_tangent.add(t);
        out
    }

    fn projected_tangent(
        &mut self,
        u: &[f64],
        r: &mut [f64],
    ) -> Option<Result<Tangent<'_>, SystemError>> {
        let t = Instant::now();
        let out = self.inner.projected_tangent(u, r);
        self.convex_tangent.add(t);
        out
    }

    fn pattern_id(&self) -> u64 {
        self.inner.pattern_id()
    }

    fn energy_only(&mut self, u: &[f64]) -> Option<Result<f64, SystemError>> {
        let t = Instant::now();
        let out = self.inner.energy_only(u);
        self.energy.add(t);
        out
    }

    fn parts(&self) -> usize {
        self.inner.parts()
    }

    fn part_unknowns(&self, p: usize, out: &mut Vec<usize>) {
        self.inner.part_unknowns(p, out)
    }

    fn part_model_errors(
        &mut self,
        u: &[f64],
        du: &[f64],
        errors: &mut [f64],
    ) -> Result<(), SystemError> {
        let t = Instant::now();
        let out = self.inner.part_model_errors(u, du, errors);
        self.model_errors.add(t);
        out
    }
}

/// The tallies of one relaxation, by row, and the time of the whole solve.
pub struct Breakdown {
    rows: Vec<(&'static str, Tally)>,
    solve: Duration,
    iterations: usize,
    /// Right-hand sides the solves with the last factor solved.
    resolved_columns: usize,
    block_unknowns: usize,
}

impl Breakdown {
    /// The tallies of a relaxation of `iterations` iterations that took `solve` in all
    /// (`pattern`: the assembler's construction before it).
    pub fn new<S: System>(
        system: &TimedSystem<'_, S>,
        linear: &TimedSolver,
        pattern: Duration,
        solve: Duration,
        iterations: usize,
    ) -> Self {
        let rows = vec![
            (
                "pattern (Assembler::new, before the solve)",
                Tally {
                    calls: 1,
                    time: pattern,
                },
            ),
            ("tangent assembly (with R and W)", system.tangent),
            (
                "convexified tangent assembly (--convexify, --project)",
                system.convex_tangent,
            ),
            (
                "residual evaluations (line search, full-step tests)",
                system.residual,
            ),
            ("energy-only evaluations (line search)", system.energy),
            ("element model errors (element bound)", system.model_errors),
            (
                "symbolic analysis + first numeric factorisation",
                linear.analysed,
            ),
            (
                "numeric factorisation + solves, succeeded",
                linear.succeeded,
            ),
            (
                "numeric factorisation, failed (shift too small)",
                linear.failed,
            ),
            (
                "solves with the last factor (re-solves, --convexify)",
                linear.resolved,
            ),
            (
                "blocks of the last factor's inverse (the same)",
                linear.inverse_blocks,
            ),
        ];
        Self {
            rows,
            solve,
            iterations,
            resolved_columns: linear.resolved_values / system.dim().max(1),
            block_unknowns: linear.block_unknowns,
        }
    }

    /// The faster of two relaxations (the same calls: a repeat of the same deterministic
    /// relaxation), so that a run slowed by other processes on a shared machine drops out.
    pub fn faster(self, other: Self) -> Self {
        if other.solve < self.solve {
            other
        } else {
            self
        }
    }

    pub fn print(&self, repeats: usize) {
        let iterations = self.iterations.max(1) as f64;
        let solve_ms = 1e3 * self.solve.as_secs_f64();
        let counted: f64 = self.rows[1..].iter().map(|(_, t)| t.ms()).sum();
        println!(
            "breakdown of the solve ({} iterations, {solve_ms:.2} ms; the fastest of {repeats}):",
            self.iterations
        );
        for (what, t) in &self.rows {
            println!(
                "  {what:<55} {:>4} calls {:>9.3} ms  {:>5.1} %  {:>7.3} ms/iteration",
                t.calls,
                t.ms(),
                100.0 * t.ms() / solve_ms,
                t.ms() / iterations
            );
        }
        let rest = solve_ms - counted;
        println!(
            "  {:<55}            {rest:>9.3} ms  {:>5.1} %  {:>7.3} ms/iteration",
            "the driver itself (Lanczos bound, copies of K, updates)",
            100.0 * rest / solve_ms,
            rest / iterations
        );
        println!(
            "  (the solves with the last factor: {} right-hand sides; the blocks: {} unknowns)",
            self.resolved_columns, self.block_unknowns
        );
    }
}
