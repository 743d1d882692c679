//! The data loop on synthetic data with undeclared effects: the simulator makes a series
//! with one effect switched on (or none, or one outside the library), seeded Gaussian
//! noise is added, the series goes through a plain CSV file (which says nothing of how it
//! was made), and the loop, given only the base model, must claim that effect and recover
//! its magnitude, or claim nothing.
//!
//! The model is the one users run (every default of docs/MODEL.md: the per-length reading
//! of Eq (7), pressure-preserving reference areas, the far field, the step tension,
//! side-midpoint Eq (3)). Small on purpose: a disc of 4 rings, 20 minutes
//! after ablation (frames every 30 s, closure Δt 15 s), base parameters (γ_V, ε_w), or
//! (k_V, γ_V, ε_w) for the convergence test. Wound-edge intercalation is switched off
//! (δ = 1.49, threshold 0.1·(1.5 − δ) = 0.001): an intercalation makes A(t) jump at a time
//! that moves with the parameters, a discontinuous χ² that no least-squares fit can
//! converge on (docs/DATA_LOOP.md). Under the far field this wound recoils slowly to
//! 1.26 by t_c = 4 min, and a purse string of ε_w = 2.1 brings it to 0.4 in 20 min
//! without closing it.
//!
//! This file holds the loop's pieces and its CI set: the drag element's tangent, that
//! every effect moves A(t), the base-fit convergence test, the reduced loop set (purse
//! relaxation and the no-effect series), the `finds_*` runs and the nonlinear check of
//! the calibration (`-- --ignored`). The decision table is `tests/data_loop_table.rs`,
//! what the design can decide `tests/data_loop_design.rs`; the series and the tissue
//! are `tests/common/synthetic.rs`.

#[allow(dead_code)] // shared by the data-loop test binaries, each uses a part
#[path = "common/synthetic.rs"]
mod synthetic;

