//! Former numerical stops that now run, and protocol timing (issue 10). Each test
//! reproduces a configuration that stopped on the solver before this round.

#[path = "common/protocol.rs"]
mod common;
use common::{config, fig6_efgh, simulate};
use epimech::model::FarFieldRim;
use epimech::newton::Globalisation;

/// The purse string acts from t_c on: every row up to and including t = t_c is the same
/// with and without it, and the first row after t_c differs. (It used to act in the step
/// that ends at t_c, so the peak recoil was always reported one step early.)
#[test]
fn purse_string_starts_at_t_c() {
    let mut with = config(10);
    with.protocol.t_end = 300.0;
    let mut without = with.clone();
    without.purse_string.eps_w = without.material.eps_v;
    let (_, a) = simulate(&with);
    let (_, b) = simulate(&without);
    let tc = with.protocol.recoil_duration;
    let mut after = 0;
    assert!(!a.is_empty() && a.len() == b.len());
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra.time_s, rb.time_s);
        if ra.time_s <= tc + 1e-9 {
            assert_eq!(
                ra.wound_area_rel.to_bits(),
                rb.wound_area_rel.to_bits(),
                "t = {}",
                ra.time_s
            );
        } else {
            after += 1;
            if after == 1 {
                assert!(
                    (ra.wound_area_rel - rb.wound_area_rel).abs() > 1e-6,
                    "the purse string did not act in the first step after t_c"
                );
            }
        }
    }
    assert!(after >= 1);
}

/// Closure Δt 2.5 s on the default disc stopped at 456 s ("line search found no decrease
/// at iteration 20, ‖R‖ = 2.3e-3", after 5 cuts) with the residual globalisation: the
/// direction was not a descent direction for ‖R‖ near a degenerate wound. Globalised on the
/// energy it closes; the residual globalisation is checked to still stop on that
/// configuration (Eq (7) per bar, `keep`, whose runaway closure made the degenerate
/// wound), so that this test keeps guarding the difference. Under the default reading
/// the closing set of Fig 6 (e)–(h) closes at this Δt too.
#[test]
fn small_closure_step_closes_with_the_energy_globalisation() {
    let small_steps = |mut c: epimech::config::Config| {
        c.protocol.closure_dt = 2.5;
        c.protocol.recoil_dt = 1.25;
        c.protocol.t_end = 900.0;
        c
    };
    let (s, rows) = simulate(&small_steps(fig6_efgh(config(10))));
    println!(
        "default reading, Fig 6 (e)–(h): {} at {:?} s",
        s.stop_reason, s.closure_time_s
    );
    assert!(s.closed, "{}", s.stop_reason);
    assert!(rows.iter().all(|r| r.wound_area_rel.is_finite()));
    // The reading of 5d85ed4, where the residual globalisation stopped: it made each
    // topology change felt one step late (no topology rounds, docs/MODEL.md §9).
    let mut c = small_steps(config(10));
    c.protocol.topology_rounds = 0;
    c.material.bar_energy = epimech::model::BarEnergy::PerBar;
    c.material.step_force = epimech::model::StepForce::UpdatedEnergy;
    c.boundary.outer = epimech::config::OuterBoundary::Clamped;
    c.remodel.area_target = epimech::model::AreaTarget::Keep;
    c.remodel.intercalation_vertex = epimech::model::IntercalationVertex::Reflection;
    // Session 9's re-dressed sides are not that reading: at the same strain a per-bar side
    // of n bars pulls n times harder, and with them this run stops at 620 s (MODEL.md §2d).
    c.remodel.joined_sides = epimech::model::JoinedSides::Kept;
    c.material.free_side = epimech::model::FreeSide::Chords;
    let (s, _) = simulate(&c);
    println!(
        "per bar, keep, energy: {} at {:?} s",
        s.stop_reason, s.closure_time_s
    );
    assert!(s.closed, "{}", s.stop_reason);
    c.solver.globalisation = Globalisation::Residual;
    let (s, _) = simulate(&c);
    println!("per bar, keep, residual: {}", s.stop_reason);
    assert!(!s.completed, "{}", s.stop_reason);
    // With the rounds, the step that stopped it is gone: each change is equilibrated at
    // Δt = 0 when it happens, and the same reading closes under either globalisation.
    c.protocol.topology_rounds = 8;
    let (s, _) = simulate(&c);
    println!(
        "per bar, keep, residual, topology rounds: {}",
        s.stop_reason
    );
    assert!(s.closed, "{}", s.stop_reason);
}

