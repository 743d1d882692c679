//! The generic time stepper on a small evolving system: a chain of Maxwell bars of
//! different stiffnesses and rates, held stretched between two fixed ends, creeping as its
//! rest lengths relax. Backward Euler is first order, so halving Δt halves the error; a
//! step that the system refuses is cut, gives what the same halves stepped by hand give,
//! and the steps after it run at the full Δt again once the creep has slowed.

use epimech_core::assembly::{Assembler, ElementSet, Group};
use epimech_core::dofs::DofMap;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::{Bar, Stencil, Vector2};
use epimech_core::linsolve::LinearSolver;
use epimech_core::materials::{Material, MaxwellBar, MaxwellState};
use epimech_core::newton::SystemError;
use epimech_core::stepping::{advance, step, Evolving, StepError, StepOptions};

/// n bars along the x axis between node 0 and node n, both held; every y held.
struct Chain {
    assembler: Assembler,
    bars: Group<Bar<MaxwellBar>>,
    x: Vec<Vector2<f64>>,
    /// A step may change no rest length by more than this fraction (an accuracy limit
    /// that the residual cannot see); infinite for no limit.
    max_rest_change: f64,
    /// End times of the remeshes the driver asked for.
    remeshed_at: Vec<f64>,
    /// Node 1 is admitted only left of this, as a mesh admits only positive triangles;
    /// an update along a refused response lifts the limit, as a flip makes a flattening
    /// triangle sound, if `updates_along` says it can.
    node1_limit: f64,
    updates_along: bool,
    /// Node 1's position at each update along a response.
    updated_at: Vec<f64>,
    /// The Δt of every committed (sub-)step.
    committed: Vec<f64>,
}

impl Chain {
    /// Rest lengths 1, stretched to spacing 1.5: every bar starts at ε = 0.5.
    fn new(n: usize, max_rest_change: f64) -> Self {
        let mut bars = Group::new();
        for i in 0..n {
            let law = MaxwellBar {
                stiffness: 1.0 + i as f64,
                rate: 1.0 / (1.0 + (i % 3) as f64),
                contractility: 0.0,
            };
            let bar = Bar::new(law, MaxwellState { rest_length: 1.0 }).unwrap();
            bars.push(bar, Stencil::direct(&[i, i + 1]));
        }
        let x = (0..=n).map(|i| Vector2::new(1.5 * i as f64, 0.0)).collect();
        let mut fixed = vec![false; 2 * (n + 1)];
        for (k, f) in fixed.iter_mut().enumerate() {
            *f = k % 2 == 1 || k == 0 || k == 2 * n;
        }
        let dofs = DofMap::new(n + 1, &fixed).unwrap();
        let assembler = Assembler::new(dofs, &[&bars as &dyn ElementSet]).unwrap();
        Self {
            assembler,
            bars,
            x,
            max_rest_change,
            remeshed_at: Vec::new(),
            committed: Vec::new(),
            node1_limit: f64::INFINITY,
            updates_along: false,
            updated_at: Vec::new(),
        }
    }

    /// The tension of each bar at the current positions, for a step of `dt` from `states`.
    fn tensions(&self, states: &[MaxwellState], dt: f64) -> Vec<f64> {
        (0..self.bars.len())
            .map(|i| {
                let b = &self.bars.elements[i];
                let p = self.bars.points(i, &self.x);
                let l = (p[1] - p[0]).norm();
                b.material.response(&states[i], l, dt).unwrap().force
            })
            .collect()
    }

    fn states(&self) -> Vec<MaxwellState> {
        self.bars.elements.iter().map(|b| b.state).collect()
    }
}

impl Evolving for Chain {
    type Step<'a> = ElementSystem<'a>;
    type Remesh = ();

    fn step_system(&mut self, dt: f64) -> Result<(ElementSystem<'_>, Vec<f64>), SystemError> {
        let sets: Vec<&dyn ElementSet> = vec![&self.bars];
        Ok(ElementSystem::starting_at(
            &mut self.assembler,
            sets,
            self.x.clone(),
            dt,
        ))
    }

