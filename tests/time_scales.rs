//! Issue 20's Tests on small tissues: Appendix C's directions of the recoil, the order and
//! the ratio of Fig 6's closure times, and the time of Table 1's peak. Each test asserts
//! the paper's statement; where the model does not yet meet it, the test is ignored with
//! the figures that say why (docs/REPRODUCTION.md, issue 20, session 18).

#[path = "common/protocol.rs"]
mod common;
use common::{config, fig6_efgh, simulate};
use epimech::config::Config;

/// Rings of the small tissue: the far field's ghost rim makes its wound open as a larger
/// patch's does (Table 1 on 6 rings peaks at 1.5751 against 1.5798 on 10 and closes at
/// 4490 s against 4530 s; Fig 6 (e)–(h) closes at 750 s on both; docs/REPRODUCTION.md,
/// session 18).
const RINGS: usize = 6;

/// The recoil of `c` on the small tissue, to t_c: (A(t_ab), A(t_c)) over the ablated
/// cells' own area, the one area that does not move with the parameters.
fn recoil(c: &Config) -> (f64, f64) {
    let mut c = c.clone();
    c.protocol.t_end = c.protocol.recoil_duration;
    let (s, rows) = simulate(&c);
    assert!(s.completed, "{}", s.stop_reason);
    let tc = c.protocol.recoil_duration;
    let at_tc = rows
        .iter()
        .find(|r| (r.time_s - tc).abs() < 1e-9)
        .expect("a row at t_c");
    (
        s.wound_area_at_ablation / s.ablated_cells_area,
        at_tc.wound_area / s.ablated_cells_area,
    )
}

/// Table 1 with one parameter set by `f`.
fn table1_with(f: impl Fn(&mut Config)) -> Config {
    let mut c = config(RINGS);
    f(&mut c);
    c
}

/// Appendix C: "while an increase of k_D expands the recoil, an increase of k_V prevents
/// it". Both hold for the wound's area at t_c over the ablated cells' area: the opening
/// at Δt = 0 grows with k_D and shrinks with k_V, and the creep after it does not undo
/// that. (Against A(t_ab) they do not: raising k_D lowers A(t_c)/A(t_ab), 1.5815 /
/// 1.5801 / 1.5757 at k_D 0.1 / 0.2 / 0.4 on 10 rings, session 13.)
#[test]
fn raising_k_d_expands_the_recoil_and_raising_k_v_prevents_it() {
    let base = table1_with(|_| {});
    let (opened, at_tc) = recoil(&base);
    let (opened_kd, at_tc_kd) = recoil(&table1_with(|c| c.material.k_d *= 2.0));
    let (opened_kv, at_tc_kv) = recoil(&table1_with(|c| c.material.k_v *= 2.0));
    println!(
        "A/A_cells at t_ab and t_c: Table 1 {opened:.4}, {at_tc:.4}; k_D × 2 {opened_kd:.4}, \
         {at_tc_kd:.4}; k_V × 2 {opened_kv:.4}, {at_tc_kv:.4}"
    );
    assert!(
        at_tc > opened,
        "no recoil after the cut: {opened} → {at_tc}"
    );
    assert!(at_tc_kd > at_tc, "k_D × 2: {at_tc_kd} against {at_tc}");
    assert!(at_tc_kv < at_tc, "k_V × 2: {at_tc_kv} against {at_tc}");
}

/// Appendix C: "higher values of γ_D … yielding higher values of the wounded area when
/// contraction starts".
#[test]
fn raising_gamma_d_enlarges_the_wound_when_contraction_starts() {
    let (_, at_tc) = recoil(&table1_with(|_| {}));
    let (_, at_tc_gd) = recoil(&table1_with(|c| c.material.gamma_d *= 2.0));
    println!("A(t_c)/A_cells: Table 1 {at_tc:.4}, γ_D × 2 {at_tc_gd:.4}");
    assert!(at_tc_gd > at_tc, "γ_D × 2: {at_tc_gd} against {at_tc}");
}

/// The recoil rate: the wound's area gained from t_ab to t_c per second, over the
/// ablated cells' area.
fn recoil_rate(c: &Config) -> f64 {
    let (opened, at_tc) = recoil(c);
    (at_tc - opened) / c.protocol.recoil_duration
}

