//! Issue 23 item 1, session 16: the base fit with the scale's difference step (2 % of
//! ln p) against steps from the data's resolution (`LmOptions::resolution`: each u moved
//! by one noise σ of weighted prediction), on the measured series
//! (data/wing_disc_wound_area.csv) and on four series made by the shipped loop's own
//! tissue (5 rings, closure Δt 20 s) with moved base parameters, sampled every 3 min to
//! 60 min with the shipped noise model: no effect, two library effects, one measurement
//! distortion outside the library. Run by hand (`-- --ignored --nocapture`), figures in
//! docs/DATA_LOOP.md "Session 16"; no CI cost.

use epimech::config::Config;
use epimech::data::Series;
use epimech::fit::selection::{fit_config, LoopOptions};
use epimech::fit::{evaluate, fit, offset_param, simulate, FitOptions, FitResult, Objective};
use epimech::fit::{NoiseModel, SimCache};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The shipped loop with the base fit's and the base refit's difference steps set by
/// `resolution` (`None`: the scale's step, as shipped until session 15).
fn shipped_with(resolution: Option<f64>) -> LoopOptions {
    let mut o = LoopOptions::shipped();
    o.base_fit.lm.resolution = resolution;
    o.base_refit.lm.resolution = resolution;
    o
}

/// The session-14 refitted base on the measured series (χ² 16.715, the shipped
/// refit's "converged" point): k_D, k_V, γ_D, γ_V, ε_w, τ.
const REFITTED_BASE: [f64; 6] = [0.33776, 0.68568, 1.0e-2, 3.2915e-3, 2.4237, -92.930];

/// The session-17 base refit: resolved steps, secant updates between resolved Jacobians
/// (a difference Jacobian every third accepted step) and the best run's resolved steps
/// reused by the polish.
fn secant_resolved() -> LoopOptions {
    let mut o = shipped_with(Some(1.0));
    o.base_refit = o.base_refit.refreshing_every(3).reusing_steps();
    o
}

fn line(name: &str, f: &FitResult) -> String {
    let v: Vec<String> = f.values().iter().map(|x| format!("{x:.4e}")).collect();
    format!(
        "{name}: χ² {:.3} at ({}); {} evaluations, {:.0} s; {}",
        f.chi2(),
        v.join(", "),
        f.evaluations,
        f.seconds,
        f.termination
    )
}

#[test]
#[ignore = "the shipped base refit from the session-14 base with both steps (≈ 200 simulations): run by hand"]
fn measured_base_refit_with_both_steps() {
    let data = Series::from_setting("embedded").unwrap();
    let runs: Vec<String> = [None, Some(1.0)]
        .par_iter()
        .map(|&res| {
            let opts = shipped_with(res);
            let obj = Objective::new(
                fit_config(&Config::default(), &data, &opts),
                data.clone(),
                opts.noise,
            );
            let cache = SimCache::default();
            let f = fit(
                &obj,
                &cache,
                &opts.base,
                &[REFITTED_BASE.to_vec()],
                opts.base_refit,
            );
            let l = line(&format!("measured, resolution {res:?}"), &f);
            eprintln!("{l}");
            l
        })
        .collect();
    println!("{}", runs.join("\n"));
}