    fn accept(&mut self, u: &[f64], dt: f64) -> Result<(), String> {
        let mut x = self.x.clone();
        self.assembler.dofs().scatter(u, &mut x);
        if x[1].x > self.node1_limit {
            return Err(format!(
                "node 1 at {} is right of {}",
                x[1].x, self.node1_limit
            ));
        }
        for (i, bar) in self.bars.elements.iter().enumerate() {
            let p = self.bars.points(i, &x);
            let next = bar
                .material
                .advance(&bar.state, (p[1] - p[0]).norm(), dt)
                .map_err(|e| e.to_string())?;
            let change = (next.rest_length / bar.state.rest_length - 1.0).abs();
            if change > self.max_rest_change {
                return Err(format!(
                    "bar {i} would change its rest length by {change:.3}"
                ));
            }
        }
        self.x = x;
        Ok(())
    }

    fn commit(&mut self, dt: f64) -> Result<(), SystemError> {
        self.committed.push(dt);
        Ok(self.bars.commit(&self.x, dt)?)
    }

    fn remesh(&mut self, time: f64) -> Result<(), SystemError> {
        self.remeshed_at.push(time);
        Ok(())
    }

    fn remesh_along(&mut self) -> Result<usize, SystemError> {
        self.updated_at.push(self.x[1].x);
        if !self.updates_along {
            return Ok(0);
        }
        self.node1_limit = f64::INFINITY;
        Ok(1)
    }
}

const N: usize = 6;

/// The interior positions at t = 2 s after stepping with `dt`.
fn creep(dt: f64) -> Vec<f64> {
    let mut chain = Chain::new(N, f64::INFINITY);
    let done = advance(
        &mut chain,
        0.0,
        2.0,
        dt,
        &StepOptions::default(),
        &mut LinearSolver::new(),
    )
    .unwrap();
    assert_eq!(done.time, 2.0);
    assert_eq!(done.steps.len(), (2.0 / dt).round() as usize);
    assert!(done.steps.iter().all(|(r, ())| r.cuts == 0));
    chain.x[1..N].iter().map(|p| p.x).collect()
}

#[test]
fn backward_euler_converges_at_first_order_in_dt() {
    let reference = creep(0.2 / 64.0);
    let error = |dt: f64| {
        creep(dt)
            .iter()
            .zip(&reference)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
    };
    let errors = [error(0.2), error(0.1), error(0.05)];
    // The interior does move (the bars relax at different rates), by more than the
    // errors measured.
    let start: Vec<f64> = (1..N).map(|i| 1.5 * i as f64).collect();
    let moved = reference
        .iter()
        .zip(&start)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(moved > 5.0 * errors[0], "moved {moved}, errors {errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        // First order, with the reference's own error (Δt/64) in the ratio.
        assert!((1.8..2.3).contains(&ratio), "errors {errors:?}");
    }
}

#[test]
fn the_tension_is_uniform_along_the_chain_and_relaxes() {
    let mut chain = Chain::new(N, f64::INFINITY);
    let (opts, mut linear) = (StepOptions::default(), LinearSolver::new());
    let mut last = f64::INFINITY;
    for k in 0..10 {
        let before = chain.states();
        step(&mut chain, k as f64 * 0.5, 0.5, &opts, &mut linear).unwrap();
        // Equilibrium of the step's problem: one tension throughout the chain.
        let t = chain.tensions(&before, 0.5);
        assert!(t.iter().all(|f| (f - t[0]).abs() <= 1e-9 * t[0]), "{t:?}");
        assert!(t[0] > 0.0 && t[0] < last, "{} after {last}", t[0]);
        last = t[0];
        // The committed state is the one the step ends in, at the step's Δt.
        for (i, b) in chain.bars.elements.iter().enumerate() {
            let p = chain.bars.points(i, &chain.x);
            let end = b.material.advance(&before[i], (p[1] - p[0]).norm(), 0.5);
            assert_eq!(end.unwrap(), b.state);
        }
    }
}

