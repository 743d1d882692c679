//! The purse-string delay (`purse_string.delay`, docs/MODEL.md §2f, our extension): the
//! wound edge stays a plain junction (ε_V) until t_c + delay, the schedule lands a step
//! on that onset, and A(t) moves with the delay continuously, not by whole steps. And the
//! shrink exponent (`purse_string.shrink_exponent`, §2g, our extension): the drive scales
//! with the wound's radius, read at each step's start, and converges with the step.

mod common;

use epimech_model::protocol::{Phase, Protocol, ProtocolSetup, RecordLog};
use epimech_model::{Params, ShrinkReference};
use std::sync::atomic::AtomicBool;

const TC: f64 = 60.0;

/// A 5-ring regular disc under the far field, Table 1, recoil 60 s, closure at the
/// default 10-s step to 300 s (no topology change yet), with the given delay.
fn protocol(delay: f64, ramp_time: f64) -> Protocol {
    shrinking(delay, ramp_time, 0.0)
}

/// [`protocol`] with the purse string's shrink exponent β.
fn shrinking(delay: f64, ramp_time: f64, beta: f64) -> Protocol {
    let mut params = Params::default();
    params.purse_string.delay = delay;
    params.purse_string.ramp_time = ramp_time;
    params.purse_string.shrink_exponent = beta;
    let tissue = common::disc(5, params);
    let mut s = ProtocolSetup::default();
    s.schedule.recoil_duration = TC;
    s.schedule.t_end = 300.0;
    Protocol::new(s, tissue)
}

/// (time, A/A(t_ab)) of every row after ablation.
fn rows(delay: f64) -> Vec<(f64, f64)> {
    let mut p = protocol(delay, 0.0);
    let mut log = RecordLog::default();
    p.run(&mut log, &AtomicBool::new(false)).unwrap();
    assert!(
        p.summary.completed,
        "delay {delay}: {}",
        p.summary.stop_reason
    );
    log.0
        .iter()
        .filter(|r| r.phase != Phase::Precondition.name())
        .map(|r| (r.time_s, r.wound_area_rel))
        .collect()
}

#[test]
fn the_wound_edge_is_a_junction_until_the_onset_and_the_law_runs_from_it() {
    let (delay, ramp) = (95.0, 40.0);
    let p = protocol(delay, ramp);
    let eps_v = p.tissue.params.material.eps_v;
    let eps_w = p.tissue.params.purse_string.eps_w;
    for t in [TC, TC + 1.0, TC + 50.0, TC + delay] {
        assert_eq!(p.purse_contractility(t), None, "t = {t}");
    }
    for since in [1.0, 17.0, 39.0, 40.0, 100.0] {
        let want = eps_v + (eps_w - eps_v) * (since / ramp).min(1.0);
        let got = p.purse_contractility(TC + delay + since).unwrap();
        assert!(
            (got - want).abs() < 1e-12,
            "since {since}: {got} against {want}"
        );
    }
    // Delay 0 is the paper's onset at t_c.
    let p0 = protocol(0.0, 0.0);
    assert_eq!(p0.purse_contractility(TC), None);
    assert_eq!(p0.purse_contractility(TC + 1e-3), Some(eps_w));
}

#[test]
fn a_delay_lands_a_step_on_its_onset_and_moves_the_area_continuously() {
    let delays = [62.0, 64.0, 66.0];
    let runs: Vec<Vec<(f64, f64)>> = delays.iter().map(|&d| rows(d)).collect();
    let paper = rows(0.0);
    for (d, r) in delays.iter().zip(&runs) {
        let onset = TC + d;
        assert!(
            r.iter().any(|&(t, _)| (t - onset).abs() < 1e-9),
            "delay {d}: no step ends at the onset {onset} s"
        );
        // Up to the last common step before any onset (t_c + 60 s) the runs are the same
        // run, bit for bit: a purse string that has not started changes nothing.
        let before = |r: &Vec<(f64, f64)>| -> Vec<(f64, f64)> {
            r.iter()
                .copied()
                .filter(|&(t, _)| t <= TC + 60.0 + 1e-9)
                .collect()
        };
        assert_eq!(before(r), before(&runs[0]), "delay {d}");
    }
    // The paper's onset closes sooner than any delayed one.
    let end = |r: &Vec<(f64, f64)>| r.last().unwrap().1;
    assert!(
        end(&paper) < end(&runs[0]) - 1e-3,
        "{} {}",
        end(&paper),
        end(&runs[0])
    );
    // A(t_end) grows with the delay by nearly equal amounts per 2 s: with the onset
    // rounded to whole steps the three delays (one step, 60–70 s) would give one run.
    let d1 = end(&runs[1]) - end(&runs[0]);
    let d2 = end(&runs[2]) - end(&runs[1]);
    assert!(
        d1 > 1e-5 && d2 > 1e-5,
        "A(t_end) does not grow with the delay: {d1:e} {d2:e}"
    );
    assert!(
        (d1 - d2).abs() < 0.25 * d1,
        "A(t_end) is not smooth in the delay: {d1:e} then {d2:e} per 2 s"
    );
}

