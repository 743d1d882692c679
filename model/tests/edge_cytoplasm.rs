//! The wound-edge cells' cytoplasm at the cut (`wound.edge_cytoplasm`, docs/MODEL.md §7):
//! "stress_free" sets every nodal bar with an end in a wound-edge cell to L = l at the cut
//! and leaves every other bar as "homeostatic" (the default) does; Eq (10) then brings
//! those bars back towards ε_D.

mod common;

use epimech_model::protocol::{EdgeCytoplasm, Protocol, ProtocolSetup, RecordLog};
use epimech_model::Params;
use std::sync::atomic::AtomicBool;

/// A preconditioned 5-ring disc under the far field (Table 1, recoil 60 s, closure to
/// `t_end`), ablated with the wound's default circle.
fn ablated(edge: EdgeCytoplasm, t_end: f64) -> Protocol {
    let tissue = common::disc(5, Params::default());
    let mut s = ProtocolSetup::default();
    s.schedule.recoil_duration = 60.0;
    s.schedule.t_end = t_end;
    s.wound.edge_cytoplasm = edge;
    let mut p = Protocol::new(s, tissue);
    let mut t = 0.0;
    p.precondition(&mut RecordLog::default(), &AtomicBool::new(false), &mut t)
        .unwrap();
    let w = p.setup.wound.clone();
    p.ablate(w.centre.into(), w.radius).unwrap();
    p
}

/// Each nodal bar's (cells, elastic strain l/L − 1, touches a wound-edge cell).
fn nodal_strains(p: &Protocol) -> Vec<((usize, usize), f64, bool)> {
    let t = &p.tissue;
    let edge = &t.wound_loop().expect("a wound").nodes;
    let b = &t.system;
    b.nodal_keys
        .iter()
        .enumerate()
        .map(|(k, &(i, j))| {
            let bar = &b.nodal.elements[k];
            let l = bar.length_at(&b.nodal.points(k, &b.x));
            let on_edge = edge.contains(&i) || edge.contains(&j);
            ((i, j), l / bar.state.rest_length - 1.0, on_edge)
        })
        .collect()
}

#[test]
fn stress_free_relaxes_exactly_the_wound_edge_cells_nodal_bars() {
    let eps_d = Params::default().material.eps_d;
    let home = nodal_strains(&ablated(EdgeCytoplasm::Homeostatic, 600.0));
    let free = nodal_strains(&ablated(EdgeCytoplasm::StressFree, 600.0));
    assert_eq!(home.len(), free.len());
    let mut n_edge = 0;
    for (h, f) in home.iter().zip(&free) {
        assert_eq!(h.0, f.0, "the same bars");
        if f.2 {
            n_edge += 1;
            assert!(f.1.abs() < 1e-12, "{:?}: strain {} at the cut", f.0, f.1);
            // Under the default they are still near their homeostatic strain: the key
            // changes them.
            assert!((h.1 - eps_d).abs() < 0.1 * eps_d, "{:?}: {}", h.0, h.1);
        } else {
            assert_eq!(h.1, f.1, "{:?}: a bar off the edge is not touched", f.0);
        }
    }
    // 12 wound-edge cells around a 7-cell wound, each with ~6 nodal bars.
    assert!(n_edge >= 24, "{n_edge} wound-edge nodal bars");
}

#[test]
fn stress_free_edge_bars_regain_contractile_strain_and_change_the_opening() {
    let run = |edge| {
        let mut p = ablated(edge, 600.0);
        p.elastic_response().unwrap();
        let opened = p.summary.wound_area_at_ablation;
        let mut t = 0.0;
        while t < 300.0 - 1e-9 {
            t = p.scheduled_step(t).unwrap().record.time_s;
        }
        let strains = nodal_strains(&p);
        let edge: Vec<f64> = strains.iter().filter(|s| s.2).map(|s| s.1).collect();
        (opened, edge.iter().sum::<f64>() / edge.len() as f64)
    };
    let (a_home, _) = run(EdgeCytoplasm::Homeostatic);
    let (a_free, e_free) = run(EdgeCytoplasm::StressFree);
    // Without the edge cells' pull, the Δt = 0 opening differs from the default's.
    assert!(
        (a_free - a_home).abs() > 1e-3 * a_home,
        "A(t_ab) {a_free} against {a_home}"
    );
    // Eq (10) drives the relaxed bars back towards ε_D: after 300 s they are
    // contractile again (strain > 0), not yet at ε_D (1/γ_D = 1000 s).
    let eps_d = Params::default().material.eps_d;
    assert!(e_free > 0.05 && e_free < eps_d, "mean edge strain {e_free}");
}