#[test]
fn a_refused_step_is_cut_and_the_next_steps_recover_the_full_dt() {
    let (opts, dt) = (StepOptions::default(), 0.5);
    let mut cut = Chain::new(N, 0.05);
    let mut linear = LinearSolver::new();
    let first = step(&mut cut, 0.0, dt, &opts, &mut linear).unwrap();
    assert!(first.cuts >= 1 && first.substeps >= 2, "{first:?}");
    assert_eq!(cut.committed.len(), first.substeps);
    assert_eq!(cut.committed.iter().sum::<f64>(), dt);
    let smallest = cut.committed.iter().fold(dt, |m, &d| m.min(d));
    assert_eq!(smallest, dt / (1 << first.cuts) as f64);
    // The same sub-steps by hand, with no cut allowed, reach the same state bit for bit.
    let mut by_hand = Chain::new(N, 0.05);
    let no_cuts = StepOptions {
        max_cuts: 0,
        ..StepOptions::default()
    };
    let mut time = 0.0;
    for &sub in &cut.committed {
        step(&mut by_hand, time, sub, &no_cuts, &mut linear).unwrap();
        time += sub;
    }
    assert_eq!(by_hand.x, cut.x);
    // Once the creep has slowed, a full step passes uncut.
    let mut time = dt;
    let mut uncut_at = None;
    for _ in 0..40 {
        let r = step(&mut cut, time, dt, &opts, &mut linear).unwrap();
        time += dt;
        if r.cuts == 0 {
            uncut_at = Some(time);
            break;
        }
    }
    assert!(
        uncut_at.is_some(),
        "every step needed a cut until t = {time}"
    );
}

#[test]
fn a_step_that_cannot_be_cut_enough_is_an_error_and_leaves_the_state() {
    let mut chain = Chain::new(N, 1e-6);
    let before = chain.x.clone();
    let opts = StepOptions {
        max_cuts: 3,
        ..StepOptions::default()
    };
    let err = step(&mut chain, 1.0, 0.5, &opts, &mut LinearSolver::new()).unwrap_err();
    match &err {
        StepError::Failed {
            cuts, dt, reason, ..
        } => {
            assert_eq!((*cuts, *dt), (3, 0.5 / 8.0));
            assert!(reason.contains("rest length"), "{reason}");
        }
        e => panic!("{e}"),
    }
    assert!(err.to_string().contains("failed after 3 cuts"), "{err}");
    assert_eq!(chain.x, before);
    // Δt = 0 is not cut: halving it gives the same problem.
    let mut frozen = Chain::new(N, -1.0);
    let err = step(&mut frozen, 0.0, 0.0, &opts, &mut LinearSolver::new()).unwrap_err();
    assert!(matches!(err, StepError::Failed { cuts: 0, .. }), "{err}");
    assert!(err.to_string().contains("instantaneous"), "{err}");
    // A Δt that is not a time is refused by name.
    let err = step(&mut frozen, 0.0, f64::NAN, &opts, &mut LinearSolver::new()).unwrap_err();
    assert!(err.to_string().contains("`dt` = NaN"), "{err}");
}

#[test]
fn advance_remeshes_after_every_step_and_lands_on_the_end() {
    let mut chain = Chain::new(N, f64::INFINITY);
    let done = advance(
        &mut chain,
        1.0,
        2.0,
        0.3,
        &StepOptions::default(),
        &mut LinearSolver::new(),
    )
    .unwrap();
    assert_eq!(done.steps.len(), 4);
    assert_eq!(done.time, 2.0);
    let want = [1.0 + 0.3, 1.0 + 0.6, 1.0 + 0.9, 2.0];
    assert_eq!(chain.remeshed_at.len(), 4);
    for (a, b) in chain.remeshed_at.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{:?}", chain.remeshed_at);
    }
}

