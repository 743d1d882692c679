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
    let cancel = AtomicBool::new(false);
    let mut whole = Protocol::new(setup.clone(), tissue.clone());
    let mut rows = Collect::default();
    whole.run(&mut rows, &cancel).unwrap();
    let want: Vec<(f64, f64)> = rows
        .0
        .iter()
        .filter(|r| r.phase != Phase::Precondition.name())
        .map(|r| (r.time_s, r.wound_area_rel))
        .collect();
    assert!(whole.summary.completed, "{}", whole.summary.stop_reason);
    assert!(
        want.len() > 10,
        "too few rows after ablation: {}",
        want.len()
    );

    let mut p = Protocol::new(setup, tissue);
    let mut t = 0.0;
    p.precondition(&mut Collect::default(), &cancel, &mut t)
        .unwrap();
    let [x, y] = p.setup.wound.centre;
    let centre = epimech_model::elements::Vector2::new(x, y);
    p.ablate(centre, p.setup.wound.radius).unwrap();
    p.elastic_response().unwrap();
    let mut got = vec![(
        0.0,
        p.tissue.wound_area() / p.summary.wound_area_at_ablation,
    )];
    let mut t = 0.0;
    while t < p.setup.schedule.t_end - 1e-9 {
        let step = p.scheduled_step(t).unwrap();
        t = step.record.time_s;
        got.push((t, step.record.wound_area_rel));
        if p.closed_by(&step).is_some() {
            break;
        }
    }
    assert_eq!(got, want);
    assert_eq!(p.tissue.n_remodel, whole.summary.n_remodel);
    assert!(whole.summary.n_remodel > 0, "no topology change to compare");
}