use epimech::config::Config;
use epimech::data::Series;
use epimech::fit::selection::{diagnose, diagnose_with, fit_base, fit_config, Verdict};
use epimech::fit::SimCache;
use epimech::fit::{evaluate, simulate, Objective, Trajectory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use synthetic::*;

#[test]
fn drag_tangent_is_consistent_with_its_energy() {
    use epimech::elements::{Drag, Vector2};
    use epimech::fdcheck::check_element;
    for (eta, dt) in [(0.5, 1.0), (300.0, 20.0), (1e4, 0.1)] {
        let d = Drag::new(eta, Vector2::new(0.3, -0.1)).unwrap();
        let r = check_element(&d, &[Vector2::new(0.45, 0.2)], dt, 1e-6).unwrap();
        assert!(r.worst() < 1e-6, "{r}");
    }
}

#[test]
fn every_effect_changes_the_wound_area() {
    let base = simulate(&truth_config()).unwrap();
    let probe = |set: &dyn Fn(&mut Config)| {
        let mut c = truth_config();
        set(&mut c);
        let t = simulate(&c).unwrap();
        // The run must reach the window read below (a stop after it, e.g. relaxation
        // 3e-3 reopening the wound to the patch's rim at 1200 s, does not matter here).
        assert!(t.times_s.last().unwrap() >= &540.0, "{:?}", t.failure);
        // Mean difference over 5–9 min (after t_c), in A(t_ab).
        let d: f64 = (10..=18)
            .map(|k| {
                let s = 30.0 * k as f64;
                t.at(s).unwrap() - base.at(s).unwrap()
            })
            .sum::<f64>()
            / 9.0;
        d
    };
    // A slower or decaying purse string closes more slowly: more area.
    let ramp = probe(&|c| c.purse_string.ramp_time = 600.0);
    let relax = probe(&|c| c.purse_string.relax_rate = 3e-3);
    assert!(ramp > 0.01, "ramp {ramp}");
    assert!(relax > 0.01, "relax {relax}");
    // Friction slows the motion in each phase: less recoil before the purse string
    // starts (A(t_c) − 1), and less area lost in the closure well after t_c
    // (A(10 min) − A(20 min)), while the wound still closes. Its sign in the 5–9 min
    // window is not physics: it is the smaller recoil (less area) against the slower
    // closure (more area). On the session-4 model the second won (+0.12); since the
    // wound-edge fix (main 5433f96, docs/MODEL.md §7) the recoil is larger and the first
    // wins (drag 3000: −0.145), docs/DATA_LOOP.md session 13.
    let drag = {
        let mut c = truth_config();
        c.effects.drag = 3000.0;
        simulate(&c).unwrap()
    };
    let t_c = truth_config().protocol.recoil_duration;
    let recoil = |t: &Trajectory| t.at(t_c).unwrap() - 1.0;
    let closure = |t: &Trajectory| t.at(600.0).unwrap() - t.at(1200.0).unwrap();
    let (rb, rd, cb, cd) = (recoil(&base), recoil(&drag), closure(&base), closure(&drag));
    eprintln!("recoil base {rb:.4} drag {rd:.4}; closure 10–20 min base {cb:.4} drag {cd:.4}");
    assert!(rb > 0.1 && rd < rb - 0.05, "recoil base {rb} drag {rd}");
    assert!(cd > 0.0 && cd < cb - 0.05, "closure base {cb} drag {cd}");
    // Faster remodelling near the wound and a change of preferred area both move A(t);
    // their sign depends on the state, so only the size is checked.
    let fluid = probe(&|c| c.effects.fluidisation = 2.0);
    let area = probe(&|c| c.effects.area_rate = 1e-4);
    eprintln!("ramp {ramp} relax {relax} fluid {fluid} area {area}");
    assert!(fluid.abs() > 0.005, "fluidisation {fluid}");
    assert!(area.abs() > 0.005, "area_rate {area}");
}

/// (γ_V, ε_w) of a base run whose wound reaches the patch's rim at 255 s (no purse
/// string: ε_w = ε_V), under the followed rim and the ghost rim alike (measured by hand,
/// session 17). Until session 16 it was (0.032, 1.81), which stays open to t_end under the
/// ghost rim (docs/MODEL.md §2b). Both are outside the fit's bounds: the tests score the
/// point directly.
const RIM_RUN: [f64; 2] = [0.032, 1.0];

/// A run whose wound reaches the patch's rim ends open before t_end without a failed
/// step (the model counts it as completed); the fit must see it as a run that stopped:
/// frames beyond are missing and the failure names the rim. Session 9: the base fit on
/// the purse-ramp-600 series ended at such a point (γ_V 0.016, ε_w 1.81; the rim at
/// 255 s), docs/DATA_LOOP.md. Since session 11's curved free sides that point stays open
/// to t_end; `RIM_RUN` reaches the rim at 255 s.
#[test]
fn a_run_that_reaches_the_rim_is_a_stop_for_the_fit() {
    let mut c = base_config();
    c.material.gamma_v = RIM_RUN[0];
    c.purse_string.eps_w = RIM_RUN[1];
    let t = simulate(&c).unwrap();
    let f = t.failure.as_deref().unwrap_or("none");
    assert!(t.closed_at.is_none() && f.contains("rim"), "{f}");
    let last = *t.times_s.last().unwrap();
    assert!(last < 0.5 * c.protocol.t_end, "{last}");
    assert_eq!(t.at(c.protocol.t_end), None);
}

/// The purse-ramp-600 incident of session 9 as a check of the missing-frame cost: on that
/// series' clean curve, the run that stops at the rim (its 32 frames after 255 s missing)
/// must score more than a complete run that fits badly (the truth's base values with the
/// paper's step purse string: 43721 at the tests' noise, where the rim run scored 7065
/// under session 9's 10 σ a frame). And the rim run's last value is inside the range the
/// cost bounds (a wound no larger than the patch).
#[test]
fn a_run_that_stops_at_the_rim_never_beats_a_complete_run() {
    let data = synthetic_clean(&with_effect("purse_ramp", 600.0));
    let opts = options();
    let obj = Objective::new(fit_config(&base_config(), &data, &opts), data, NOISE);
    let cache = SimCache::default();
    let complete = evaluate(&obj, &cache, &opts.base, &[0.005, 2.1]);
    let rim = evaluate(&obj, &cache, &opts.base, &RIM_RUN);
    let (c, r) = (complete.chi2(), rim.chi2());
    assert!(
        complete.prediction.iter().all(Option::is_some),
        "{:?}",
        complete.failure
    );
    assert!(
        rim.failure.as_deref().unwrap_or("").contains("rim"),
        "{:?}",
        rim.failure
    );
    let reached = rim.trajectory.as_ref().unwrap().values.iter().copied();
    let largest = reached.fold(0.0, f64::max);
    assert!(
        largest < obj.costs.top,
        "{largest} against {}",
        obj.costs.top
    );
    eprintln!(
        "complete χ² {c:.1}, rim χ² {r:.3e}; missing frame {:.1} σ, range top {:.3}",
        obj.costs.missing, obj.costs.top
    );
    assert!(r > c + 1.0, "the rim run {r} against the complete run {c}");
}

/// Priority 1: on series from truths drawn at random (base parameters and noise seed),
/// the base fit ends at least as low as the truth: χ²_fit ≤ χ²_truth + 1.
#[test]
fn base_fit_reaches_the_truth_on_random_series() {
    let mut rng = ChaCha8Rng::seed_from_u64(2301);
    let opts = with_base(base_specs());
    let mut report = Vec::new();
    let mut i = 0;
    while i < 8 {
        let mut truth = base_config();
        truth.material.k_v = rng.gen_range(1.0f64..5.0);
        truth.material.gamma_v = (rng.gen_range(2e-3f64.ln()..1e-2f64.ln())).exp();
        truth.purse_string.eps_w = rng.gen_range(1.7..2.5);
        let seed = rng.gen();
        // A wound that closes inside the window is a different experiment (A(t) drops
        // to 0 at a closure time that jumps with the parameters): draw again.
        if simulate(&truth).unwrap().closed_at.is_some() {
            eprintln!("draw closes inside the window, redrawn");
            continue;
        }
        let data = synthetic(&truth, seed, &format!("random{i}"), exact);
        let obj = Objective::new(fit_config(&base_config(), &data, &opts), data, NOISE);
        let cache = SimCache::default();
        let m = fit_base(&obj, &cache, &opts);
        let t = &truth.material;
        let eps_w = truth.purse_string.eps_w;
        let at_truth = evaluate(&obj, &cache, &opts.base, &[t.k_v, t.gamma_v, eps_w]).chi2();
        let line = format!(
            "series {i}: truth (k_v {:.3}, γ_v {:.2e}, ε_w {:.3}) χ² {at_truth:.2}; fit ({}) \
             χ² {:.2}; {} evaluations, {:.1} s; {}",
            t.k_v,
            t.gamma_v,
            eps_w,
            m.fit
                .values()
                .iter()
                .map(|v| format!("{v:.4e}"))
                .collect::<Vec<_>>()
                .join(", "),
            m.fit.chi2(),
            m.fit.evaluations,
            m.fit.seconds,
            m.fit.termination
        );
        eprintln!("{line}");
        report.push((m.fit.chi2(), at_truth, line));
        i += 1;
    }
    for (fit, truth, line) in &report {
        assert!(
            fit <= &(truth + 1.0),
            "the fit ended above the truth: {line}"
        );
    }
}

/// What a series of this design could show of each effect, as the loop reports it
/// (`epimech::fit::detection`), at the truth's base parameters on its noise-free series.
///
/// A change of the cells' preferred area reaches A(t) only through the part of the
/// cells' area change that the patch's outline does not follow
/// (`the_area_rate_reaches_the_wound_through_what_the_rim_does_not_follow`): the cells
/// keep their areas at A₀(t) under any rim, and under the ghost rim (the default since
/// session 18) the outline moves with the far field's ghosts, which lag the rim centres,
/// so the wound takes 2.7× the share it takes under the followed rim, which is
/// extrapolated from the centres and shrinks with them. So the area rate is seen on the
/// shrinking side at the table's −1e-4 1/s (limit −7.1e-5; followed rim −2.2e-4), and
/// not on the growing side at +1e-4 (limit +1.8e-4; followed rim none up to the bound
/// 3e-4): the wound's response is not symmetric, shrinking cells open it more than
/// growing ones close it (signature 5.9 against 2.7 at ±7.1e-5, docs/DATA_LOOP.md
/// session 18). Every other effect is seen at the table's smaller magnitude. A change
/// that lets the design see growth at +1e-4, or hides any of these, fails here.
#[test]
fn the_loop_reports_what_a_series_cannot_show() {
    use epimech::fit::optimise::{jacobian_u, FitResult};
    use epimech::fit::{calibrate, detection_limits, library};
    let opts = options();
    let t = truth_config();
    let data = synthetic_clean(&t);
    let obj = Objective::new(fit_config(&base_config(), &data, &opts), data, NOISE);
    let cache = SimCache::default();
    let best = evaluate(
        &obj,
        &cache,
        &opts.base,
        &[t.material.gamma_v, t.purse_string.eps_w],
    );
    let fit = FitResult {
        specs: opts.base.clone(),
        jacobian_u: jacobian_u(&obj, &cache, &opts.base, &best),
        best,
        termination: "held at the truth".into(),
        start_chi2: Vec::new(),
        evaluations: 0,
        seconds: 0.0,
    };
    let threshold = calibrate(&obj, &cache, &fit, &library(), 4000, 0.05, 1).threshold;
    let limits = detection_limits(&obj, &cache, &fit, &library(), threshold);
    eprintln!("threshold {threshold:.3}");
    for s in limits
        .iter()
        .flat_map(|l| l.sides.iter().map(move |s| (l, s)))
    {
        eprintln!("  {}; grid {:?}", s.1.line(&s.0.name), s.1.grid);
    }
    let of = |name: &str| limits.iter().find(|l| l.name == name).unwrap();
    let area = of("area_growth");
    assert!(
        area.detects(0.0, -1e-4) && !area.detects(0.0, 1e-4),
        "{area:?}"
    );
    for (name, value) in [
        ("purse_ramp", 120.0),
        ("drag", 100.0),
        ("fluidisation", 1.5),
        ("purse_relax", 3e-4),
    ] {
        let e = effect(name);
        assert!(
            of(name).detects(e.off, value),
            "{name} {value}: {:?}",
            of(name)
        );
    }
}

/// How a change of the cells' preferred area reaches A(t)
/// (`the_loop_reports_what_a_series_cannot_show`): the wound's area is the patch's
/// outline less its cells, and the cells keep their areas near A₀(t) whatever the rim, so
/// the wound takes what the outline does not follow of the cells' change. Under the
/// followed rim the outline's vertices are extrapolated from the rim centres and shrink
/// with the cells; under the ghost rim they move with the far field's ghosts, which the
/// u ∝ 1/r field carries less far than the centres, so the outline lags and the wound
/// takes more. At 20 min of area rate −1e-4 1/s against the same run without it: the
/// wound opens under both rims, and by a larger share of the cells' lost area under the
/// ghost (session 18: +0.073 A(t_ab) of the cells' −0.475, a share of 0.154, against
/// +0.028 of −0.484, 0.058, followed).
#[test]
fn the_area_rate_reaches_the_wound_through_what_the_rim_does_not_follow() {
    use epimech::config::FarFieldRim;
    use epimech::model::protocol::StepRecord;
    use epimech::model::Tissue;
    use epimech::protocol::Observer;
    /// (wound, cells, Σ A₀) at the last step up to the horizon, in units of A(t_ab).
    #[derive(Default)]
    struct Areas(Option<f64>, Option<[f64; 3]>);
    impl Observer for Areas {
        fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
            if r.phase != "precondition" && r.time_s <= HORIZON + 1e-9 {
                let unit = *self.0.get_or_insert(r.wound_area);
                let cells = &t.system.cells.elements;
                let total: f64 = (0..cells.len()).map(|i| t.system.cell_area(i)).sum();
                let a0: f64 = cells.iter().map(|e| e.reference_area).sum();
                self.1 = Some([r.wound_area / unit, total / unit, a0 / unit]);
            }
            Ok(())
        }
    }
    let at = |rim: FarFieldRim, rate: f64| {
        let mut c = truth_config();
        c.boundary.far_field_rim = rim;
        c.effects.area_rate = rate;
        let mut areas = Areas::default();
        let never = std::sync::atomic::AtomicBool::new(false);
        let s = epimech::protocol::run(&c, &mut areas, &never).unwrap();
        assert!(!s.closed, "{rim:?} {rate}: {}", s.stop_reason);
        areas.1.unwrap()
    };
    let share = |rim: FarFieldRim| {
        let ([w0, c0, a0], [w1, c1, a1]) = (at(rim, 0.0), at(rim, -1e-4));
        eprintln!(
            "{rim:?}: change in A(t_ab) at {HORIZON} s: wound {:+.4}, cells {:+.4}, A₀ {:+.4}",
            w1 - w0,
            c1 - c0,
            a1 - a0
        );
        assert!(
            c1 < c0 && w1 > w0,
            "{rim:?}: cells {c0} → {c1}, wound {w0} → {w1}"
        );
        (w1 - w0) / (c0 - c1)
    };
    let (follow, ghost) = (share(FarFieldRim::Follow), share(FarFieldRim::Ghost));
    eprintln!("the wound's share of the cells' lost area: followed {follow:.3}, ghost {ghost:.3}");
    assert!(ghost > follow, "followed {follow}, ghost {ghost}");
}

