//! The step force (docs/MODEL.md §2c): under the paper's reading (each bar's tension at the
//! end-of-step rest length) the wound's course converges under Δt; under the session-3
//! reading (the derivative of W(l, L_{n+1}(l))) the same halving moves it several times
//! more. Prints what it measured (`--nocapture`).

#[path = "common/protocol.rs"]
mod common;

use common::{config, simulate, worst_difference};
use epimech::model::StepForce;
use epimech::output::StepRecord;

/// A/A(t_ab) of Table 1 on 7 rings, 1200 s after ablation, at closure Δt `dt`.
fn course(force: StepForce, dt: f64) -> Vec<StepRecord> {
    let mut c = config(7);
    c.material.step_force = force;
    c.protocol.closure_dt = dt;
    c.protocol.t_end = 1200.0;
    c.protocol.stall_window = 0.0;
    let (s, rows) = simulate(&c);
    assert!(s.completed, "{}", s.stop_reason);
    rows
}

#[test]
fn the_step_tension_converges_under_dt_where_the_updated_energy_does_not() {
    let mut worst = Vec::new();
    for force in [StepForce::Tension, StepForce::UpdatedEnergy] {
        let (coarse, fine) = (course(force, 10.0), course(force, 5.0));
        let d = worst_difference(&coarse, &fine);
        println!(
            "{force:?}: A(1200 s)/A(t_ab) = {:.4} at Δt 10 s, {:.4} at 5 s; worst |ΔA| {d:.4}",
            coarse.last().unwrap().wound_area_rel,
            fine.last().unwrap().wound_area_rel
        );
        worst.push(d);
    }
    assert!(worst[0] <= 0.01, "step tension, Δt 10 vs 5 s: {}", worst[0]);
    assert!(worst[1] > 3.0 * worst[0], "{worst:?}");
}
