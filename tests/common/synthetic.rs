//! Synthetic series for the data-loop tests (tests/data_loop*.rs): the loop's tissue and
//! truth, the library's effects, seeded noise through a CSV file, and the loop run with
//! the assertions every run must pass. Each test binary uses a part of it.

use epimech::config::Config;
use epimech::data::Series;
use epimech::fit::selection::{diagnose, Diagnosis, LoopOptions, Verdict};
use epimech::fit::{library, simulate, FitOptions, NoiseModel, ParamSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Box–Muller, so that no distribution crate is needed.
pub fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// 20 min after ablation: recoil, the purse string's onset at 4 min and 16 min of closure.
pub const HORIZON: f64 = 1200.0;

pub const NOISE: NoiseModel = NoiseModel {
    relative: 0.01,
    floor: 0.005,
};

pub fn base_config() -> Config {
    let mut c = Config::default();
    c.tissue.rings = 4;
    // The loop tests fit ε_w and γ_V only; k_V is the truth's.
    c.material.k_v = 2.5;
    c.remodel.delta = 1.49;
    c.protocol.closure_dt = 15.0;
    c.protocol.t_end = HORIZON + 60.0;
    c.output.data_file = None;
    c
}

/// A truth whose base parameters differ from the fit's start (Table 1).
pub fn truth_config() -> Config {
    let mut c = base_config();
    c.purse_string.eps_w = 2.1;
    c.material.gamma_v = 0.005;
    c.material.k_v = 2.5;
    c
}

pub fn base_specs() -> Vec<ParamSpec> {
    vec![
        ParamSpec::log("material.k_v", 0.5, 8.0, "vertex stiffness"),
        ParamSpec::log("material.gamma_v", 1e-3, 3e-2, "vertex remodelling rate"),
        ParamSpec::log("purse_string.eps_w", 1.2, 5.0, "purse-string contractility"),
    ]
}

/// The loop tests' options: two base parameters (γ_V, ε_w; k_V is the truth's). Candidate
/// refits use secant Jacobians between difference ones (every third step) and one
/// screened start besides off, the best of 3 points per side of off (session 7: with 2,
/// drag 1000's refit ended in a local optimum at 254, docs/DATA_LOOP.md).
pub fn options() -> LoopOptions {
    with_base(base_specs()[1..].to_vec())
}

pub fn with_base(base: Vec<ParamSpec>) -> LoopOptions {
    LoopOptions {
        rings: 4,
        closure_dt: None,
        start_factors: vec![vec![1.0; base.len()]],
        base,
        base_fit: FitOptions {
            space_filling: 8,
            refine_best: 3,
            polish: true,
            ..FitOptions::local(12)
        },
        candidate_fit: FitOptions::local(12).refreshing_every(3),
        candidate_starts_per_side: 3,
        // The candidates' options, as every table figure was measured with; the base
        // fit above is already item 1's converged one.
        base_refit: FitOptions::local(12).refreshing_every(3),
        noise: NOISE,
        replicates: 4000,
        false_claim_rate: 0.05,
        candidates: library(),
    }
}

/// The noise-free series of `truth`: A(t)/A(t_ab) every 30 s to the horizon.
pub fn synthetic_clean(truth: &Config) -> Series {
    let t = simulate(truth).expect("truth simulates");
    // A stop after the last frame (the wound reaching the patch's rim in the margin
    // beyond the horizon) leaves the series whole.
    assert!(
        t.failure.is_none() || t.times_s.last().is_some_and(|&l| l >= HORIZON),
        "truth run failed: {:?}",
        t.failure
    );
    assert!(t.closed_at.is_none(), "the truth closes inside the window");
    let frames = (HORIZON / 30.0).round() as usize;
    let times: Vec<f64> = (0..=frames).map(|k| 30.0 * k as f64).collect();
    let values = t
        .observe(&times, 0.0)
        .into_iter()
        .map(|v| v.expect("truth reaches the last frame"))
        .collect();
    Series {
        times_s: times,
        values,
        std: None,
        source: "synthetic".into(),
    }
}

/// Simulates `truth`, samples it every 30 s to the horizon, distorts it by `measure`,
/// adds noise, writes and reads back.
pub fn synthetic(truth: &Config, seed: u64, name: &str, measure: fn(f64, f64) -> f64) -> Series {
    let s = noisy(&synthetic_clean(truth), seed, measure);
    let dir = std::env::temp_dir().join(format!("epimech_data_loop_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.csv"));
    s.write(&path).unwrap();
    Series::read(&path).unwrap()
}

/// The clean series distorted by `measure`, with the noise draw of `seed` (every frame
/// but the first, the reference).
pub fn noisy(clean: &Series, seed: u64, measure: fn(f64, f64) -> f64) -> Series {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let values: Vec<f64> = clean
        .values
        .iter()
        .zip(&clean.times_s)
        .enumerate()
        .map(|(i, (&v, &time))| {
            let v = measure(time, v);
            if i == 0 {
                v
            } else {
                (v + NOISE.sigma(v) * gaussian(&mut rng)).max(0.0)
            }
        })
        .collect();
    Series {
        values,
        ..clean.clone()
    }
}

pub fn exact(_: f64, v: f64) -> f64 {
    v
}

/// Runs the loop and checks what must hold on every series: each candidate's χ² is at
/// most the base's (nested, refit from the base optimum with the effect off).
pub fn run(truth: &Config, seed: u64, name: &str, measure: fn(f64, f64) -> f64) -> Diagnosis {
    let data = synthetic(truth, seed, name, measure);
    let d = diagnose(&data, &base_config(), &options());
    eprintln!(
        "{name}: base χ²={:.2} (n={}) runs z={:.2} lag1={:.2} slow χ²={:.2} [{} evaluations, {:.1} s]; \
         threshold {:.2}; {}",
        d.base.fit.chi2(),
        d.base.stats.n,
        d.base.stats.runs_z,
        d.base.stats.lag1,
        d.base.stats.slow_chi2,
        d.base.fit.evaluations,
        d.base.fit.seconds,
        d.calibration.threshold,
        d.candidates
            .iter()
            .enumerate()
            .map(|(i, c)| format!(
                "{} ΔBIC={:.1} {:.3e} (σ_u {:.2}, {}; residual χ² {:.2}, runs z {:.2}, \
                 lag1 {:.2}, slow χ² {:.2})",
                c.name,
                d.delta_bic(i),
                c.fit.values()[d.base.k],
                c.ident.sigma_u[d.base.k],
                c.fit.termination,
                c.stats.chi2,
                c.stats.runs_z,
                c.stats.lag1,
                c.stats.slow_chi2
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    eprintln!(
        "{name}: verdict {:?}, {} simulations, {:.1} s",
        d.verdict, d.simulations, d.wall_seconds
    );
    for c in &d.candidates {
        assert!(
            c.fit.chi2() <= d.base.fit.chi2(),
            "{name}: {} χ² {} above the base's {}",
            c.name,
            c.fit.chi2(),
            d.base.fit.chi2()
        );
    }
    d
}

/// The power the decision table's magnitudes are chosen for (tests/data_loop_table.rs):
/// the share of noise draws in which the design claims the effect
/// (tests/data_loop_design.rs).
pub const TABLE_POWER: f64 = 0.95;

/// The fluidisation factor of the table's lower row: the smallest on a grid of
/// [`FLUIDISATION_STEP`] that the design claims and recovers within 30 % in
/// [`TABLE_POWER`] of its draws (`table_fluidisation_has_the_stated_power`; session 11:
/// ×2 0.946, ×2.125 0.9525).
pub const FLUIDISATION_AT_TABLE_POWER: f64 = 2.125;

/// The grid on which that factor was searched (docs/DATA_LOOP.md, session 11).
pub const FLUIDISATION_STEP: f64 = 0.125;

/// One library effect: its key, how it is set, and its magnitude (distance from off).
pub struct Effect {
    pub name: &'static str,
    pub key: &'static str,
    pub off: f64,
}

pub const EFFECTS: [Effect; 5] = [
    Effect {
        name: "purse_ramp",
        key: "purse_string.ramp_time",
        off: 0.0,
    },
    Effect {
        name: "drag",
        key: "effects.drag",
        off: 0.0,
    },
    Effect {
        name: "fluidisation",
        key: "effects.fluidisation",
        off: 1.0,
    },
    Effect {
        name: "area_growth",
        key: "effects.area_rate",
        off: 0.0,
    },
    Effect {
        name: "purse_relax",
        key: "purse_string.relax_rate",
        off: 0.0,
    },
];

pub fn effect(name: &str) -> &'static Effect {
    EFFECTS
        .iter()
        .find(|e| e.name == name)
        .expect("a library effect")
}

pub fn with_effect(name: &str, value: f64) -> Config {
    let e = effect(name);
    let c = truth_config();
    c.with_values(&[(e.key.to_owned(), toml::Value::Float(value))])
        .unwrap()
}

/// The loop must claim `name` ("explained") and recover its magnitude within 30 %.
pub fn assert_found(d: &Diagnosis, name: &str, truth: f64) {
    let e = effect(name);
    let chosen = d
        .chosen()
        .unwrap_or_else(|| panic!("{name}: nothing chosen: {:?}", d.verdict));
    assert_eq!(chosen.name, name, "{:?}", d.verdict);
    assert!(
        matches!(d.verdict, Verdict::Explained(_)),
        "{:?}",
        d.verdict
    );
    let got = chosen.fit.value(e.key).unwrap() - e.off;
    let want = truth - e.off;
    assert!(
        ((got - want) / want).abs() <= 0.3,
        "{}: fitted magnitude {got}, truth {want}",
        e.key
    );
}

/// The loop on a series with the effect `name` at `value` (noise seed `seed`) claims it
/// and recovers its magnitude.
pub fn finds(name: &str, value: f64, seed: u64, label: &str) {
    let d = run(&with_effect(name, value), seed, label, exact);
    assert_found(&d, name, value);
}

/// The loop on a series with `name` at `value` either claims it (recovered within 30 %)
/// or, when the data do not tell it from `rival`, says so ([`assert_found_or_cannot_tell`]).
pub fn finds_or_cannot_tell(name: &str, value: f64, seed: u64, label: &str, rival: &str) {
    let d = run(&with_effect(name, value), seed, label, exact);
    assert_found_or_cannot_tell(&d, name, value, label, rival);
}

/// The diagnosis `d` of a series with `name` at `value` either claims it (recovered
/// within 30 %) or, when the data do not tell it from `rival`, says so:
/// `Ambiguous(name, rival)` with `name` the better fit, recovered within 30 %, and Cox's
/// pair not rejecting the rival at the loop's 2.5 % (the verdict's own reason, printed
/// with its z). Never a claim of the rival or of anything else.
pub fn assert_found_or_cannot_tell(
    d: &Diagnosis,
    name: &str,
    value: f64,
    label: &str,
    rival: &str,
) {
    use epimech::fit::verdict::{cox_pair, NORMAL_975};
    let index = |n: &str| d.candidates.iter().position(|c| c.name == n).unwrap();
    let (w, r) = (index(name), index(rival));
    if let Verdict::Ambiguous(a, b) = d.verdict {
        assert_eq!((a, b), (w, r), "{:?}", d.verdict);
        let (against_rival, against_winner) = cox_pair(&d.candidates[w], &d.candidates[r]);
        eprintln!("{label}: Cox's pair: z against {rival} {against_rival:.2}, against {name} {against_winner:.2}");
        assert!(against_rival <= NORMAL_975 || against_winner > NORMAL_975);
        let e = effect(name);
        let got = d.candidates[w].fit.value(e.key).unwrap() - e.off;
        let want = value - e.off;
        assert!(
            ((got - want) / want).abs() <= 0.3,
            "{}: {got} against {want}",
            e.key
        );
    } else {
        assert_found(d, name, value);
    }
}

pub fn assert_no_claim(d: &Diagnosis, name: &str) {
    assert!(
        !matches!(d.verdict, Verdict::Explained(_)),
        "{name}: claimed {:?}",
        d.verdict
    );
}