/// Issue 19: configurations that stopped on main 5d85ed4 (or were refused) now run
/// through. Under the per-length reading of Eq (7) a junction's steady tension does not
/// grow as it shortens, so a disordered tissue's short junctions no longer collapse in
/// preconditioning (docs/MODEL.md §8).
#[test]
fn a_disordered_tissue_preconditions_to_a_steady_state_and_closes() {
    let mut c = fig6_efgh(config(7));
    c.tissue.jitter = 0.3;
    let (s, rows) = simulate(&c);
    println!(
        "jitter 0.3: preconditioned in {} s to deviation {:.4} (steady: {}); {} at {:?} s",
        s.precondition_time_s,
        s.precondition_strain_deviation,
        s.precondition_converged,
        s.stop_reason,
        s.closure_time_s
    );
    assert!(
        s.precondition_converged,
        "{}",
        s.precondition_strain_deviation
    );
    assert!(s.completed, "{}", s.stop_reason);
    assert!(s.closed, "{}", s.stop_reason);
    assert!(rows.iter().all(|r| r.wound_area_rel.is_finite()));
}

/// Issue 19 item 2: a tissue with no lattice order at all, the Poisson-disc centres the
/// stress matrix uses (examples/data/tissues/poisson_disc_r10.csv, 372 cells), from its
/// Delaunay triangulation: it preconditions to a steady state and the closing set closes.
#[test]
fn a_poisson_disc_tissue_preconditions_and_closes() {
    let mut c = fig6_efgh(config(7));
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/data/tissues/poisson_disc_r10.csv"
    );
    c.tissue.centres_file = Some(file.to_owned());
    c.protocol.closure_dt = 20.0;
    let (s, _) = simulate(&c);
    println!(
        "Poisson disc, {} cells: preconditioned in {} s (steady: {}); {} at {:?} s",
        s.cells, s.precondition_time_s, s.precondition_converged, s.stop_reason, s.closure_time_s
    );
    assert!(s.cells > 300, "{}", s.cells);
    assert!(s.precondition_converged);
    assert!(s.closed, "{}", s.stop_reason);
}

#[test]
fn a_free_disc_reaches_ablation_and_closes() {
    let mut c = config(7);
    c.boundary.outer = epimech::config::OuterBoundary::Free;
    let (s, _) = simulate(&c);
    println!(
        "free disc: {} at {:?} s, peak {:.4}",
        s.stop_reason, s.closure_time_s, s.peak_recoil
    );
    assert!(s.precondition_converged);
    assert!(s.closed, "{}", s.stop_reason);
}

/// Issue 19 item 2 with a free edge: the segmented wing disc of the stress matrix
/// (examples/data/tissues/wing_disc_wd1.csv, 124 cells). Its first preconditioning step
/// stopped at every cut (session 8: ‖R‖ 1.4e-5 after 100 iterations, the straight top
/// edge's tension-free arc vertices in soft indefinite modes held at the grid's first
/// shift); with the warm-started shift allowed below it (core `linsolve::scan_start`) the
/// run preconditions to a steady state and closes.
#[test]
fn a_free_segmented_tissue_preconditions_and_closes() {
    let mut c = config(7);
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/data/tissues/wing_disc_wd1.csv"
    );
    c.tissue.centres_file = Some(file.to_owned());
    c.boundary.outer = epimech::config::OuterBoundary::Free;
    c.wound.radius = 1.5;
    let (s, _) = simulate(&c);
    println!(
        "free wing disc, {} cells: preconditioned in {} s (steady: {}); {} at {:?} s",
        s.cells, s.precondition_time_s, s.precondition_converged, s.stop_reason, s.closure_time_s
    );
    assert!(s.precondition_converged);
    assert!(s.closed, "{}", s.stop_reason);
}

/// A free rectangle has corners and straight sides that Eq (3) acts on once the tissue
/// contracts (it stopped at 1200 s of preconditioning, a triangle inside out).
#[test]
fn a_free_rectangle_reaches_ablation_and_closes() {
    let mut c = config(7);
    c.boundary.outer = epimech::config::OuterBoundary::Free;
    c.tissue.shape = epimech::config::TissueShape::Rectangle;
    c.tissue.nx = 14;
    c.tissue.ny = 14;
    let (s, _) = simulate(&c);
    println!(
        "free rectangle: {} at {:?} s, N_remodel {}",
        s.stop_reason, s.closure_time_s, s.n_remodel
    );
    assert!(s.precondition_converged);
    assert!(s.closed, "{}", s.stop_reason);
}