/// The fit's runs are `epimech run`'s: with each value of `wound.edge_cytoplasm`, the
/// A(t) the objective evaluates is the one `epimech run` records, step for step, each
/// non-default value moves it, and the patch's capacity (cut by the same ablation) is
/// the default's (docs/DATA_LOOP.md session 18; session 17 feared the fit ignored the key).
#[test]
fn the_fits_runs_apply_the_wound_edge_cytoplasm_as_epimech_run_does() {
    use epimech::app::{folder::Existing, run::run_to_dir_with};
    use epimech::fit::observation::patch_capacity;
    use epimech::model::protocol::EdgeCytoplasm;
    use epimech::protocol::RecordLog;
    let dir = std::env::temp_dir().join(format!("epimech_edge_{}", std::process::id()));
    // Recoil and 4 min of the purse string: the frames only set the objective's shape.
    let times_s: Vec<f64> = (0..=16).map(|k| 30.0 * k as f64).collect();
    let values = vec![1.0; times_s.len()];
    let (source, std) = ("flat".into(), None);
    let data = Series {
        times_s,
        values,
        std,
        source,
    };
    let specs = &options().base;
    let mut curves = Vec::new();
    for edge in [
        EdgeCytoplasm::Homeostatic,
        EdgeCytoplasm::StressFree,
        EdgeCytoplasm::RelaxedContractility,
    ] {
        let mut c = truth_config();
        c.wound.edge_cytoplasm = edge;
        c.protocol.t_end = 480.0;
        (c.output.vtk, c.output.pictures, c.output.movie) = (false, false, false);
        let values: Vec<f64> = specs.iter().map(|s| s.read(&c).unwrap()).collect();
        let obj = Objective::new(c.clone(), data.clone(), NOISE);
        let fit = evaluate(&obj, &SimCache::default(), specs, &values).trajectory;
        let fit = fit.expect("a trajectory");
        let mut log = RecordLog::default();
        let never = std::sync::atomic::AtomicBool::new(false);
        run_to_dir_with(&c, &dir, &never, None, Existing::Replace, &mut log).unwrap();
        let run: Vec<(f64, f64)> = log
            .0
            .iter()
            .filter(|r| r.phase != "precondition" && r.wound_area_rel.is_finite())
            .map(|r| (r.time_s, r.wound_area_rel))
            .collect();
        let seen: Vec<_> = std::iter::zip(fit.times_s.clone(), fit.values.clone()).collect();
        assert_eq!(seen, run, "{edge:?}");
        assert_eq!(
            patch_capacity(&c),
            patch_capacity(&truth_config()),
            "{edge:?}"
        );
        curves.push((edge, fit.values.clone()));
    }
    let _ = std::fs::remove_dir_all(&dir);
    for (edge, v) in &curves[1..] {
        let moved = v.iter().zip(&curves[0].1).map(|(a, b)| (a - b).abs());
        let moved = moved.fold(0.0, f64::max);
        eprintln!("{edge:?} moves A(t)/A(t_ab) by up to {moved:.4}");
        assert!(moved > 1e-3, "{edge:?} moves A(t) by {moved} only");
    }
}

