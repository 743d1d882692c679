//! The loop's candidates on the measured series (data/wing_disc_wound_area.csv) refitted
//! from the session-14 refitted base (χ² 16.72, docs/DATA_LOOP.md), with the shipped
//! loop's options: what the delay's own nonlinear refit gains, and the two-parameter
//! delayed purse strings. Run by hand (`-- --ignored --nocapture`), figures in
//! docs/DATA_LOOP.md "Session 15"; no CI cost.

use epimech::config::Config;
use epimech::data::Series;
use epimech::fit::selection::{
    base_starts, fit_candidate, fit_config, select, LoopOptions, ModelFit,
};
use epimech::fit::{analyse, evaluate, fit, Candidate, FitOptions, FitResult, Objective, SimCache};
use rayon::prelude::*;

/// The session-14 refitted base (report of `epimech diagnose`, 5 digits): k_D, k_V, γ_D,
/// γ_V, ε_w, τ.
const REFITTED_BASE: [f64; 6] = [0.33776, 0.68568, 1.0e-2, 3.2915e-3, 2.4237, -92.930];

fn setup() -> (Objective, LoopOptions) {
    let opts = LoopOptions::shipped();
    let data = Series::from_setting("embedded").unwrap();
    let obj = Objective::new(
        fit_config(&Config::default(), &data, &opts),
        data,
        opts.noise,
    );
    (obj, opts)
}

/// The base at the refitted point with its difference Jacobian (no LM step).
fn refitted_base(obj: &Objective, cache: &SimCache, opts: &LoopOptions) -> FitResult {
    fit(
        obj,
        cache,
        &opts.base,
        &[REFITTED_BASE.to_vec()],
        FitOptions::local(0),
    )
}

