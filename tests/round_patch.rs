//! Issue 18 item 4 with the purse string on a round patch (`tissue.shape = "round"`,
//! docs/MODEL.md §2b, session 18). The far field's rim is a circle. On the hexagonal disc
//! the patch's corners and flats add a six-fold error at the wound: the ring's two classes
//! of cells drift apart in l/P, one down and one up, by an amount that falls as about
//! R^-4 to R^-6 with the patch's size. On 10 rings it moves the closing burst of six
//! Eq (3) intercalations two steps early, 0.043 A(t_ab) pointwise against 40 rings. On the
//! round patch of the same area the burst comes in the reference's step.

#[path = "common/protocol.rs"]
mod common;

use common::{config, simulate, worst_difference};
use epimech::config::TissueShape;
use epimech::output::StepRecord;

fn round_run(rings: usize) -> Vec<StepRecord> {
    let mut c = config(rings);
    c.tissue.shape = TissueShape::Round;
    let (s, rows) = simulate(&c);
    println!(
        "round, {rings} rings: {} cells' worth, {} at {:?} s",
        1 + 3 * rings * (rings + 1),
        s.stop_reason,
        s.closure_time_s
    );
    rows
}

/// Table 1 on round patches of 10 and 16 rings' area: the whole A(t), through the
/// closing burst, within 3 % of A(t_ab) at every time, and the same closure step.
/// (On the hexagonal disc 10 against 16 rings gives 0.039 at the burst.)
#[test]
fn with_the_purse_string_a_round_patch_closes_as_a_larger_one_does() {
    let small = round_run(10);
    let large = round_run(16);
    let pointwise = worst_difference(&small, &large);
    // The six symmetric cells leave in one step: a rise of six topology changes.
    let burst = |rows: &[StepRecord]| {
        rows.windows(2)
            .filter(|w| w[1].time_s > 1000.0 && w[1].n_remodel >= w[0].n_remodel + 6)
            .map(|w| w[1].time_s)
            .next()
    };
    println!(
        "with the purse string, round 10 vs 16 rings: {pointwise:.4} pointwise; \
         closing burst at {:?} / {:?} s",
        burst(&small),
        burst(&large)
    );
    assert!(burst(&large).is_some(), "no closing burst on 16 rings");
    assert_eq!(burst(&small), burst(&large));
    assert!(
        small.last().unwrap().wound_area_rel < 0.1,
        "the small patch must close"
    );
    assert!(pointwise <= 0.03, "round 10 vs 16 rings: {pointwise}");
}