/// Item 7: a loop run reports each stage as it starts and, with every simulation, the
/// count done and the best χ² so far; the counts never go down, the best never goes up,
/// the last line has counted every simulation of the loop, and the best is at most the
/// lowest χ² the loop returns (every fit's optimum is one of its evaluations). A small
/// loop (ε_w alone, one candidate, two iterations a fit) keeps it cheap.
#[test]
fn diagnose_reports_its_progress() {
    use epimech::fit::{library, FitOptions};
    use std::sync::{Arc, Mutex};
    let lines = Arc::new(Mutex::new(Vec::<String>::new()));
    let sink = lines.clone();
    let cache = SimCache::reporting_to(
        Box::new(move |l: &str| sink.lock().unwrap().push(l.to_owned())),
        std::time::Duration::ZERO,
    );
    let mut opts = with_base(base_specs()[2..].to_vec());
    opts.base_fit = FitOptions::local(2);
    opts.candidate_fit = FitOptions::local(2);
    opts.base_refit = FitOptions::local(2);
    opts.candidate_starts_per_side = 1;
    opts.candidates = library()
        .into_iter()
        .filter(|c| c.name == "purse_relax")
        .collect();
    opts.replicates = 200;
    let data = synthetic(&with_effect("purse_relax", 5e-4), 12, "progress", exact);
    let d = diagnose_with(&data, &base_config(), &opts, &cache);
    let lines = lines.lock().unwrap().clone();
    eprintln!(
        "{} lines, {} simulations, {:.1} s; stage lines:",
        lines.len(),
        d.simulations,
        d.wall_seconds
    );
    for l in lines.iter().filter(|l| l.ends_with("so far)")) {
        eprintln!("  {l}");
    }
    // "[t s] stage (N simulations so far)" or "[t s] stage: N simulations, best χ² so far X".
    let count = |l: &str| -> usize {
        let head = l.rsplit_once(" simulations").expect("a count").0;
        head.rsplit([' ', '('])
            .next()
            .unwrap()
            .parse()
            .expect("a count")
    };
    let counts: Vec<usize> = lines.iter().map(|l| count(l)).collect();
    assert!(counts.windows(2).all(|w| w[0] <= w[1]), "{lines:#?}");
    assert_eq!(counts.last(), Some(&d.simulations), "{lines:#?}");
    let best: Vec<f64> = lines
        .iter()
        .filter_map(|l| {
            l.split_once("best χ² so far ")
                .map(|(_, b)| b.parse().unwrap())
        })
        .collect();
    assert!(best.windows(2).all(|w| w[0] >= w[1]), "{lines:#?}");
    let lowest = d.base.fit.chi2().min(d.candidates[0].fit.chi2());
    assert!(
        best.last().unwrap() <= &(lowest + 0.005),
        "{lowest}: {lines:#?}"
    );
    let relax = format!("purse_relax ended at χ² {:.2}", d.candidates[0].fit.chi2());
    let stages = [
        "base fit (",
        "candidate refits (",
        relax.as_str(),
        "base refit",
        "calibration",
        "detection limits",
    ];
    let at: Vec<Option<usize>> = stages
        .iter()
        .map(|s| lines.iter().position(|l| l.contains(s)))
        .collect();
    assert!(
        at.iter().all(Option::is_some) && at.windows(2).all(|w| w[0] < w[1]),
        "stages {stages:?} at {at:?}: {lines:#?}"
    );
}