fn report(obj: &Objective, name: &str, f: &FitResult, base_chi2: f64) {
    let s = analyse(obj, f);
    let k = f.specs.len();
    let n = s.n as f64;
    let phases: Vec<String> = s
        .phases
        .iter()
        .map(|p| {
            format!(
                "{:.2}/{:+.2}/{:.0}%",
                p.rms_percent,
                p.bias_percent,
                100.0 * p.chi2_share
            )
        })
        .collect();
    println!(
        "{name}: χ² {:.3} (base {:.3}, Δχ² {:.3}, ΔBIC {:.3}), RMS {:.2} %, phases (RMS/bias/share) {}, runs {} (P {:.4}), lag-1 {:.2}, slow {:.2}, structured {}; {} evaluations, {:.0} s; {}",
        f.chi2(),
        base_chi2,
        base_chi2 - f.chi2(),
        base_chi2 - f.chi2() - (k - 6) as f64 * n.ln(),
        s.rms_percent,
        phases.join(" "),
        s.runs,
        s.runs_p,
        s.lag1,
        s.slow_chi2,
        s.structured(),
        f.evaluations,
        f.seconds,
        f.termination
    );
    println!("  χ² at the end of each start: {:?}", f.start_chi2);
    let vals: Vec<String> = f
        .specs
        .iter()
        .zip(f.values())
        .map(|(p, v)| format!("{}={v:.6e}", p.key))
        .collect();
    println!("  {}", vals.join(", "));
    println!(
        "  error % {:?}",
        s.error_percent
            .iter()
            .map(|e| (e * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    );
}

/// The delay alone and the two two-parameter delayed purse strings.
fn delayed() -> Vec<Candidate> {
    vec![
        epimech::fit::purse_delay(),
        epimech::fit::purse_delay_ramp(),
        epimech::fit::purse_delay_relax(),
    ]
}

fn refit_from_the_refitted_base(cands: Vec<Candidate>, wide: bool) {
    let (obj, mut opts) = setup();
    if wide {
        // Three starts per side of off and a longer LM than the shipped loop's.
        opts.candidate_starts_per_side = 3;
        opts.candidate_fit = FitOptions::local(10).refreshing_every(3);
    }
    let cache = SimCache::reporting();
    let base = refitted_base(&obj, &cache, &opts);
    report(&obj, "base (session-14 refit)", &base, base.chi2());
    refit_and_report(&obj, &cache, &opts, &base, &cands);
}

/// Every candidate's refit from `base` as the shipped loop runs it (in parallel), each
/// checked nested and reported.
fn refit_and_report(
    obj: &Objective,
    cache: &SimCache,
    opts: &LoopOptions,
    base: &FitResult,
    cands: &[Candidate],
) {
    let starts = base_starts(obj, opts);
    let fits: Vec<FitResult> = cands
        .par_iter()
        .map(|c| {
            fit_candidate(
                obj,
                cache,
                base,
                &starts,
                c,
                opts.candidate_fit,
                opts.candidate_starts_per_side,
            )
            .fit
        })
        .collect();
    for (c, f) in cands.iter().zip(&fits) {
        assert!(f.chi2() <= base.chi2(), "{}: not nested", c.name);
        report(obj, &c.name, f, base.chi2());
    }
    println!("{} simulations", cache.count());
}

#[test]
#[ignore = "three candidate refits on the measured series (≈ 300 simulations): run by hand"]
fn delayed_purse_strings_from_the_refitted_base() {
    refit_from_the_refitted_base(delayed(), false);
}

#[test]
#[ignore = "three candidate refits with 3 starts per side and 10 LM steps (≈ 400 simulations): run by hand"]
fn delayed_purse_strings_wider_search() {
    refit_from_the_refitted_base(delayed(), true);
}

/// Orthonormal basis of the columns `cols` of `j`.
fn basis(j: &nalgebra::DMatrix<f64>, cols: &[usize]) -> nalgebra::DMatrix<f64> {
    j.select_columns(cols).qr().q()
}

fn gain(
    q: &nalgebra::DMatrix<f64>,
    r0: &nalgebra::DVector<f64>,
    d: &nalgebra::DVector<f64>,
) -> f64 {
    let out = |v: &nalgebra::DVector<f64>| v - q * (q.transpose() * v);
    let rb = out(r0);
    rb.norm_squared() - (&rb + out(d)).norm_squared()
}

#[test]
#[ignore = "the linearised alignment of the delay at the refitted base with γ_D free or held at its bound (≈ 12 simulations): run by hand"]
fn delay_alignment_with_the_bound_held() {
    use nalgebra::{DMatrix, DVector};
    let (obj, opts) = setup();
    let cache = SimCache::default();
    let base = refitted_base(&obj, &cache, &opts);
    let r0 = DVector::from_column_slice(&base.best.residuals);
    let j: &DMatrix<f64> = &base.jacobian_u;
    let grad = j.transpose() * &r0;
    for (s, g) in opts.base.iter().zip(grad.iter()) {
        println!("Jᵀr for {}: {g:+.4}", s.key);
    }
    let cand = epimech::fit::purse_delay();
    let p = &cand.params[0];
    let mut specs = opts.base.clone();
    specs.push(p.clone());
    let (_, hi) = p.u_bounds();
    let all: Vec<usize> = (0..6).collect();
    let held: Vec<usize> = (0..6).filter(|&i| i != 2).collect();
    // Central differences at a tenth of the loop's step (0.2 % in ln p): χ² is
    // ±1.3 at ±0.2 % of ε_w, +34 / +140 at −1 % / −2 % (base_chi2_near_the_refitted_base).
    let mut small = DMatrix::zeros(r0.len(), 6);
    for (i, s) in opts.base.iter().enumerate() {
        let h = 0.1 * s.fd_step();
        let shifted = |sign: f64| {
            let mut v = base.values().to_vec();
            v[i] = s.from_u(s.to_u(v[i]) + sign * h);
            DVector::from_column_slice(
                &epimech::fit::evaluate(&obj, &cache, &opts.base, &v).residuals,
            )
        };
        let col = (shifted(1.0) - shifted(-1.0)) / (2.0 * h);
        small.set_column(i, &col);
    }
    let gs = small.transpose() * &r0;
    println!("small-step central Jᵀr: {:?}", gs.as_slice());
    let j = &small;
    let (qa, qh) = (basis(j, &all), basis(j, &held));
    let (qf, qfh) = (
        basis(&base.jacobian_u, &all),
        basis(&base.jacobian_u, &held),
    );
    let out = |q: &DMatrix<f64>| (&r0 - q * (q.transpose() * &r0)).norm_squared();
    println!(
        "base residual after the linearised base refit: loop Jacobian γ_D free {:.3}, held {:.3}; small-step central γ_D free {:.3}, held {:.3} (χ² {:.3})",
        out(&qf),
        out(&qfh),
        out(&qa),
        out(&qh),
        r0.norm_squared()
    );
    // The linearised base refit's step in u with every column free (small-step Jacobian).
    let step = j.clone().svd(true, true).solve(&(-&r0), 1e-12).unwrap();
    println!("linearised base step in u: {:?}", step.as_slice());
    for k in [0.025, 0.05, 0.1, 0.25, 0.5, 0.75, 1.0] {
        let v = p.from_u(k * hi);
        let mut values = base.values().to_vec();
        values.push(v);
        let e = epimech::fit::evaluate(&obj, &cache, &specs, &values);
        let d = DVector::from_column_slice(&e.residuals) - &r0;
        println!(
            "delay {v:.1} s: χ² at the base {:.3}; linearised gain, loop Jacobian: γ_D free {:.3}, held {:.3}; small-step central: γ_D free {:.3}, held {:.3}",
            e.chi2(),
            gain(&qf, &r0, &d),
            gain(&qfh, &r0, &d),
            gain(&qa, &r0, &d),
            gain(&qh, &r0, &d)
        );
    }
}

#[test]
#[ignore = "χ² of the base along ε_w and along the linearised base step at the refitted base (≈ 15 simulations): run by hand"]
fn base_chi2_near_the_refitted_base() {
    let (obj, opts) = setup();
    let cache = SimCache::default();
    let at = |v: &[f64]| epimech::fit::evaluate(&obj, &cache, &opts.base, v).chi2();
    let b = REFITTED_BASE;
    println!("base {:.4}", at(&b));
    for du in [-0.02, -0.01, -0.005, -0.002, 0.002, 0.005, 0.01, 0.02] {
        let mut v = b.to_vec();
        v[4] *= f64::exp(du);
        println!("ε_w × e^{du:+}: χ² {:.4}", at(&v));
    }
}

/// The base parameters with a tenth of the loop's difference step (0.2 % in ln p, 0.72 s
/// of τ): χ² moves by 1.3 at ±0.2 % of ε_w and by +34 / +140 at −1 % / −2 %, so the loop's
/// 2 % forward difference of ε_w's column carries its curvature.
fn small_step_base(opts: &LoopOptions) -> Vec<epimech::fit::ParamSpec> {
    opts.base
        .iter()
        .map(|s| s.clone().with_step(0.1 * s.fd_step()))
        .collect()
}

#[test]
#[ignore = "the delay's refit and the base's own refit with a tenth of the difference step (≈ 200 simulations): run by hand"]
fn delay_refit_with_small_difference_steps() {
    let (obj, mut opts) = setup();
    opts.base = small_step_base(&opts);
    let cache = SimCache::reporting();
    let base = refitted_base(&obj, &cache, &opts);
    report(
        &obj,
        "base (session-14 refit, small-step Jacobian)",
        &base,
        base.chi2(),
    );
    let starts = base_starts(&obj, &opts);
    let (delay, refit) = rayon::join(
        || {
            fit_candidate(
                &obj,
                &cache,
                &base,
                &starts,
                &epimech::fit::purse_delay(),
                opts.candidate_fit,
                opts.candidate_starts_per_side,
            )
            .fit
        },
        || {
            fit(
                &obj,
                &cache,
                &opts.base,
                &[REFITTED_BASE.to_vec()],
                FitOptions::local(10),
            )
        },
    );
    report(&obj, "purse_delay (small steps)", &delay, base.chi2());
    report(
        &obj,
        "base refit (small steps, 10 LM steps)",
        &refit,
        base.chi2(),
    );
    assert!(delay.chi2() <= base.chi2());
    println!("{} simulations", cache.count());
}

/// The end point of `delay_refit_with_small_difference_steps`'s base refit (χ² 16.366,
/// at its 10-step limit): k_D, k_V, γ_D, γ_V, ε_w, τ.
const SMALL_STEP_BASE: [f64; 6] = [
    3.645830e-1,
    6.643849e-1,
    4.246805e-3,
    4.145023e-3,
    2.442071,
    -9.154219e1,
];

fn extended_library() -> Vec<Candidate> {
    let mut l = epimech::fit::shipped_library();
    l.push(epimech::fit::purse_delay_ramp());
    l.push(epimech::fit::purse_delay_relax());
    l
}

fn print_calibration(what: &str, c: &epimech::fit::Calibration, lib: &[Candidate]) {
    let shares: Vec<String> = lib
        .iter()
        .zip(&c.per_candidate_rate)
        .map(|(k, r)| format!("{} {:.1} %", k.name, 100.0 * r))
        .collect();
    println!(
        "calibration at {what}: threshold {:.3}, false-claim rate {:.1} % ({})",
        c.threshold,
        100.0 * c.false_claim_rate,
        shares.join(", ")
    );
}

#[test]
#[ignore = "the base refit with small difference steps continued, then the delayed purse strings from it, and the calibration with the two-parameter candidates (≈ 300 simulations): run by hand"]
fn delayed_purse_strings_from_the_small_step_base() {
    let (obj, mut opts) = setup();
    opts.base = small_step_base(&opts);
    let cache = SimCache::reporting();
    let lib = extended_library();
    let old = refitted_base(&obj, &cache, &opts);
    let cal = epimech::fit::calibrate(&obj, &cache, &old, &lib, 4000, 0.05, 0x5eed);
    print_calibration("the session-14 base (small-step Jacobian)", &cal, &lib);
    let base = fit(
        &obj,
        &cache,
        &opts.base,
        &[SMALL_STEP_BASE.to_vec()],
        FitOptions::local(15),
    );
    report(
        &obj,
        "base refit continued (small steps)",
        &base,
        old.chi2(),
    );
    let cal = epimech::fit::calibrate(&obj, &cache, &base, &lib, 4000, 0.05, 0x5eed);
    print_calibration("the small-step base", &cal, &lib);
    refit_and_report(&obj, &cache, &opts, &base, &delayed());
}

#[test]
#[ignore = "the shrinking purse string's refit from the small-step base with resolved steps, the calibration and detection limits (≈ 120 simulations): run by hand"]
fn shrinking_purse_string_from_the_resolved_base() {
    let (obj, mut opts) = setup();
    // The shipped candidate refit with resolved steps (not shipped, session 16).
    opts.candidate_fit = opts.candidate_fit.resolved(1.0);
    let cache = SimCache::reporting();
    let base = fit(
        &obj,
        &cache,
        &opts.base,
        &[SMALL_STEP_BASE.to_vec()],
        FitOptions::local(0).resolved(1.0),
    );
    report(
        &obj,
        "small-step base (resolved-step Jacobian)",
        &base,
        base.chi2(),
    );
    let cand = epimech::fit::purse_shrink();
    let mut lib = epimech::fit::shipped_library();
    lib.push(cand.clone());
    let cal = epimech::fit::calibrate(&obj, &cache, &base, &lib, 4000, 0.05, 0x5eed);
    print_calibration("the small-step base (resolved-step Jacobian)", &cal, &lib);
    for d in epimech::fit::detection_limits(&obj, &cache, &base, &lib, cal.threshold) {
        for s in &d.sides {
            println!("{}", s.line(&d.name));
        }
    }
    refit_and_report(&obj, &cache, &opts, &base, &[cand]);
}

/// Session 16's resolved base refit on the measured series (χ² 16.398, docs/DATA_LOOP.md
/// "Session 16" §1, to the 4 digits printed there): k_D, k_V, γ_D, γ_V, ε_w, τ.
const RESOLVED_BASE: [f64; 6] = [0.3454, 0.6311, 4.29e-3, 4.15e-3, 2.4408, -91.4];

/// The measured series' objective with the shrinking purse string measured against the
/// onset's area (`purse_string.shrink_reference = "onset"`): at β = 0 every run is the
/// base's, so its base χ² and Jacobian are the other objective's.
fn onset_objective(obj: &Objective) -> Objective {
    let config = obj
        .config
        .with_value(
            "purse_string.shrink_reference",
            toml::Value::String("onset".into()),
        )
        .unwrap();
    Objective::new(config, obj.data.clone(), obj.noise)
}

/// Which candidates the verdict's pairwise test tells `winner` apart from, among those
/// whose ΔBIC passes `threshold`.
fn pairwise_line(base: &ModelFit, winner: &ModelFit, others: &[ModelFit], threshold: f64) {
    let passes = |c: &ModelFit| base.bic - c.bic > threshold;
    let told: Vec<String> = others
        .iter()
        .filter(|o| o.name != winner.name && passes(o))
        .map(|o| {
            let (a, b) = epimech::fit::verdict::cox_pair(winner, o);
            let apart = epimech::fit::verdict::SHIPPED_PAIRWISE.tells_apart(winner, o);
            format!("{} (Cox z {a:.2} / {b:.2}, told apart {apart})", o.name)
        })
        .collect();
    println!(
        "{}: ΔBIC {:.3} (passes {}), residual structured {}; rivals that pass: [{}]",
        winner.name,
        base.bic - winner.bic,
        passes(winner),
        winner.stats.structured(),
        told.join("; ")
    );
}

#[test]
#[ignore = "the loop's stages from the resolved base (Jacobian, calibration, detection limits, the six shipped candidates, purse_shrink to convergence with either reference, the verdict; ≈ 700 simulations): run by hand"]
fn the_loop_from_the_resolved_base_with_both_shrinking_purse_strings() {
    let (obj, opts) = setup();
    let onset = onset_objective(&obj);
    let cache = SimCache::reporting();
    let fit0 = fit(
        &obj,
        &cache,
        &opts.base,
        &[RESOLVED_BASE.to_vec()],
        FitOptions::local(0).resolved(1.0),
    );
    report(
        &obj,
        "resolved base (resolved-step Jacobian)",
        &fit0,
        fit0.chi2(),
    );
    let base = ModelFit::new("base", &obj, fit0.clone(), 0.0);
    let shrink = epimech::fit::purse_shrink();
    let mut lib = epimech::fit::shipped_library();
    lib.push(shrink.clone());
    let cal = epimech::fit::calibrate(&obj, &cache, &fit0, &lib, 4000, 0.05, 0x5eed);
    print_calibration("the resolved base (ablation reference)", &cal, &lib);
    let cal_onset = epimech::fit::calibrate(&onset, &cache, &fit0, &lib, 4000, 0.05, 0x5eed);
    print_calibration("the resolved base (onset reference)", &cal_onset, &lib);
    for d in epimech::fit::detection_limits(&obj, &cache, &fit0, &lib, cal.threshold) {
        for s in &d.sides {
            println!("{}", s.line(&d.name));
        }
    }
    // The shrinking purse strings to convergence (a difference Jacobian every third
    // step, resolved steps, bound-aware, 20 steps), the six as the shipped loop refits
    // them; the longest jobs first.
    let converged = FitOptions::local(20)
        .resolved(1.0)
        .refreshing_every(3)
        .bound_aware();
    let starts = base_starts(&obj, &opts);
    let mut jobs: Vec<(&Objective, Candidate, FitOptions, String)> = vec![
        (
            &obj,
            shrink.clone(),
            converged,
            "purse_shrink (A(t_ab))".into(),
        ),
        (
            &onset,
            shrink.clone(),
            converged,
            "purse_shrink (onset)".into(),
        ),
    ];
    for c in epimech::fit::shipped_library() {
        let name = c.name.clone();
        jobs.push((&obj, c, opts.candidate_fit, name));
    }
    let fits: Vec<ModelFit> = jobs
        .par_iter()
        .map(|(o, c, fo, name)| {
            let mut m = fit_candidate(o, &cache, &fit0, &starts, c, *fo, 1);
            m.name = name.clone();
            assert!(m.fit.chi2() <= fit0.chi2(), "{name}: not nested");
            report(o, name, &m.fit, fit0.chi2());
            m
        })
        .collect();
    let (shrinks, six) = fits.split_at(2);
    for (s, c) in shrinks.iter().zip([cal.threshold, cal_onset.threshold]) {
        let mut all: Vec<ModelFit> = six.to_vec();
        all.push(s.clone());
        pairwise_line(&base, s, &all, c);
        println!(
            "  verdict with it in the library: {:?}",
            select(&base, &all, c)
        );
    }
    println!("{} simulations", cache.count());
}

/// Session 16's `purse_shrink` end point on the measured series (χ² 10.857 after 5 LM
/// steps, iteration limit; docs/DATA_LOOP.md "Session 16" §3, 3–4 digits): k_D, k_V, γ_D,
/// γ_V, ε_w, τ, β.
const SESSION_16_SHRINK: [f64; 7] = [0.254, 1.130, 3.25e-4, 6.36e-3, 2.058, -134.7, 0.231];

#[test]
#[ignore = "purse_shrink with either reference refitted to convergence from session 16's end point (≈ 300 simulations): run by hand"]
fn shrinking_purse_strings_from_session_16s_end_point() {
    let (obj, opts) = setup();
    let onset = onset_objective(&obj);
    let cache = SimCache::reporting();
    let base = evaluate(&obj, &cache, &opts.base, &RESOLVED_BASE);
    let mut specs = opts.base.clone();
    specs.extend(epimech::fit::purse_shrink().params);
    let converged = FitOptions::local(20)
        .resolved(1.0)
        .refreshing_every(3)
        .bound_aware();
    [
        (&obj, "purse_shrink (A(t_ab))"),
        (&onset, "purse_shrink (onset)"),
    ]
    .par_iter()
    .for_each(|(o, name)| {
        let at = evaluate(o, &cache, &specs, &SESSION_16_SHRINK).chi2();
        let f = fit(o, &cache, &specs, &[SESSION_16_SHRINK.to_vec()], converged);
        println!("{name}: χ² {at:.3} at session 16's end point");
        report(o, name, &f, base.chi2());
    });
    println!("{} simulations", cache.count());
}
