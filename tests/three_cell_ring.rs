//! A wound ring of three cells (`remodel.three_cell_ring`, docs/MODEL.md §5): Eq (3) cannot
//! shorten it, and filling its hole counts an open wound as closed.
//!
//! The case is Fig 6 (a)–(d) under Eq (7) per bar (REPRODUCTION.md, session 14): the wound
//! opens to 2.79 A(t_ab), Eq (3) takes its ring down to four cells around a hole of
//! 2.17 A(t_ab), and at 1100 s a fourth cell leaves it.

#[path = "common/protocol.rs"]
mod common;

use common::{config, simulate};
use epimech::config::Config;
use epimech::model::{BarEnergy, ThreeCellRing};

fn fig6_abcd_per_bar(ring: ThreeCellRing) -> Config {
    let mut c = config(10);
    c.material.k_d = 2.0;
    c.material.k_v = 1.0;
    c.purse_string.eps_w = 2.1;
    c.remodel.delta = 1.0;
    c.material.bar_energy = BarEnergy::PerBar;
    c.remodel.three_cell_ring = ring;
    c.protocol.t_end = 1110.0;
    c
}

#[test]
fn a_ring_of_three_cells_around_an_open_hole_is_not_a_closure() {
    let (filled, filled_rows) = simulate(&fig6_abcd_per_bar(ThreeCellRing::Filled));
    let (kept, kept_rows) = simulate(&fig6_abcd_per_bar(ThreeCellRing::Kept));
    let fraction = Config::default().protocol.closure_fraction;
    let before = |rows: &[epimech::output::StepRecord], t: f64| {
        rows.iter()
            .rev()
            .find(|r| r.time_s < t - 1e-9)
            .map(|r| r.wound_area_rel)
            .expect("a row before the event")
    };
    println!(
        "filled: {:?} at {:?} s, A before {:.3}; kept: {:?}, A at the end {:.3}",
        filled.closure_criterion,
        filled.closure_time_s,
        before(&filled_rows, filled.closure_time_s.unwrap_or(f64::INFINITY)),
        kept.closure_criterion,
        kept_rows.last().unwrap().wound_area_rel,
    );
    // Sessions 1–14: the three-cell fill ends the run as closed around a hole larger than
    // the ablated one.
    assert!(filled.closed, "the filled reading closes the run");
    let t = filled.closure_time_s.unwrap();
    assert!(filled
        .closure_criterion
        .as_deref()
        .is_some_and(|c| c.contains("three")));
    assert!(
        before(&filled_rows, t) > 1.0,
        "the hole was open when filled"
    );
    // Kept: the same run up to that step, then the ring stays open; whatever closes it
    // later, nothing counts as closed above the area criterion.
    let shared: Vec<_> = kept_rows.iter().filter(|r| r.time_s < t - 1e-9).collect();
    assert!(shared
        .iter()
        .zip(&filled_rows)
        .all(|(k, f)| k.wound_area_rel == f.wound_area_rel));
    let last = kept_rows.last().unwrap();
    assert!(
        last.wound_area_rel > fraction,
        "the kept ring is open at {}",
        last.time_s
    );
    assert!(!kept.closed && kept.closure_criterion.is_none());
}
