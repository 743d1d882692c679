//! The model's protocol without the application: a tissue built from the model's own parts,
//! run whole by `Protocol::run` and driven piece by piece as a host such as the Python
//! `Session` drives it, must give the same A(t) to the bit.

use epimech_model::mesh::{hex_disc, Triangulation};
use epimech_model::protocol::{
    Observer, Phase, Progress, Protocol, ProtocolSetup, RecordLog, StepRecord,
};
use epimech_model::{Params, Tissue};
use std::sync::atomic::{AtomicBool, Ordering};

/// A small jittered disc (6 rings: with fewer, a flip joins the wound edge to the rim and
/// the run ends open there; the jitter gives the remeshing something to do) and a protocol
/// cut short, with a purse-string ramp and relaxation and a shrinking target area, so
/// that every piece of the schedule is exercised.
fn setup() -> (Tissue, ProtocolSetup) {
    setup_with(Params::default())
}

/// [`setup`] with fluidisation near the wound (its rates are frozen at each build from
/// the positions then, which a rebuild from the keyed state must not recompute).
fn fluidised() -> (Tissue, ProtocolSetup) {
    let mut params = Params::default();
    params.effects.fluidisation = 3.0;
    setup_with(params)
}

fn setup_with(mut params: Params) -> (Tissue, ProtocolSetup) {
    params.purse_string.ramp_time = 90.0;
    // Slow enough that the wound reaches Eq (3) before the string relaxes: at 2e-3, with
    // the wound edge at ε_V since session 13, it stalls at 0.69 A(t_ab) and reopens.
    params.purse_string.relax_rate = 5e-4;
    // Fig 6 (e)–(h)'s purse string and δ: the wound closes through flips and Eq (3)
    // within the short schedule.
    params.purse_string.eps_w = 3.0;
    params.remodel.delta = 0.2;
    params.effects.area_rate = -1e-4;
    let centres = hex_disc(6, 1.0, 0.15, 7).unwrap();
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let tissue = Tissue::new(params, centres, tri).unwrap();
    let mut s = ProtocolSetup::default();
    s.schedule.recoil_duration = 60.0;
    // Its first intercalations come at about 360 s (session 13).
    s.schedule.t_end = 600.0;
    (tissue, s)
}

#[test]
fn driving_the_pieces_is_the_whole_run() {
    let (tissue, setup) = setup();
    let mut whole = Protocol::new(setup, tissue);
    let mut rows = RecordLog::default();
    whole.run(&mut rows, &AtomicBool::new(false)).unwrap();
    let want: Vec<(f64, f64, usize)> = rows
        .0
        .iter()
        .filter(|r| r.phase != Phase::Precondition.name())
        .map(|r| (r.time_s, r.wound_area_rel, r.n_remodel))
        .collect();
    assert!(whole.summary.completed, "{}", whole.summary.stop_reason);
    assert!(
        want.len() > 10,
        "too few rows after ablation: {}",
        want.len()
    );
    assert_eq!(rows_with_restart(None), want);
    assert!(whole.summary.n_remodel > 0, "no topology change to compare");
}

/// `solver.ordering = "nested-dissection"` with `solver.mixed_precision` gives the run of
/// the default linear solver to within the solves' tolerance: the same rows, steps and
/// topology changes, A/A(t_ab) within 1e-6 (the Newton tolerances are relative 1e-8 on
/// the residual; measured: see docs/PERFORMANCE.md, session 15), with the dissection
/// and the single-precision factor in use.
#[test]
fn nested_dissection_and_mixed_precision_give_the_default_run() {
    let run = |large: bool| {
        let (tissue, mut setup) = setup();
        if large {
            setup.solver.ordering = epimech_model::protocol::TangentOrdering::NestedDissection;
            setup.solver.mixed_precision = true;
        }
        let mut p = Protocol::new(setup, tissue);
        let mut rows = RecordLog::default();
        p.run(&mut rows, &AtomicBool::new(false)).unwrap();
        assert!(p.summary.completed, "{}", p.summary.stop_reason);
        (rows.0, p)
    };
    let (want, default) = run(false);
    let (got, large) = run(true);
    let linear = large.linear_solver();
    assert!(linear.mixed_precision && linear.refinement_steps() > 0);
    assert_eq!(default.linear_solver().refinement_steps(), 0);
    assert!(
        linear.symbolic_count > linear.ordering_fallbacks,
        "no pattern ordered by the dissection: {} analyses, {} fallbacks",
        linear.symbolic_count,
        linear.ordering_fallbacks
    );
    assert_eq!(got.len(), want.len());
    assert_eq!(large.summary.steps, default.summary.steps);
    assert_eq!(large.summary.n_remodel, default.summary.n_remodel);
    assert!(large.summary.n_remodel > 0, "no topology change to compare");
    let mut worst: f64 = 0.0;
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.time_s, g.n_remodel), (w.time_s, w.n_remodel));
        if w.wound_area_rel.is_finite() {
            worst = worst.max((g.wound_area_rel - w.wound_area_rel).abs());
        }
        let e = (g.energy_total - w.energy_total).abs() / w.energy_total.abs().max(1e-12);
        assert!(
            e < 1e-6,
            "energy at {} s: {} against {}",
            w.time_s,
            g.energy_total,
            w.energy_total
        );
    }
    println!(
        "largest |ΔA/A(t_ab)|: {worst:.2e}; analyses {}, minimum-degree fallbacks {}, last \
         refinement steps {}, double-precision fallbacks of the last pattern {}",
        linear.symbolic_count,
        linear.ordering_fallbacks,
        linear.refinement_steps(),
        linear.mixed_fallbacks()
    );
    assert!(worst < 1e-6, "A/A(t_ab) differs by {worst:.2e}");
}