/// The stall watch starts with the purse string: a wound waiting for a delayed onset has
/// not stalled, however still it is. With a tolerance no change can stay within, the
/// watch stops the run one window after it starts watching.
#[test]
fn the_stall_watch_starts_with_the_delayed_purse_string() {
    let (delay, window) = (120.0, 60.0);
    let mut p = protocol(delay, 0.0);
    p.setup.schedule.stall_window = window;
    p.setup.schedule.stall_tolerance = 1e3;
    let mut log = RecordLog::default();
    p.run(&mut log, &AtomicBool::new(false)).unwrap();
    let last = log.0.last().unwrap().time_s;
    println!("{} at {last} s", p.summary.stop_reason);
    assert!(
        p.summary.stop_reason.contains("stall"),
        "{}",
        p.summary.stop_reason
    );
    assert!(
        last >= TC + delay + window - 1e-9,
        "stalled at {last} s, before the purse string started at {} s",
        TC + delay
    );
}

/// The drive scales as (A_ab/A)^(β/2) with the wound's area at the step's start, and
/// exactly as the paper's law at β = 0; a run with β > 0 moves A(t) only after t_c.
#[test]
fn the_shrink_exponent_scales_the_drive_by_the_wound_radius() {
    let beta = 1.5;
    let mut p = shrinking(0.0, 0.0, beta);
    let mut log = RecordLog::default();
    p.run(&mut log, &AtomicBool::new(false)).unwrap();
    assert!(p.summary.completed, "{}", p.summary.stop_reason);
    let (a, a_ab) = (p.tissue.wound_area(), p.summary.wound_area_at_ablation);
    assert!((a / a_ab - 1.0).abs() > 0.05, "A/A_ab {}", a / a_ab);
    let ps = &p.tissue.params.purse_string;
    let eps_v = p.tissue.params.material.eps_v;
    let want = eps_v + (ps.eps_w - eps_v) * (a_ab / a).powf(0.5 * beta);
    let got = p.purse_contractility(400.0).unwrap();
    assert!((got - want).abs() < 1e-12, "{got} against {want}");
    assert_eq!(p.purse_contractility(TC), None);
    for bad in [5.0, -4.5, f64::NAN] {
        let mut q = ps.clone();
        q.shrink_exponent = bad;
        let e = q.validate().unwrap_err().to_string();
        assert!(e.contains("purse_string.shrink_exponent"), "{e}");
    }
    // β = 0: the paper's law at any area.
    let mut off = ps.clone();
    off.shrink_exponent = 0.0;
    for area in [0.3, 1.0, 2.7] {
        assert_eq!(
            off.contractility_at_area(eps_v, 42.0, area, 1.0),
            off.contractility(eps_v, 42.0)
        );
    }
    // The same run as the paper's up to t_c, another after it.
    let shrink: Vec<(f64, f64)> = log
        .0
        .iter()
        .filter(|r| r.phase != Phase::Precondition.name())
        .map(|r| (r.time_s, r.wound_area_rel))
        .collect();
    let paper = rows(0.0);
    let upto = |r: &[(f64, f64)]| r.iter().copied().filter(|&(t, _)| t <= TC + 1e-9).count();
    assert_eq!(upto(&shrink), upto(&paper));
    let n = upto(&paper);
    assert_eq!(shrink[..n], paper[..n]);
    let end = |r: &[(f64, f64)]| r.last().unwrap().1;
    println!(
        "A(t_end)/A_ab: β {beta} {}, paper {}",
        end(&shrink),
        end(&paper)
    );
    assert!((end(&shrink) - end(&paper)).abs() > 1e-3);
}

