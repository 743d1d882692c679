//! Convergence under Δt with the topology changes inside a closure step (issue 19 item 4,
//! docs/MODEL.md §9): with `protocol.topology_rounds` each change is followed by the
//! tissue's instantaneous response at the time it happens, so halving Δt moves A(t) by
//! the scheme's own error only, not by the one-step lag after every change. Prints what
//! it measured (`--nocapture`).

#[path = "common/protocol.rs"]
mod common;

use common::{config, fig6_efgh, simulate, worst_difference, worst_difference_within};
use epimech::output::StepRecord;

/// Fig 6 (e)–(h) on 7 rings, which closes through flips and intercalations, with closure
/// step `dt` (recoil steps of dt/2) and `rounds` rounds of topology changes per step.
fn closing_run(dt: f64, rounds: usize) -> (f64, Vec<StepRecord>) {
    let mut c = fig6_efgh(config(7));
    c.protocol.closure_dt = dt;
    c.protocol.recoil_dt = dt / 2.0;
    c.protocol.topology_rounds = rounds;
    let (s, rows) = simulate(&c);
    let changes = rows.last().map_or(0, |r| r.n_remodel);
    println!(
        "Δt {dt}, {rounds} rounds: {} at {:?} s, {changes} topology changes",
        s.stop_reason, s.closure_time_s
    );
    let closed = s.closure_time_s.expect("the Fig 6 (e)–(h) wound closes");
    assert!(changes > 0, "no topology change: the test would be empty");
    (closed, rows)
}

/// Event times are compared to within the coarse step: a change whose trigger falls
/// between two coarse steps is taken up to one step later at Δt 10 s than at 5 s whatever
/// the rounds do, and the pointwise difference is then that event's jump (0.031 at the
/// last intercalation before closure, session 13; docs/MODEL.md §9).
#[test]
fn topology_changes_within_a_step_make_the_wound_area_converge_under_dt() {
    let (t10, a10) = closing_run(10.0, 8);
    let (t5, a5) = closing_run(5.0, 8);
    let (_, lagged10) = closing_run(10.0, 0);
    let (_, lagged5) = closing_run(5.0, 0);
    let within = worst_difference_within(&a10, &a5, 10.0);
    let lagged = worst_difference_within(&lagged10, &lagged5, 10.0);
    println!(
        "Δt 10 vs 5, worst |ΔA/A(t_ab)| with event times to within 10 s: {within:.4} with \
         rounds, {lagged:.4} without (pointwise {:.4} and {:.4}); closure {t10} vs {t5} s",
        worst_difference(&a10, &a5),
        worst_difference(&lagged10, &lagged5)
    );
    assert!(within < 0.02, "Δt 10 vs 5: {within}");
    assert!((t10 - t5).abs() <= 0.02 * t5, "closure {t10} vs {t5}");
    // Without the rounds, each change is felt one step late, and the lags add up over the
    // run's events: that is what the rounds remove.
    assert!(
        lagged > 3.0 * within,
        "without rounds {lagged}, with {within}"
    );
}

/// The comparison itself (no simulation): a jump taken one step later is a time error
/// within one step and a whole jump pointwise; an offset in area stays an area error at
/// any tolerance, and a lag of two steps is not forgiven by a tolerance of one.
#[test]
fn the_event_tolerant_comparison_counts_a_lag_as_time_and_an_offset_as_area() {
    let curve = |jump_at: f64, offset: f64| -> Vec<StepRecord> {
        (0..20)
            .map(|k| {
                let t = 10.0 * k as f64;
                let a = if t < jump_at { 1.0 } else { 0.5 };
                StepRecord {
                    time_s: t,
                    wound_area_rel: a + offset,
                    ..Default::default()
                }
            })
            .collect()
    };
    let base = curve(100.0, 0.0);
    let lagged = curve(110.0, 0.0);
    assert!((worst_difference(&base, &lagged) - 0.5).abs() < 1e-12);
    assert!(worst_difference_within(&base, &lagged, 10.0) < 1e-12);
    assert!((worst_difference_within(&base, &lagged, 0.0) - 0.5).abs() < 1e-9);
    let two_steps = curve(120.0, 0.0);
    assert!(worst_difference_within(&base, &two_steps, 10.0) > 0.4);
    let offset = curve(100.0, 0.02);
    let d = worst_difference_within(&base, &offset, 10.0);
    assert!((d - 0.02).abs() < 1e-12, "{d}");
}
