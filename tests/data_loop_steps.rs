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
use epimech::fit::{evaluate, fit, offset_param, simulate, FitResult, Objective};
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