/// Fig 6 (a)–(d), (k_D, k_V, ε_w, δ) = (2.0, 1.0, 2.1, 1.0), stopped at 2250 s ("no
/// convergence", ‖R‖ = 0.18); now it runs through, the wound stalled open.
#[test]
fn fig6_a_runs_through() {
    let mut c = config(7);
    c.material.k_d = 2.0;
    c.material.k_v = 1.0;
    c.protocol.t_end = 3600.0;
    c.protocol.closure_dt = 20.0;
    let (s, rows) = simulate(&c);
    let last = rows.last().map_or(f64::NAN, |r| r.wound_area_rel);
    println!(
        "Fig 6 (a): {}; A/A(t_ab) at the end {last:.4}",
        s.stop_reason
    );
    assert!(s.completed, "{}", s.stop_reason);
}

/// A wound whose purse string has reached equilibrium with the tissue ends "stalled
/// open" with the reason stated, once A/A(t_ab) has stayed within the tolerance over the
/// window; with a window of 0 the same run goes on to t_end.
#[test]
fn a_stalled_wound_ends_with_its_reason() {
    // Table 1 on a clamped patch: the purse string stalls (the far field lets it close).
    let mut c = config(7);
    c.boundary.outer = epimech::config::OuterBoundary::Clamped;
    c.protocol.closure_dt = 20.0;
    let (s, rows) = simulate(&c);
    println!("{} after {} rows", s.stop_reason, rows.len());
    assert!(s.completed && !s.closed, "{}", s.stop_reason);
    assert!(
        s.stop_reason.starts_with("stalled open"),
        "{}",
        s.stop_reason
    );
    let last = rows.last().unwrap();
    let window: Vec<_> = rows
        .iter()
        .filter(|r| r.time_s >= last.time_s - c.protocol.stall_window)
        .collect();
    assert!(last.time_s < c.protocol.t_end);
    assert!(window.iter().all(|r| r.n_remodel == last.n_remodel));
    assert!(window
        .iter()
        .all(|r| (r.wound_area_rel - last.wound_area_rel).abs() < c.protocol.stall_tolerance));
    c.protocol.stall_window = 0.0;
    let (s, rows) = simulate(&c);
    assert!(
        s.stop_reason.starts_with("reached t_end"),
        "{}",
        s.stop_reason
    );
    assert!((rows.last().unwrap().time_s - c.protocol.t_end).abs() < 1e-9);
}

/// A wound that opens until no tissue is left between it and the patch's rim ends "open:
/// the wound reached the patch's rim", completed and not a numerical stop, at the step
/// where a cell-centre triangle first joins the two edges: before it the run went on. On 5
/// rings under either far-field rim (on 6 rings the ghost rim's wound opens less and stays
/// open to t_end short of the rim, docs/MODEL.md §2b session 17).
#[test]
fn a_wound_that_outgrows_the_patch_ends_at_the_rim() {
    for rim in [FarFieldRim::Follow, FarFieldRim::Ghost] {
        let mut c = config(5);
        c.boundary.far_field_rim = rim;
        c.wound.radius = 2.5;
        c.purse_string.eps_w = c.material.eps_v;
        c.protocol.closure_dt = 20.0;
        c.protocol.stall_window = 0.0;
        let (s, rows) = simulate(&c);
        let last = rows.last().unwrap();
        let open_rows = rows.len();
        println!(
            "{rim:?}: {} ({open_rows} rows after ablation, A/A(t_ab) {:.4} at {} s)",
            s.stop_reason, last.wound_area_rel, last.time_s
        );
        assert!(s.completed && !s.closed, "{rim:?}: {}", s.stop_reason);
        assert!(
            s.stop_reason
                .starts_with("open: the wound reached the patch's rim"),
            "{rim:?}: {}",
            s.stop_reason
        );
        assert!(last.time_s < c.protocol.t_end);
        assert!(open_rows >= 10, "the rim was met at once: {open_rows} rows");
        assert!(last.wound_area_rel > 2.0, "{}", last.wound_area_rel);
    }
    // A wound cut next to the rim of a small patch meets it from the start: that is the
    // configuration, not an opening, and the run goes on.
    let mut c = config(6);
    c.tissue.shape = epimech::config::TissueShape::Rectangle;
    c.tissue.nx = 10;
    c.tissue.ny = 9;
    c.protocol.closure_dt = 20.0;
    c.protocol.t_end = 600.0;
    let (s, _) = simulate(&c);
    println!("rectangle: {}", s.stop_reason);
    assert!(
        s.stop_reason.starts_with("reached t_end"),
        "{}",
        s.stop_reason
    );
}

