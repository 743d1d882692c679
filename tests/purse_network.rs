//! `purse_string.network` (issue 20, docs/MODEL.md §2e): which bars of the wound front
//! take the purse string's contractility after t_c.

use epimech::config::Config;
use epimech::elements::Vector2;
use epimech::linsolve::LinearSolver;
use epimech::model::{PurseNetwork, Tissue};
use epimech::protocol::{build_tissue, newton_options};
use epimech::stepping::StepOptions;
use std::collections::BTreeSet;

#[path = "common/tissue_check.rs"]
mod tissue_check;
use tissue_check::fd_check_off_equilibrium;

const RINGS: usize = 5;

/// A tissue of `RINGS` rings with the given purse network and (k_D, k_V), preconditioned,
/// ablated and recoiled for 60 s, with the purse string not yet on.
fn recoiled(network: PurseNetwork, k_d: f64, k_v: f64) -> (Tissue, StepOptions, LinearSolver) {
    let mut c = Config::default();
    c.tissue.rings = RINGS;
    c.purse_string.network = network;
    c.material.k_d = k_d;
    c.material.k_v = k_v;
    let mut t = build_tissue(&c).unwrap();
    let opts = StepOptions::new(newton_options(&c), 5);
    let mut linear = LinearSolver::new();
    let mut time = 0.0;
    let mut step = |t: &mut Tissue, dt: f64, time: &mut f64| {
        t.step(*time, dt, &opts, &mut linear)
            .unwrap_or_else(|e| panic!("step at t = {time}: {e}"));
        *time += dt;
    };
    for _ in 0..5 {
        step(&mut t, 100.0, &mut time);
    }
    t.ablate(Vector2::new(0.0, 0.0), 1.5).unwrap();
    step(&mut t, 0.0, &mut time);
    for _ in 0..12 {
        step(&mut t, 5.0, &mut time);
    }
    (t, opts, linear)
}

/// Consecutive cells of the wound's edge, each pair as (smaller, larger).
fn wound_front(t: &Tissue) -> BTreeSet<(usize, usize)> {
    t.wound_loop().expect("an open wound").edges().collect()
}

/// The nodal bars' contractilities, those on the wound front and the others.
fn nodal_contractilities(t: &Tissue) -> (Vec<f64>, Vec<f64>) {
    let front = wound_front(t);
    let b = &t.system;
    let (mut on, mut off) = (Vec::new(), Vec::new());
    for (bar, key) in b.nodal.elements.iter().zip(&b.nodal_keys) {
        let c = bar.material.maxwell().contractility;
        if front.contains(key) {
            on.push(c)
        } else {
            off.push(c)
        }
    }
    (on, off)
}

#[test]
fn the_cytoplasm_front_takes_eps_w_only_with_the_purse_string_and_only_on_the_front() {
    let (mut t, opts, mut linear) = recoiled(PurseNetwork::JunctionsAndCytoplasm, 0.2, 2.0);
    let (eps_d, eps_w) = (t.params.material.eps_d, t.params.purse_string.eps_w);
    let (on, off) = nodal_contractilities(&t);
    assert_eq!(
        on.len(),
        wound_front(&t).len(),
        "one nodal bar per front edge"
    );
    assert!(
        on.iter().chain(&off).all(|&c| c == eps_d),
        "before t_c every bar has ε_D"
    );

    t.set_purse_contractility(Some(eps_w));
    let (on, off) = nodal_contractilities(&t);
    assert!(on.iter().all(|&c| c == eps_w), "{on:?}");
    assert!(off.iter().all(|&c| c == eps_d));

    // A rebuild (a topology change rebuilds the groups) keeps the reading.
    let mut time = 300.0;
    for _ in 0..30 {
        t.step(time, 10.0, &opts, &mut linear).unwrap();
        time += 10.0;
        t.remodel().unwrap();
        if t.wound_loop().is_none() {
            break;
        }
        let (on, off) = nodal_contractilities(&t);
        assert!(on.iter().all(|&c| c == eps_w) && off.iter().all(|&c| c == eps_d));
    }

    let (mut junctions, _, _) = recoiled(PurseNetwork::Junctions, 0.2, 2.0);
    junctions.set_purse_contractility(Some(eps_w));
    let (on, off) = nodal_contractilities(&junctions);
    assert!(on.iter().chain(&off).all(|&c| c == eps_d), "junctions only");
}

/// The cytoplasm's edge pulls with the junctions' ring: over the same closure steps the
/// wound shrinks more, and the tangent stays exact with the front's nodal bars
/// contracting. On Fig 6 (a)–(d)'s stiff cytoplasm (k_D, k_V) = (2, 1), where the
/// difference is large (docs/MODEL.md §2e).
#[test]
fn a_cytoplasm_purse_string_adds_to_the_rings_pull_with_an_exact_tangent() {
    let mut shrunk = Vec::new();
    for network in [PurseNetwork::Junctions, PurseNetwork::JunctionsAndCytoplasm] {
        let (mut t, opts, mut linear) = recoiled(network, 2.0, 1.0);
        let before = t.wound_area();
        t.set_purse_contractility(Some(t.params.purse_string.eps_w));
        let mut time = 300.0;
        for _ in 0..6 {
            t.step(time, 10.0, &opts, &mut linear).unwrap();
            time += 10.0;
        }
        shrunk.push(1.0 - t.wound_area() / before);
        if network == PurseNetwork::JunctionsAndCytoplasm {
            let report = fd_check_off_equilibrium(&mut t, 10.0);
            println!("FD check with the cytoplasm front contracting: {report}");
            assert!(report.tangent_error <= 1e-6, "{report}");
            assert!(report.gradient_error <= 1e-4, "{report}");
        }
    }
    println!(
        "wound area lost in 60 s of closure: junctions {:.4}, and cytoplasm {:.4}",
        shrunk[0], shrunk[1]
    );
    assert!(shrunk[0] > 0.0, "the junctions' ring closes");
    assert!(shrunk[1] > shrunk[0] * 1.1, "{shrunk:?}");
}
