//! The normalisation of the reported wound area (`protocol.normalisation`, docs/MODEL.md
//! §8): a reading of the measurement, not of the model. Every choice runs the same steps
//! (closure, the stall and the rim watch read A(t_ab)), and only the reported ratio
//! changes, by one constant factor per run.

use epimech_model::elements::Vector2;
mod common;

use epimech_model::protocol::{Normalisation, Phase, Protocol, ProtocolSetup, RecordLog};
use epimech_model::Params;
use std::sync::atomic::AtomicBool;

/// A 5-ring regular disc under the far field, Table 1, recoil 60 s, then closure to
/// 1200 s; the wound counts as closed below `closure_fraction` of A(t_ab).
fn run(normalisation: Normalisation, closure_fraction: f64) -> (Protocol, RecordLog) {
    let tissue = common::disc(5, Params::default());
    let mut s = ProtocolSetup::default();
    s.schedule.recoil_duration = 60.0;
    s.schedule.t_end = 1200.0;
    s.schedule.closure_fraction = closure_fraction;
    s.schedule.normalisation = normalisation;
    let mut p = Protocol::new(s, tissue);
    let mut log = RecordLog::default();
    p.run(&mut log, &AtomicBool::new(false)).unwrap();
    assert!(p.summary.completed, "{}", p.summary.stop_reason);
    (p, log)
}

const ALL: [Normalisation; 2] = [Normalisation::Opened, Normalisation::AblatedCells];

#[test]
fn every_normalisation_runs_the_same_steps_and_scales_the_ratio_by_one_constant() {
    // A closure fraction the wound passes within the run, so that a closure criterion
    // read against the reported ratio would end the runs at different times.
    let runs: Vec<_> = ALL.iter().map(|&n| run(n, 0.6)).collect();
    let (opened, opened_log) = &runs[0];
    let s0 = &opened.summary;
    assert!(
        s0.closed,
        "the test needs a closing run: {}",
        s0.stop_reason
    );
    assert_eq!(s0.wound_area_reference, s0.wound_area_at_ablation);
    for ((p, log), n) in runs.iter().zip(ALL) {
        let s = &p.summary;
        let want = match n {
            Normalisation::Opened => s.wound_area_at_ablation,
            Normalisation::AblatedCells => s.ablated_cells_area,
        };
        assert_eq!(s.wound_area_reference, want, "{n:?}");
        // The same run: the same rows of area, the same end, the same peak time.
        assert_eq!(log.0.len(), opened_log.0.len(), "{n:?}");
        assert_eq!(s.closure_time_s, s0.closure_time_s, "{n:?}");
        assert_eq!(s.stop_reason, s0.stop_reason, "{n:?}");
        assert_eq!(s.peak_recoil_time_s, s0.peak_recoil_time_s, "{n:?}");
        let factor = s.wound_area_at_ablation / s.wound_area_reference;
        for (r, r0) in log.0.iter().zip(&opened_log.0) {
            assert_eq!(r.wound_area, r0.wound_area, "{n:?} at {} s", r.time_s);
            if r.phase == Phase::Precondition.name() {
                continue;
            }
            let scaled = r0.wound_area_rel * factor;
            assert!(
                (r.wound_area_rel - scaled).abs() <= 1e-12 * scaled.max(1.0),
                "{n:?} at {} s: {} against {scaled}",
                r.time_s,
                r.wound_area_rel
            );
        }
        let peak = s0.peak_recoil * factor;
        assert!(
            (s.peak_recoil - peak).abs() < 1e-12,
            "{n:?}: peak {}",
            s.peak_recoil
        );
    }
}

#[test]
fn the_hole_as_cut_is_the_ablated_cells_area_and_the_opening_enlarges_it() {
    let (p, _) = run(Normalisation::AblatedCells, 0.05);
    let s = &p.summary;
    assert_eq!(s.ablated_cells, 7);
    assert_eq!(s.wound_area_reference, s.ablated_cells_area);
    // The same tissue, cut and not yet solved.
    let tissue = common::disc(5, Params::default());
    let mut q = Protocol::new(p.setup.clone(), tissue);
    q.precondition(&mut RecordLog::default(), &AtomicBool::new(false), &mut 0.0)
        .unwrap();
    let w = &q.setup.wound;
    q.ablate(Vector2::new(w.centre[0], w.centre[1]), w.radius)
        .unwrap();
    assert_eq!(q.summary.ablated_cells_area, s.ablated_cells_area);
    // The wound-edge cells keep their areas through the cut (Fig 3 (b)) and no other
    // cell moves, so the hole as cut is the ablated cells' own area.
    let cut = q.tissue.wound_area();
    let rel = (cut - s.ablated_cells_area).abs() / s.ablated_cells_area;
    assert!(
        rel < 1e-9,
        "cut {cut} against ablated {}",
        s.ablated_cells_area
    );
    // The instantaneous response opens the hole well beyond it (Table 1: 10.86 / 6.06).
    let opened = s.wound_area_at_ablation / s.ablated_cells_area;
    assert!(
        (1.5..2.2).contains(&opened),
        "A(t_ab) / ablated cells = {opened}"
    );
}