#[test]
fn no_effect_needs_none() {
    let d = run(&truth_config(), 11, "none", exact);
    assert_no_claim(&d, "no effect");
    assert!(d.chosen().is_none(), "{:?}", d.verdict);
    assert!(d.base.fit.chi2() / (d.base.stats.n as f64) < 2.0);
}

#[test]
fn finds_purse_relax() {
    finds("purse_relax", 5e-4, 13, "relax");
}

#[test]
#[ignore = "a loop run (≈ 300–600 simulations) beyond the CI set; passes (session 9: 300.4 s, +0.1 %, 519 simulations)"]
fn finds_purse_ramp() {
    finds("purse_ramp", 300.0, 16, "ramp");
}

#[test]
#[ignore = "a loop run (≈ 380 simulations, 240 s loaded) beyond the CI set; passes under the ghost rim (session 18: −2.19e-4 1/s, +9.5 %, ΔBIC 85.8 against relaxation's 82.0, explained; detection limit −7.1e-5), at the edge of what A(t) showed under the followed rim (sessions 7–17: limit ≈ −2.1e-4), docs/DATA_LOOP.md"]
fn finds_area_shrinkage() {
    finds("area_growth", -2e-4, 17, "area");
}

#[test]
#[ignore = "a loop run (≈ 370 simulations, 140 s) beyond the CI set; passes (session 10: drag 270.9, −10 %, ΔBIC 218.2 against a 90-s ramp at 216.3, Cox z 1.90 and 1.27, neither rejected at 2.5 %: Ambiguous(drag, purse_ramp), what the test asks at that noise), docs/DATA_LOOP.md"]
fn finds_drag() {
    finds_or_cannot_tell("drag", 300.0, 14, "drag", "purse_ramp");
}

