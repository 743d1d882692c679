//! The `wound.edge_cytoplasm` key (docs/MODEL.md §7): a value that is no reading is
//! refused naming the key and the value, and the default is the homeostatic edge. Under
//! "relaxed_contractility" the tissue's tangent, with bars of two contractilities, matches
//! its finite differences.

use epimech::config::Config;
use epimech::model::protocol::{EdgeCytoplasm, Protocol, RecordLog};
use epimech::protocol::{build_tissue, setup};
use std::sync::atomic::AtomicBool;

#[path = "common/tissue_check.rs"]
mod tissue_check;
use tissue_check::fd_check_off_equilibrium;

#[test]
fn an_edge_cytoplasm_that_is_not_a_reading_is_refused() {
    for bad in ["relaxed", "free", ""] {
        let msg = Config::default()
            .with_values(&[("wound.edge_cytoplasm".into(), bad.into())])
            .expect_err("must be refused")
            .to_string();
        assert!(
            msg.contains("wound.edge_cytoplasm") && msg.contains(&format!("`{bad}`")),
            "`{msg}` should name the key and {bad:?}"
        );
        assert!(
            msg.contains("stress_free") && msg.contains("relaxed_contractility"),
            "the choices are listed: {msg}"
        );
    }
    assert_eq!(
        Config::default().wound.edge_cytoplasm,
        EdgeCytoplasm::Homeostatic
    );
    let c = Config::default()
        .with_values(&[("wound.edge_cytoplasm".into(), "stress_free".into())])
        .unwrap();
    assert_eq!(c.wound.edge_cytoplasm, EdgeCytoplasm::StressFree);
}

#[test]
fn relaxed_contractility_is_read() {
    let c = Config::default()
        .with_values(&[(
            "wound.edge_cytoplasm".into(),
            "relaxed_contractility".into(),
        )])
        .unwrap();
    assert_eq!(c.wound.edge_cytoplasm, EdgeCytoplasm::RelaxedContractility);
}

#[test]
fn the_tangent_with_relaxed_outward_edge_bars_matches_finite_differences() {
    // Fig 6 (e)-(h) on 5 rings, recoil 60 s: at 300 s the purse string acts, the relaxed
    // bars are between ε_D and 0, and the tissue has remodelled.
    let mut c = Config::default();
    c.tissue.rings = 5;
    c.material.k_d = 0.2;
    c.material.k_v = 2.0;
    c.purse_string.eps_w = 3.0;
    c.remodel.delta = 0.2;
    c.protocol.recoil_duration = 60.0;
    c.wound.edge_cytoplasm = EdgeCytoplasm::RelaxedContractility;
    let mut p = Protocol::new(setup(&c), build_tissue(&c).unwrap());
    let mut t = 0.0;
    p.precondition(&mut RecordLog::default(), &AtomicBool::new(false), &mut t)
        .unwrap();
    p.ablate(c.wound.centre.into(), c.wound.radius).unwrap();
    p.elastic_response().unwrap();
    let mut t = 0.0;
    while t < 300.0 - 1e-9 {
        t = p.scheduled_step(t).unwrap().record.time_s;
    }
    let b = &p.tissue.system;
    let laws: Vec<f64> = b
        .nodal
        .elements
        .iter()
        .map(|bar| bar.material.maxwell().contractility)
        .collect();
    let relaxed = laws.iter().filter(|&&e| e == 0.0).count();
    assert!(
        relaxed >= 12 && relaxed < laws.len() / 2,
        "{relaxed} relaxed bars"
    );
    for dt in [0.0, 10.0] {
        let report = fd_check_off_equilibrium(&mut p.tissue, dt);
        println!("FD check at dt = {dt} s, {relaxed} relaxed bars: {report}");
        assert!(report.tangent_error <= 1e-6, "{report}");
        assert!(report.gradient_error <= 1e-4, "{report}");
    }
}
