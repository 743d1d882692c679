//! The purse-string delay (`purse_string.delay`, docs/MODEL.md §2f, our extension): the
//! wound edge stays a plain junction (ε_V) until t_c + delay, the schedule lands a step
//! on that onset, and A(t) moves with the delay continuously, not by whole steps.

use epimech_model::mesh::{hex_disc, Triangulation};
use epimech_model::protocol::{Phase, Protocol, ProtocolSetup, RecordLog};
use epimech_model::{Params, Tissue};
use std::sync::atomic::AtomicBool;

const TC: f64 = 60.0;

/// A 5-ring regular disc under the far field, Table 1, recoil 60 s, closure at the
/// default 10-s step to 300 s (no topology change yet), with the given delay.
fn protocol(delay: f64, ramp_time: f64) -> Protocol {
    let mut params = Params::default();
    params.purse_string.delay = delay;
    params.purse_string.ramp_time = ramp_time;
    let centres = hex_disc(5, 1.0, 0.0, 1).unwrap();
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let tissue = Tissue::new(params, centres, tri).unwrap();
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