/// The drive is read explicitly (the area at the step's start), so its lag is O(Δt):
/// A(t_end) at closure steps of 20, 10 and 5 s converges, each halving of the step
/// changing it by about half as much as the one before.
#[test]
fn the_shrink_exponents_explicit_drive_converges_with_the_step() {
    let end = |dt: f64| {
        let mut p = shrinking(0.0, 0.0, 2.0);
        p.setup.schedule.closure_dt = dt;
        let mut log = RecordLog::default();
        p.run(&mut log, &AtomicBool::new(false)).unwrap();
        assert!(p.summary.completed, "{}", p.summary.stop_reason);
        log.0.last().unwrap().wound_area_rel
    };
    let a: Vec<f64> = [20.0, 10.0, 5.0].into_iter().map(end).collect();
    let (d1, d2) = (a[0] - a[1], a[1] - a[2]);
    println!(
        "A(t_end) {a:?}: differences {d1:e} {d2:e}, ratio {}",
        d2 / d1
    );
    assert!(
        d1.abs() > 0.0 && (d2 / d1) > 0.3 && (d2 / d1) < 0.7,
        "not first-order convergence: {a:?}"
    );
}

/// (time, A/A(t_ab)) of every row after ablation of a run with shrink exponent `beta`
/// measured against `reference`, and the protocol at its end.
fn shrinking_rows(beta: f64, reference: ShrinkReference) -> (Vec<(f64, f64)>, Protocol) {
    let mut p = shrinking(0.0, 0.0, beta);
    p.tissue.params.purse_string.shrink_reference = reference;
    let mut log = RecordLog::default();
    p.run(&mut log, &AtomicBool::new(false)).unwrap();
    assert!(p.summary.completed, "{}", p.summary.stop_reason);
    let rows = log
        .0
        .iter()
        .filter(|r| r.phase != Phase::Precondition.name())
        .map(|r| (r.time_s, r.wound_area_rel))
        .collect();
    (rows, p)
}

/// With `shrink_reference = "onset"` the drive is measured against the wound's area at
/// the onset: the first closure step pulls with the paper's ε_w exactly (its row is the
/// paper's to the bit, where the A(t_ab) reference already scales it), the drive at the
/// end is the law's with the recorded onset area to 1e-12, and that area is the row's
/// at t_c. A run with the reference but β = 0 records nothing and is the paper's.
#[test]
fn the_onset_reference_starts_the_drive_at_eps_w_and_scales_it_from_the_onset_area() {
    let beta = 1.5;
    let (onset, p) = shrinking_rows(beta, ShrinkReference::Onset);
    let (ablation, _) = shrinking_rows(beta, ShrinkReference::Ablation);
    let paper = rows(0.0);
    let first_closure = paper.iter().position(|&(t, _)| t > TC + 1e-9).unwrap();
    assert_eq!(onset[..=first_closure], paper[..=first_closure]);
    assert_ne!(ablation[first_closure], paper[first_closure]);
    assert_ne!(onset.last(), paper.last());
    assert_ne!(onset.last(), ablation.last());
    let a_on = p
        .summary
        .wound_area_at_onset
        .expect("recorded at the onset");
    let a_ab = p.summary.wound_area_at_ablation;
    let at_tc = paper[first_closure - 1];
    assert!((at_tc.0 - TC).abs() < 1e-9);
    assert!(
        (a_on / a_ab - at_tc.1).abs() < 1e-12,
        "{a_on} against {at_tc:?}"
    );
    let ps = &p.tissue.params.purse_string;
    let eps_v = p.tissue.params.material.eps_v;
    let a = p.tissue.wound_area();
    let want = eps_v + (ps.eps_w - eps_v) * (a_on / a).powf(0.5 * beta);
    let got = p.purse_contractility(400.0).unwrap();
    assert!((got - want).abs() < 1e-12, "{got} against {want}");
    println!(
        "A(t_end)/A_ab: onset reference {}, ablation reference {}, paper {}",
        onset.last().unwrap().1,
        ablation.last().unwrap().1,
        paper.last().unwrap().1
    );
    let (off, q) = shrinking_rows(0.0, ShrinkReference::Onset);
    assert_eq!(off, paper);
    assert_eq!(q.summary.wound_area_at_onset, None);
}
