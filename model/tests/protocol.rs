//! The model's protocol without the application: a tissue built from the model's own parts,
//! run whole by `Protocol::run` and driven piece by piece as a host such as the Python
//! `Session` drives it, must give the same A(t) to the bit.

use epimech_model::mesh::{hex_disc, Triangulation};
use epimech_model::protocol::{Collect, Phase, Protocol, ProtocolSetup};
use epimech_model::{Params, Tissue};
use std::sync::atomic::AtomicBool;

/// A small jittered disc (the jitter gives the remeshing something to do) and a protocol
/// cut short, with a purse-string ramp and relaxation and a shrinking target area, so
/// that every piece of the schedule is exercised.
fn setup() -> (Tissue, ProtocolSetup) {
    let mut params = Params::default();
    params.purse_string.ramp_time = 90.0;
    params.purse_string.relax_rate = 2e-3;
    let centres = hex_disc(4, 1.0, 0.15, 7).unwrap();
    let mut tri = Triangulation::delaunay(&centres).unwrap();
    tri.trim_hull(&centres, 4.0).unwrap();
    let tissue = Tissue::new(params, centres, tri).unwrap();
    let mut s = ProtocolSetup::default();
    s.schedule.recoil_duration = 60.0;
    s.schedule.t_end = 300.0;
    s.effects.area_rate = -1e-4;
    (tissue, s)
}

#[test]
fn driving_the_pieces_is_the_whole_run() {
    let (tissue, setup) = setup();
    let mut whole = Protocol::new(setup, tissue);
    let mut rows = Collect::default();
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
    p.precondition(&mut Collect::default(), &cancel, &mut t)
        .unwrap();
    let [x, y] = p.setup.wound.centre;
    let centre = epimech_model::elements::Vector2::new(x, y);
    p.ablate(centre, p.setup.wound.radius).unwrap();
    p.elastic_response().unwrap();
    let a_ab = p.summary.wound_area_at_ablation;
    let mut rows = vec![(0.0, p.tissue.wound_area() / a_ab, p.tissue.n_remodel)];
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
