//! The wound-edge cells' cytoplasm at the cut (`wound.edge_cytoplasm`, docs/MODEL.md §7):
//! "stress_free" sets every nodal bar with an end in a wound-edge cell to L = l at the cut
//! and leaves every other bar as "homeostatic" (the default) does; Eq (10) then brings
//! those bars back towards ε_D. "relaxed_contractility" gives the bars from an edge cell
//! to a cell off the edge ε_c = 0 from the cut on, through every rebuild.

mod common;

use epimech_model::protocol::{EdgeCytoplasm, Protocol, ProtocolSetup, RecordLog};
use epimech_model::{Params, Tissue};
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

/// Each nodal bar's (cells, contractility ε_c, how many of its ends are wound-edge cells).
fn nodal_contractilities(t: &Tissue) -> Vec<((usize, usize), f64, usize)> {
    let edge = t.wound_loop().map(|l| l.nodes.clone()).unwrap_or_default();
    let b = &t.system;
    b.nodal_keys
        .iter()
        .zip(&b.nodal.elements)
        .map(|(&(i, j), bar)| {
            let ends = usize::from(edge.contains(&i)) + usize::from(edge.contains(&j));
            ((i, j), bar.material.maxwell().contractility, ends)
        })
        .collect()
}

/// Asserts that the bars from a wound-edge cell to a cell off the edge have ε_c = 0 and
/// every other nodal bar ε_D (the chords between two edge cells among them); returns how
/// many are relaxed.
fn assert_outward_edge_bars_relaxed(t: &Tissue, when: &str) -> usize {
    let eps_d = Params::default().material.eps_d;
    let mut relaxed = 0;
    for (key, c, ends) in nodal_contractilities(t) {
        match ends {
            1 => {
                assert_eq!(c, 0.0, "{when}: {key:?} from the edge outward");
                relaxed += 1;
            }
            _ => assert_eq!(c, eps_d, "{when}: {key:?} ({ends} ends on the edge)"),
        }
    }
    relaxed
}

/// Mean elastic strain l/L − 1 of the nodal bars with exactly one end on the wound edge.
fn outward_edge_strain(p: &Protocol) -> f64 {
    let s: Vec<f64> = nodal_strains(p)
        .into_iter()
        .zip(nodal_contractilities(&p.tissue))
        .filter(|(_, c)| c.2 == 1)
        .map(|(s, _)| s.1)
        .collect();
    s.iter().sum::<f64>() / s.len() as f64
}

#[test]
fn relaxed_contractility_sets_the_outward_edge_bars_for_the_whole_run() {
    let home = ablated(EdgeCytoplasm::Homeostatic, 900.0);
    let mut p = ablated(EdgeCytoplasm::RelaxedContractility, 900.0);
    // At the cut the key changes the law, not the state: the strains are the default's.
    assert_eq!(nodal_strains(&home), nodal_strains(&p));
    let n = assert_outward_edge_bars_relaxed(&p.tissue, "at the cut");
    // 12 wound-edge cells around a 7-cell wound, each with two or three outward bars.
    assert!(n >= 18, "{n} outward edge bars");
    p.elastic_response().unwrap();
    let mut t = 0.0;
    while t < 600.0 - 1e-9 {
        t = p.scheduled_step(t).unwrap().record.time_s;
        // Every step remodels and rebuilds; the edge of the moment stays relaxed.
        assert_outward_edge_bars_relaxed(&p.tissue, &format!("t = {t} s"));
    }
    // A checkpoint's tissue keeps it.
    let back = p.tissue.rebuilt_from_keyed_state().unwrap();
    assert_eq!(
        nodal_contractilities(&back),
        nodal_contractilities(&p.tissue)
    );
    // Eq (10) with ε_c = 0 relaxes the outward bars' strain (ε_D = 0.85 at the cut) on a
    // time scale 1/(γ_D (1 + ε)) of 540–1000 s: well down, and still stretched, at 600 s.
    let e = outward_edge_strain(&p);
    let eps_d = Params::default().material.eps_d;
    assert!(e > 0.05 && e < 0.7 * eps_d, "mean outward strain {e}");
    println!("relaxed: {n} outward bars at the cut, mean strain {e:.4} at 600 s");
}

#[test]
fn a_contractility_the_law_refuses_is_named_and_changes_nothing() {
    let mut p = ablated(EdgeCytoplasm::Homeostatic, 600.0);
    let before = nodal_contractilities(&p.tissue);
    for bad in [-1.0, -2.5, f64::NAN, f64::INFINITY] {
        let msg = p
            .tissue
            .set_edge_nodal_contractility(Some(bad))
            .expect_err("refused")
            .to_string();
        assert!(
            msg.contains("contractility") && msg.contains(&format!("{bad}")),
            "`{msg}` names the parameter and {bad}"
        );
        assert_eq!(p.tissue.edge_nodal_contractility, None);
        assert_eq!(nodal_contractilities(&p.tissue), before, "{bad}: unchanged");
    }
    p.tissue.set_edge_nodal_contractility(Some(0.0)).unwrap();
    assert_outward_edge_bars_relaxed(&p.tissue, "set");
    // None gives them ε_D back, exactly.
    p.tissue.set_edge_nodal_contractility(None).unwrap();
    assert_eq!(nodal_contractilities(&p.tissue), before);
}