/// One generated series: base parameters (k_D, k_V, γ_D, γ_V, ε_w), an effect's key and
/// value (if any), a distortion of the measured value (if any) and a noise seed.
struct Truth {
    name: &'static str,
    base: [f64; 5],
    effect: Option<(&'static str, f64)>,
    measure: fn(f64, f64) -> f64,
    seed: u64,
}

fn exact(_: f64, v: f64) -> f64 {
    v
}

/// A focus drift: the segmented area modulated by ±4 % with a period of 4 min (the
/// decision table's out-of-library measurement, tests/data_loop_table.rs).
fn focus_drift(t: f64, v: f64) -> f64 {
    v * (1.0 + 0.04 * (std::f64::consts::TAU * t / 240.0).sin())
}

/// Moved from the measured series' base (k_D 0.36, k_V 0.66, γ_D 4.2e-3, γ_V 4.1e-3,
/// ε_w 2.44, docs/DATA_LOOP.md session 15) by hand, not tuned to any result.
const TRUTHS: [Truth; 4] = [
    Truth {
        name: "no effect",
        base: [0.30, 0.80, 3.0e-3, 5.0e-3, 2.30],
        effect: None,
        measure: exact,
        seed: 1601,
    },
    Truth {
        name: "purse ramp 300 s",
        base: [0.40, 0.60, 5.0e-3, 3.5e-3, 2.50],
        effect: Some(("purse_string.ramp_time", 300.0)),
        measure: exact,
        seed: 1602,
    },
    Truth {
        name: "purse relaxation 3e-4 1/s",
        base: [0.35, 0.70, 2.5e-3, 4.5e-3, 2.60],
        effect: Some(("purse_string.relax_rate", 3e-4)),
        measure: exact,
        seed: 1603,
    },
    Truth {
        name: "focus drift ±4 %",
        base: [0.45, 0.75, 4.0e-3, 3.0e-3, 2.40],
        effect: None,
        measure: focus_drift,
        seed: 1604,
    },
];

const BASE_KEYS: [&str; 5] = [
    "material.k_d",
    "material.k_v",
    "material.gamma_d",
    "material.gamma_v",
    "purse_string.eps_w",
];

fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The truth's configuration on the loop's tissue, and its series every 3 min to 60 min
/// (distorted, then noise of the shipped model on every frame but the first).
fn generate(t: &Truth, opts: &LoopOptions) -> (Config, Series) {
    let times: Vec<f64> = (0..=20).map(|k| 180.0 * k as f64).collect();
    let frame = Series {
        times_s: times.clone(),
        values: vec![1.0; times.len()],
        std: None,
        source: t.name.into(),
    };
    let mut assign: Vec<(String, toml::Value)> = BASE_KEYS
        .iter()
        .zip(t.base)
        .map(|(k, v)| (k.to_string(), toml::Value::Float(v)))
        .collect();
    if let Some((k, v)) = t.effect {
        assign.push((k.into(), toml::Value::Float(v)));
    }
    let config = fit_config(&Config::default(), &frame, opts)
        .with_values(&assign)
        .unwrap();
    let run = simulate(&config).expect("the truth simulates");
    let noise: NoiseModel = opts.noise;
    let mut rng = ChaCha8Rng::seed_from_u64(t.seed);
    let values = run
        .observe(&times, 0.0)
        .into_iter()
        .zip(&times)
        .enumerate()
        .map(|(i, (v, &time))| {
            let v = (t.measure)(time, v.expect("the truth reaches every frame"));
            if i == 0 {
                v
            } else {
                (v + noise.sigma(v) * gaussian(&mut rng)).max(0.0)
            }
        })
        .collect();
    (config, Series { values, ..frame })
}

/// Where each generated series' fit starts: the truth's base parameters moved by these
/// factors (τ from 0): away from the optimum along every axis, inside the box.
const START_FACTORS: [f64; 5] = [1.25, 0.8, 1.5, 0.7, 0.95];

/// The shipped base refit's options (a difference Jacobian every step, bound-aware
/// steps, the central-difference polish) with the given step rule, from the moved start,
/// against the truth's base parameters and the whole truth.
fn fit_one(t: &Truth, res: Option<f64>) -> String {
    fit_one_with(t, &shipped_with(res), &format!("resolution {res:?}"))
}

fn fit_one_with(t: &Truth, opts: &LoopOptions, what: &str) -> String {
    let opts = opts.clone();
    let (truth, data) = generate(t, &opts);
    let obj = Objective::new(
        fit_config(&Config::default(), &data, &opts),
        data.clone(),
        opts.noise,
    );
    let cache = SimCache::default();
    let mut at = t.base.to_vec();
    at.push(0.0);
    let base_truth = evaluate(&obj, &cache, &opts.base, &at).chi2();
    let whole = Objective::new(truth, data, opts.noise);
    let whole_truth = evaluate(&whole, &cache, &[offset_param()], &[0.0]).chi2();
    let mut start: Vec<f64> = t
        .base
        .iter()
        .zip(START_FACTORS)
        .map(|(v, k)| v * k)
        .collect();
    start.push(0.0);
    let refit = fit(&obj, &cache, &opts.base, &[start], opts.base_refit);
    let l = format!(
        "{} ({what}): truth χ² {whole_truth:.2}, base at the truth's base parameters {base_truth:.2}\n  {}; {} simulations",
        t.name,
        line("base refit", &refit),
        cache.count(),
    );
    eprintln!("{l}");
    l
}

#[test]
#[ignore = "the shipped base refit on four generated series with both steps (≈ 800 simulations): run by hand"]
fn generated_series_base_fits_with_both_steps() {
    let jobs: Vec<(usize, Option<f64>)> = (0..TRUTHS.len())
        .flat_map(|i| [(i, None), (i, Some(1.0))])
        .collect();
    let lines: Vec<String> = jobs
        .par_iter()
        .map(|&(i, res)| fit_one(&TRUTHS[i], res))
        .collect();
    println!("{}", lines.join("\n"));
}

#[test]
#[ignore = "the session-17 base refit (resolved steps, secant updates, steps reused by the polish) on the measured series and the four generated ones (≈ 700 simulations): run by hand"]
fn base_refits_with_secant_updates_between_resolved_jacobians() {
    let opts = secant_resolved();
    let jobs: Vec<Option<usize>> = std::iter::once(None)
        .chain((0..TRUTHS.len()).map(Some))
        .collect();
    let lines: Vec<String> = jobs
        .par_iter()
        .map(|&job| match job {
            Some(i) => fit_one_with(&TRUTHS[i], &opts, "resolved, secant, steps reused"),
            None => {
                let data = Series::from_setting("embedded").unwrap();
                let obj = Objective::new(
                    fit_config(&Config::default(), &data, &opts),
                    data.clone(),
                    opts.noise,
                );
                let cache = SimCache::default();
                let at = evaluate(&obj, &cache, &opts.base, &REFITTED_BASE).chi2();
                let f = fit(
                    &obj,
                    &cache,
                    &opts.base,
                    &[REFITTED_BASE.to_vec()],
                    opts.base_refit,
                );
                let l = format!(
                    "measured (χ² {at:.3} at the session-14 base), {}; {} simulations",
                    line("resolved, secant, steps reused", &f),
                    cache.count()
                );
                eprintln!("{l}");
                l
            }
        })
        .collect();
    println!("{}", lines.join("\n"));
}

/// `purse_string.shrink_reference` (the session-17 variant of the shrinking purse string,
/// docs/MODEL.md §2g): a value that is not a reference is refused naming the key and the
/// value; "onset" is read; the default is A(t_ab). No simulation.
#[test]
fn a_bad_shrink_reference_is_refused_naming_the_key_and_the_value() {
    let key = "purse_string.shrink_reference";
    let e = Config::default()
        .with_value(key, toml::Value::String("halfway".into()))
        .unwrap_err()
        .to_string();
    assert!(e.contains(key) && e.contains("halfway"), "{e}");
    let e = Config::default()
        .with_value(key, toml::Value::Float(0.5))
        .unwrap_err()
        .to_string();
    assert!(e.contains(key) && e.contains("0.5"), "{e}");
    let onset = Config::default()
        .with_value(key, toml::Value::String("onset".into()))
        .unwrap();
    assert_eq!(
        onset.purse_string.shrink_reference,
        epimech::model::ShrinkReference::Onset
    );
    assert_eq!(
        Config::default().purse_string.shrink_reference,
        epimech::model::ShrinkReference::Ablation
    );
}

/// Session 16's resolved base refit on the measured series (χ² 16.398 under the followed
/// rim, docs/DATA_LOOP.md "Session 16" §1, 4 digits): k_D, k_V, γ_D, γ_V, ε_w, τ.
const RESOLVED_BASE: [f64; 6] = [0.3454, 0.6311, 4.29e-3, 4.15e-3, 2.4408, -91.4];

/// χ², RMS and the residual's structure of one evaluation of `obj` (k parameters).
fn stats_line(obj: &Objective, name: &str, e: &epimech::fit::optimise::Evaluation) -> String {
    let times: Vec<f64> = obj.data.times_s[1..].iter().map(|t| t / 60.0).collect();
    let err: Vec<f64> = (1..obj.data.len())
        .map(|i| e.prediction[i].map_or(f64::NAN, |p| 100.0 * (p - obj.data.values[i])))
        .collect();
    let s = epimech::fit::describe(times, err, &e.residuals, 6);
    let phases: Vec<String> = s
        .phases
        .iter()
        .map(|p| format!("{:.2} ({:+.2})", p.rms_percent, p.bias_percent))
        .collect();
    format!(
        "{name}: χ² {:.3}, RMS {:.2} % (recoil / early / late, bias: {}), {} runs (P {:.4}), \
         lag-1 {:.2}, slow modes {:.2}, structured {}",
        s.chi2,
        s.rms_percent,
        phases.join(" / "),
        s.runs,
        s.runs_p,
        s.lag1,
        s.slow_chi2,
        s.structured()
    )
}

/// The shipped loop's objective on the measured series under the far-field rim `rim`.
fn measured_under(rim: epimech::config::FarFieldRim) -> (Objective, LoopOptions) {
    let opts = LoopOptions::shipped();
    let data = Series::from_setting("embedded").unwrap();
    let mut c = fit_config(&Config::default(), &data, &opts);
    c.boundary.far_field_rim = rim;
    (Objective::new(c, data, opts.noise), opts)
}

/// The base held at `point` with its difference Jacobian (no LM step).
fn held_at(obj: &Objective, cache: &SimCache, opts: &LoopOptions, point: [f64; 6]) -> FitResult {
    fit(
        obj,
        cache,
        &opts.base,
        &[point.to_vec()],
        FitOptions::local(0),
    )
}

/// Session 18: the measured series under the ghost rim (the default since main 94fd093)
/// beside session 17's followed-rim figures: χ² and RMS at the session-14 base and at
/// session 16's resolved point under both rims (followed: 16.715 / 16.397), the shipped
/// base refit from the session-14 base under the ghost (followed, session 17: 16.715 after
/// 41 evaluations), and at its end the shipped library's calibrated threshold, detection
/// limits and the most χ² each candidate's linearised refit removes against what a claim
/// needs (threshold + ln n).
#[test]
#[ignore = "the measured series under the ghost rim (≈ 150 simulations): run by hand"]
fn the_measured_series_under_the_ghost_rim() {
    use epimech::config::FarFieldRim;
    let cache = SimCache::reporting();
    for rim in [FarFieldRim::Follow, FarFieldRim::Ghost] {
        let (obj, opts) = measured_under(rim);
        let points = [
            ("session-14 base", REFITTED_BASE),
            ("session-16 resolved", RESOLVED_BASE),
        ];
        for (name, p) in points {
            let e = evaluate(&obj, &cache, &opts.base, &p);
            println!("{}", stats_line(&obj, &format!("{rim:?}, {name}"), &e));
        }
    }
    let (obj, opts) = measured_under(FarFieldRim::Ghost);
    let start = [REFITTED_BASE.to_vec()];
    let refit = fit(&obj, &cache, &opts.base, &start, opts.base_refit);
    let name = "ghost, shipped base refit from the session-14 base";
    println!(
        "{}\n{}",
        line(name, &refit),
        stats_line(&obj, name, &refit.best)
    );
    linearised_verdict(&obj, &cache, &refit);
}

/// At `base`: the shipped library's calibrated threshold, what a claim must remove, and
/// each candidate's detection limit and alignment with the residual (`fit::detection`).
fn linearised_verdict(obj: &Objective, cache: &SimCache, base: &FitResult) {
    let lib = epimech::fit::shipped_library();
    let cal = epimech::fit::calibrate(obj, cache, base, &lib, 4000, 0.05, 0x5eed);
    let needed = cal.threshold + (obj.n_obs() as f64).ln();
    println!(
        "threshold {:.3} (false-claim rate {:.1} %); a claim removes more than {needed:.3}",
        cal.threshold,
        100.0 * cal.false_claim_rate
    );
    for d in epimech::fit::detection_limits(obj, cache, base, &lib, cal.threshold) {
        for s in &d.sides {
            println!("{}", s.line(&d.name));
        }
    }
}

/// The same linearised figures under the followed rim at the session-14 base, where the
/// shipped base refit stays (session 17: 16.715), with the same code as the ghost's.
#[test]
#[ignore = "the measured series' linearised verdict under the followed rim (≈ 50 simulations): run by hand"]
fn the_measured_series_linearised_under_the_followed_rim() {
    let (obj, opts) = measured_under(epimech::config::FarFieldRim::Follow);
    let cache = SimCache::reporting();
    let base = held_at(&obj, &cache, &opts, REFITTED_BASE);
    println!(
        "{}",
        stats_line(&obj, "followed, session-14 base", &base.best)
    );
    linearised_verdict(&obj, &cache, &base);
}

/// The ghost rim's shipped base refit on the measured series (session 18, from the
/// session-14 base: χ² 16.118, 5 digits): k_D, k_V, γ_D, γ_V, ε_w, τ.
const GHOST_REFIT: [f64; 6] = [0.35033, 0.66054, 1.0e-2, 3.2687e-3, 2.4535, -94.212];

/// The loop's stages after its base refit under the ghost rim, from [`GHOST_REFIT`]: the
/// shipped candidates' refits (shipped options, in parallel), the calibration and the
/// verdict; every refit checked nested.
#[test]
#[ignore = "the shipped six candidates' refits on the measured series under the ghost rim (≈ 500 simulations): run by hand"]
fn the_loop_from_the_ghost_base_refit() {
    use epimech::fit::selection::{fit_candidates, ModelFit};
    let (obj, opts) = measured_under(epimech::config::FarFieldRim::Ghost);
    let cache = SimCache::reporting();
    let base = held_at(&obj, &cache, &opts, GHOST_REFIT);
    println!(
        "{}",
        stats_line(&obj, "ghost, base refit (5 digits)", &base.best)
    );
    let base = ModelFit::new("base", &obj, base, 0.0);
    let cands = fit_candidates(&obj, &cache, &opts, &base);
    let lib = &opts.candidates;
    let cal = epimech::fit::calibrate(&obj, &cache, &base.fit, lib, 4000, 0.05, 0x5eed);
    for c in &cands {
        assert!(c.fit.chi2() <= base.fit.chi2(), "{}: not nested", c.name);
        let stats = stats_line(&obj, &c.name, &c.fit.best);
        println!(
            "{}\n  ΔBIC {:.3}; {stats}",
            line(&c.name, &c.fit),
            base.bic - c.bic
        );
    }
    let verdict = epimech::fit::verdict::select(&base, &cands, cal.threshold);
    let n = cache.count();
    println!(
        "threshold {:.3}; verdict {verdict:?}; {n} simulations",
        cal.threshold
    );
}