/// The rows from ablation on (time, A/A(t_ab), topology changes so far) of the protocol
/// driven piece by piece, as the Python `Session` drives it; with `restart_at = Some(k)` the tissue is rebuilt from its keyed
/// state alone before scheduled step k and driven on by a new `Protocol` (a fresh linear
/// solver) that carries the summary over: what resuming from a checkpoint of the keyed
/// state would do.
fn rows_with_restart(restart_at: Option<usize>) -> Vec<(f64, f64, usize)> {
    let (tissue, setup) = setup();
    let cancel = AtomicBool::new(false);
    let mut p = Protocol::new(setup, tissue);
    let mut t = 0.0;
    p.precondition(&mut RecordLog::default(), &cancel, &mut t)
        .unwrap();
    let [x, y] = p.setup.wound.centre;
    let centre = epimech_model::elements::Vector2::new(x, y);
    p.ablate(centre, p.setup.wound.radius).unwrap();
    p.elastic_response().unwrap();
    let wound_area_at_ablation = p.summary.wound_area_at_ablation;
    let mut rows = vec![(
        0.0,
        p.tissue.wound_area() / wound_area_at_ablation,
        p.tissue.n_remodel,
    )];
    let mut t = 0.0;
    let mut k = 0;
    while t < p.setup.schedule.t_end - 1e-9 {
        if restart_at == Some(k) {
            let tissue = p.tissue.rebuilt_from_keyed_state().unwrap();
            let summary = p.summary.clone();
            p = Protocol::new(p.setup.clone(), tissue);
            p.summary = summary;
        }
        let step = p.scheduled_step(t).unwrap();
        t = step.record.time_s;
        rows.push((t, step.record.wound_area_rel, step.record.n_remodel));
        k += 1;
        if p.closed_by(&step).is_some() {
            break;
        }
    }
    rows
}

#[test]
fn a_tissue_rebuilt_from_its_keyed_state_steps_on_bit_for_bit() {
    let want = rows_with_restart(None);
    // In recoil (step 3), and in closure after topology changes.
    let in_closure = want.iter().position(|r| r.2 > 0).unwrap() + 2;
    assert!(
        in_closure < want.len(),
        "no closure step after a topology change"
    );
    for k in [3, in_closure] {
        assert_eq!(
            rows_with_restart(Some(k)),
            want,
            "restarted before step {k}"
        );
    }
}

/// Keeps every row, and sets `cancel` once it holds `stop_after` rows, as Ctrl-C would.
struct StopAfter<'a> {
    rows: Vec<StepRecord>,
    stop_after: usize,
    cancel: &'a AtomicBool,
}

impl Observer for StopAfter<'_> {
    fn record(&mut self, r: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.rows.push(r.clone());
        if self.rows.len() == self.stop_after {
            self.cancel.store(true, Ordering::Relaxed);
        }
        Ok(())
    }
}

/// Each row as text, every float in its shortest exact form.
fn bits(rows: &[StepRecord]) -> Vec<String> {
    rows.iter().map(|r| format!("{r:?}")).collect()
}

/// A run of the protocol tests: its tissue and setup.
type Case = fn() -> (Tissue, ProtocolSetup);