#[test]
fn a_newton_failure_is_cut_too() {
    // From equilibrium, three Newton iterations suffice for a small step only: the residual
    // after them is quadratic in the step's first residual, which grows with Δt.
    let few = StepOptions {
        newton: epimech_core::newton::NewtonOptions {
            max_iterations: 3,
            ..Default::default()
        },
        max_cuts: 8,
        final_attempt_iterations: 3,
        ..StepOptions::default()
    };
    let uncut = StepOptions {
        max_cuts: 0,
        ..few.clone()
    };
    let mut linear = LinearSolver::new();
    let equilibrated = |linear: &mut LinearSolver| {
        let mut chain = Chain::new(N, f64::INFINITY);
        step(&mut chain, 0.0, 0.5, &StepOptions::default(), linear).unwrap();
        chain
    };
    // One step of 2 s from equilibrium, uncut.
    let from_equilibrium = |opts: &StepOptions, linear: &mut LinearSolver| {
        step(&mut equilibrated(linear), 0.5, 2.0, opts, linear)
    };
    match from_equilibrium(&uncut, &mut linear) {
        Err(StepError::Failed { reason, .. }) => {
            assert!(reason.contains("no convergence"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    // With nothing to fall back on, the attempt may take `final_attempt_iterations`: the
    // same uncut step converges when that budget is the larger.
    let last_chance = StepOptions {
        final_attempt_iterations: 30,
        ..uncut.clone()
    };
    let r = from_equilibrium(&last_chance, &mut linear).unwrap();
    assert!(r.cuts == 0 && r.newton_iterations > 3, "{r:?}");
    let mut chain = equilibrated(&mut linear);
    let r = step(&mut chain, 0.5, 2.0, &few, &mut linear).unwrap();
    assert!(
        r.cuts >= 1 && r.newton_iterations <= 3 * r.substeps,
        "{r:?}"
    );
    assert_eq!(chain.committed[1..].iter().sum::<f64>(), 2.0);
}

/// A two-bar chain of stiffnesses 1 and 2 at uniform spacing 1.5: out of balance, its
/// Δt = 0 response moves node 1 right, the softer bar stretching more. Node 1 is
/// admitted only left of `limit`.
fn unbalanced_pair(limit: f64, updates_along: bool) -> Chain {
    let mut chain = Chain::new(2, f64::INFINITY);
    chain.node1_limit = limit;
    chain.updates_along = updates_along;
    chain
}

/// The Δt = 0 response with `remeshes` updates along it allowed: how many it took.
fn respond(chain: &mut Chain, remeshes: usize) -> Result<usize, StepError> {
    let options = StepOptions {
        max_remeshes_along: remeshes,
        ..StepOptions::default()
    };
    let report = step(chain, 0.0, 0.0, &options, &mut LinearSolver::new())?;
    Ok(report.remeshes_along)
}

#[test]
fn a_refused_response_is_updated_part_of_the_way_and_ends_at_the_updated_equilibrium() {
    let mut free = unbalanced_pair(f64::INFINITY, false);
    assert_eq!(respond(&mut free, 0).unwrap(), 0);
    let end = free.x[1].x;
    let limit = 1.6;
    assert!(
        end > limit,
        "the response must cross the limit: it ends at {end}"
    );
    let mut pair = unbalanced_pair(limit, true);
    assert_eq!(respond(&mut pair, 8).unwrap(), 1);
    // 0.9 of the admissible stretch from 1.5 towards the refused end.
    let expected = 1.5 + 0.9 * (limit - 1.5);
    println!(
        "updated at x = {:?} (expected {expected}), ended at {} (free equilibrium {end})",
        pair.updated_at, pair.x[1].x
    );
    assert_eq!(pair.updated_at.len(), 1);
    assert!((pair.updated_at[0] - expected).abs() < 1e-9);
    assert!((pair.x[1].x - end).abs() < 1e-9);
    assert_eq!(
        pair.committed,
        [0.0],
        "only the response's end is committed"
    );
}

#[test]
fn a_refusal_stands_without_an_update_or_with_none_allowed() {
    let mut inert = unbalanced_pair(1.6, false);
    let err = respond(&mut inert, 8).unwrap_err().to_string();
    assert!(err.contains("right of 1.6"), "{err}");
    assert_eq!(inert.updated_at.len(), 1, "the model was asked once");
    let mut off = unbalanced_pair(1.6, true);
    let err = respond(&mut off, 0).unwrap_err().to_string();
    assert!(err.contains("right of 1.6"), "{err}");
    assert!(off.updated_at.is_empty(), "with 0 the model is never asked");
    // As any failed attempt: nothing committed, the state where the response started.
    for chain in [&inert, &off] {
        assert!(chain.committed.is_empty(), "{:?}", chain.committed);
        assert_eq!(chain.x[1].x, 1.5);
    }
}