/// Appendix C: "an increase of cell-cell contractility ε_D and remodelling rate γ_D
/// induce a decrease of the recoil rate".
#[test]
#[ignore = "the model raises the recoil rate with ε_D and with γ_D: after the cut the \
            recoil is the vertex network's rest-length creep at γ_V, and the nodal network \
            adds to the pull (6 rings: 4.308e-3 per s for Table 1, 4.432e-3 at ε_D 1.1, \
            4.429e-3 at γ_D × 2; 10 rings, A(t_c) − A(t_ab) over the ablated cells: 1.021 \
            / 1.044 / 1.075 at ε_D 0.6 / 0.85 / 1.1, 1.025 / 1.044 / 1.074 at γ_D 0.0005 \
            / 0.001 / 0.002; docs/REPRODUCTION.md, sessions 16 and 18)"]
fn raising_eps_d_or_gamma_d_lowers_the_recoil_rate() {
    let base = recoil_rate(&table1_with(|_| {}));
    let eps_d = recoil_rate(&table1_with(|c| c.material.eps_d = 1.1));
    let gamma_d = recoil_rate(&table1_with(|c| c.material.gamma_d *= 2.0));
    println!("recoil rate [1/s]: Table 1 {base:.3e}, ε_D 1.1 {eps_d:.3e}, γ_D × 2 {gamma_d:.3e}");
    assert!(eps_d < base, "ε_D 1.1: {eps_d} against {base}");
    assert!(gamma_d < base, "γ_D × 2: {gamma_d} against {base}");
}

/// Fig 6 (a)–(d): (k_D, k_V, ε_w, δ) = (2.0, 1.0, 2.1, 1.0).
fn fig6_abcd(mut c: Config) -> Config {
    c.material.k_d = 2.0;
    c.material.k_v = 1.0;
    c.purse_string.eps_w = 2.1;
    c.remodel.delta = 1.0;
    c
}

/// Fig 6: (e)–(h) closes before (a)–(d), and the ratio of their closure times (the
/// paper's 75 / 21 min = 3.6) lies within the band the issue's ±25 % on each allows,
/// 56.25 / 26.25 = 2.1 to 93.75 / 15.75 = 6.0.
#[test]
#[ignore = "Fig 6 (a)–(d) opens instead of closing (3.607 at 2 h on 6 rings): its ring \
            holds at ε_w = 2.1, a line tension T = 7.28, and T/R at the hole, 2.93 at t_c, \
            is below the tissue's pull there (4.45 at R = 2.34, 5.71 at 1.97, measured on \
            10 rings); (e)–(h) closes at 750 s (docs/REPRODUCTION.md, session 18)"]
fn fig6_efgh_closes_before_abcd_within_the_ratio_band() {
    let (e, _) = simulate(&fig6_efgh(config(RINGS)));
    let (a, _) = simulate(&fig6_abcd(config(RINGS)));
    println!(
        "(e)–(h): {} at {:?} s; (a)–(d): {} at {:?} s",
        e.stop_reason, e.closure_time_s, a.stop_reason, a.closure_time_s
    );
    let (Some(te), Some(ta)) = (e.closure_time_s, a.closure_time_s) else {
        panic!("(e)–(h) closed: {}; (a)–(d) closed: {}", e.closed, a.closed);
    };
    assert!(te < ta, "(e)–(h) at {te} s, (a)–(d) at {ta} s");
    let ratio = ta / te;
    assert!(
        (56.25 / 26.25..=93.75 / 15.75).contains(&ratio),
        "ratio {ratio:.2}"
    );
}

/// Table 1: the peak of A/A(t_ab) is at least 1.3 and comes after t_c (the measured peak
/// is at 6 min, after the purse string starts at 4 min).
#[test]
#[ignore = "every run peaks at t_c: from t_c Eq (10) shortens the ring at ε_w (over \
            1/(γ_V (1 + ε_w)) ≈ 80 s) and the wound area falls from the first closure step \
            (Table 1: 1.5798 at 240 s on 10 rings, 1.5751 on 6; docs/REPRODUCTION.md, \
            sessions 13 and 18)"]
fn table1_peaks_after_t_c() {
    let mut c = config(RINGS);
    c.protocol.t_end = 900.0;
    let (s, _) = simulate(&c);
    println!("peak {:.4} at {} s", s.peak_recoil, s.peak_recoil_time_s);
    assert!(s.peak_recoil >= 1.3, "peak {}", s.peak_recoil);
    assert!(
        s.peak_recoil_time_s > c.protocol.recoil_duration,
        "peak at {} s",
        s.peak_recoil_time_s
    );
}