/// The uninterrupted run (its protocol and rows) of `case`, and two rows to stop after:
/// one in preconditioning and one after ablation (in closure, past a topology change).
fn uninterrupted(case: Case) -> (Protocol, Vec<StepRecord>, [usize; 2]) {
    let (tissue, setup) = case();
    let mut whole = Protocol::new(setup, tissue);
    let mut want = RecordLog::default();
    whole.run(&mut want, &AtomicBool::new(false)).unwrap();
    let n_pre = want.0.iter().filter(|r| r.phase == "precondition").count();
    assert!(
        n_pre > 3 && want.0.len() > n_pre + 10,
        "rows: {n_pre} of {}",
        want.0.len()
    );
    let first_change = want
        .0
        .iter()
        .position(|r| r.n_remodel > 0 && r.phase == "closure")
        .expect("no topology change in closure");
    (whole, want.0, [n_pre / 2, first_change + 2])
}

/// The run of `case` stopped by `cancel` once it holds `stop_after` rows, as Ctrl-C would
/// stop it: the protocol, its progress and its rows.
fn stopped_after(case: Case, stop_after: usize) -> (Protocol, Progress, Vec<StepRecord>) {
    let (tissue, setup) = case();
    let cancel = AtomicBool::new(false);
    let mut obs = StopAfter {
        rows: Vec::new(),
        stop_after,
        cancel: &cancel,
    };
    let mut progress = Progress::start();
    let mut p = Protocol::new(setup, tissue);
    p.run_from(&mut progress, &mut obs, &cancel).unwrap();
    assert_eq!(p.summary.stop_reason, "interrupted");
    assert_eq!(obs.rows.len(), stop_after);
    (p, progress, obs.rows)
}

/// Runs `p` on from `progress` to the end, after the `rows` it stopped with; asserts the
/// rows and the summary are the uninterrupted run's, to the bit.
fn assert_runs_on_as_the_run(
    p: &mut Protocol,
    progress: &mut Progress,
    rows: Vec<StepRecord>,
    (whole, want): (&Protocol, &[StepRecord]),
    what: &str,
) {
    let cancel = AtomicBool::new(false);
    let mut obs = StopAfter {
        rows,
        stop_after: usize::MAX,
        cancel: &cancel,
    };
    p.run_from(progress, &mut obs, &cancel).unwrap();
    // As text (`{:?}` is exact for floats): the rows before ablation hold NaN.
    assert_eq!(bits(&obs.rows), bits(want), "{what}");
    assert_eq!(p.summary, whole.summary, "{what}");
}

#[test]
fn a_run_stopped_and_resumed_from_its_progress_is_the_uninterrupted_run() {
    resumed_is_uninterrupted(setup);
}

/// With fluidisation the rate factors are part of the state: a rebuild that recomputed
/// them from the positions would change the run.
#[test]
fn a_fluidised_run_stopped_and_resumed_is_the_uninterrupted_run() {
    resumed_is_uninterrupted(fluidised);
}

/// Stops the run of `case` in preconditioning and in closure past a topology change,
/// resumes each from the keyed state, the progress and the summary (what a checkpoint
/// holds), and compares every row and the summary with the uninterrupted run's.
fn resumed_is_uninterrupted(case: Case) {
    let (whole, want, stops) = uninterrupted(case);
    for stop_after in stops {
        let (p, mut progress, rows) = stopped_after(case, stop_after);
        // What a checkpoint holds: the keyed state, the progress and the summary.
        let mut resumed = Protocol::new(
            p.setup.clone(),
            p.tissue.rebuilt_from_keyed_state().unwrap(),
        );
        resumed.summary = p.summary.clone();
        let what = format!("stopped after row {stop_after}");
        assert_runs_on_as_the_run(&mut resumed, &mut progress, rows, (&whole, &want), &what);
    }
}

/// A protocol cloned where a run stopped (in preconditioning, and in closure past a
/// topology change) runs on from there to the uninterrupted run's rows and summary, to the
/// bit, and so does the original after the clone has run to the end: the two share no
/// state.
#[test]
fn a_cloned_protocol_runs_on_as_the_original_and_apart_from_it() {
    let (whole, want, stops) = uninterrupted(setup);
    for stop_after in stops {
        let (mut original, mut progress, rows) = stopped_after(setup, stop_after);
        let mut clone = original.clone();
        // The clone first, to the end: had it shared a part of the original's state, the
        // original's rows below would be the clone's continuation's, not the run's.
        let what = format!("clone, stopped after row {stop_after}");
        let (mut clone_progress, clone_rows) = (progress.clone(), rows.clone());
        assert_runs_on_as_the_run(
            &mut clone,
            &mut clone_progress,
            clone_rows,
            (&whole, &want),
            &what,
        );
        let what = format!("original, stopped after row {stop_after}");
        assert_runs_on_as_the_run(&mut original, &mut progress, rows, (&whole, &want), &what);
    }
}