/// Two stops of the jitter-0.49 lattice on 7 rings under the far field (docs/ROBUSTNESS.md,
/// session 8), each checked to come back when its cause is put back:
/// - seed 2: the instantaneous response to ablation was a large elastic rearrangement that
///   the globalised Newton took 35–38 iterations to settle, steadily lowering the energy;
///   a Δt = 0 solve cannot be cut, so its budget is `solver.final_attempt_iterations`, not
///   the `max_iterations` after which a step is cut. Since session 13 the wound edge
///   starts at ε_V under the far field too (docs/MODEL.md §7), the response is small and
///   settles in 7 iterations, so the budgets are checked one below what the run took;
/// - seed 1: two neighbouring wound-edge centres drift together (the boundary nodal bar
///   between them has a length-independent tension) until their triangle inverts; under
///   `remodel.short_ring_edge` one of the two leaves the ring first, and without it the
///   inversion comes in a Δt = 0 response, which `solver.remeshes_along` follows.
#[test]
fn a_strongly_jittered_tissue_runs_its_ablation_and_its_vanishing_edge() {
    let jittered = |seed: u64| {
        let mut c = config(7);
        c.tissue.jitter = 0.49;
        c.tissue.seed = seed;
        // Session 8's stops were on chords; with curved free sides (the default since
        // session 11) seed 2's response settles within 30 iterations, so its cause cannot
        // be put back there (docs/ROBUSTNESS.md, session 11).
        c.material.free_side = epimech::model::FreeSide::Chords;
        c
    };
    let (s, rows) = simulate(&jittered(2));
    let at_ablation = rows[0].newton_iterations;
    println!(
        "seed 2: {}, {at_ablation} iterations at Δt = 0",
        s.stop_reason
    );
    assert!(s.completed, "{}", s.stop_reason);
    // With fewer iterations than it took allowed to every solve, the Δt = 0 one fails;
    // allowed only to the steps that can be cut, it still gets its own budget.
    assert!(at_ablation > 1 && at_ablation <= jittered(2).solver.max_iterations);
    let budget = |final_attempt: usize| {
        let mut c = jittered(2);
        c.solver.max_iterations = at_ablation - 1;
        c.solver.final_attempt_iterations = final_attempt;
        simulate(&c)
    };
    let (s, rows) = budget(jittered(2).solver.final_attempt_iterations);
    assert!(
        rows.len() > 1 && !s.stop_reason.contains("instantaneous"),
        "seed 2, {} iterations for the steps: {}",
        at_ablation - 1,
        s.stop_reason
    );
    let (s, _) = budget(at_ablation - 1);
    assert!(
        !s.completed && s.stop_reason.contains("instantaneous"),
        "seed 2 with {} iterations at Δt = 0: {}",
        at_ablation - 1,
        s.stop_reason
    );
    let (s, _) = simulate(&jittered(1));
    println!("seed 1: {} at {:?} s", s.stop_reason, s.closure_time_s);
    assert!(s.closed, "{}", s.stop_reason);
    // Eq (3) as written, and each response solved once: the drift inverts the triangle in
    // a Δt = 0 response (at 2130 s). Followed along its way (docs/MODEL.md §4), a flip
    // of the triangle's interior edge lets it close (at 2550 s, session 14), later than
    // with the rule, which sends a cell inside sooner.
    let mut as_written = jittered(1);
    as_written.remodel.short_ring_edge = 0.0;
    as_written.solver.remeshes_along = 0;
    let (s, _) = simulate(&as_written);
    assert!(
        !s.completed && s.stop_reason.contains("inside out"),
        "seed 1 with Eq (3) as written: {}",
        s.stop_reason
    );
    as_written.solver.remeshes_along = 8;
    let (s, _) = simulate(&as_written);
    println!(
        "seed 1, Eq (3) as written, followed: {} at {:?} s",
        s.stop_reason, s.closure_time_s
    );
    assert!(
        s.closed,
        "seed 1 with Eq (3) as written, followed: {}",
        s.stop_reason
    );
}