#[test]
#[ignore = "a loop run (≈ 415 simulations, 150 s) beyond the CI set; passes since session 10 (fluidisation 1.905, −4.8 %, explained): the exact sign-runs tail (13 runs of 40, P 1.19 %) no longer calls its noise residual structured, docs/DATA_LOOP.md"]
fn finds_fluidisation() {
    finds("fluidisation", 2.0, 15, "fluid");
}

/// Item 3: the linearised null of the calibration against the loop itself. Replicates
/// are the fitted base model's prediction plus noise of the stated σ (what the
/// calibration simulates in its linear model), each diagnosed by the whole nonlinear
/// loop; the largest ΔBIC over the library must exceed the linear threshold in no more
/// replicates than a 5 % rate allows (binomial: at most 1 of 4 with probability 0.986),
/// and the loop must not claim an effect on any of them.
#[test]
#[ignore = "5 loop runs (≈ 15–25 min on a shared machine): run by hand, figures in docs/DATA_LOOP.md"]
fn calibration_holds_for_nonlinear_refits() {
    let data = synthetic(&truth_config(), 31, "null_source", exact);
    let opts = options();
    let d = diagnose(&data, &base_config(), &opts);
    let clean = &d.base.fit.best.prediction;
    let median = epimech::fit::calibrate(
        &d.objective,
        &SimCache::default(),
        &d.base.fit,
        &opts.candidates,
        opts.replicates,
        0.5,
        0x5eed,
    )
    .threshold;
    let threshold = d.calibration.threshold;
    let mut maxima = Vec::new();
    let mut claims = Vec::new();
    for r in 0..4u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(500 + r);
        let values: Vec<f64> = clean
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let v = v.expect("the base fit reaches the last frame");
                if i == 0 {
                    v
                } else {
                    v + NOISE.sigma(data.values[i]) * gaussian(&mut rng)
                }
            })
            .collect();
        let rep = Series {
            values,
            ..data.clone()
        };
        let dr = diagnose(&rep, &base_config(), &opts);
        let best = (0..dr.candidates.len())
            .map(|i| dr.delta_bic(i))
            .fold(f64::NEG_INFINITY, f64::max);
        eprintln!(
            "replicate {r}: largest ΔBIC {best:.2} (threshold {threshold:.2}, linear median \
             {median:.2}); verdict {:?}; {} simulations",
            dr.verdict, dr.simulations
        );
        maxima.push(best);
        if matches!(dr.verdict, Verdict::Explained(_)) {
            claims.push(r);
        }
    }
    let above = maxima.iter().filter(|&&m| m > threshold).count();
    assert!(above <= 1, "{above} of 4 above {threshold}: {maxima:?}");
    assert!(claims.is_empty(), "claims on null replicates {claims:?}");
}
