//! The data loop's decision table (docs/DATA_LOOP.md): every library effect at two
//! magnitudes, the cases outside the library, and what each effect leaves after the base
//! is refitted. Loop runs cost minutes each: all but the signature test are run by hand
//! (`-- --ignored`, one test per effect so that rows can be rerun alone).

#[path = "common/decision_table.rs"]
mod decision_table;
#[allow(dead_code)] // shared by the data-loop test binaries, each uses a part
#[path = "common/synthetic.rs"]
mod synthetic;

use decision_table::Table;
use epimech::data::Series;
use epimech::fit::selection::Verdict;
use epimech::fit::SimCache;
use epimech::fit::{evaluate, FitOptions, FitResult, Objective};
use nalgebra::{DMatrix, DVector};
use synthetic::*;

/// Every library effect at two magnitudes: the table of docs/DATA_LOOP.md. The lower
/// fluidisation factor is the smallest the design decides with [`TABLE_POWER`] (claimed
/// and within 30 %; session 11; until session 10 ×1.5, claimed in 0.856 of the design's
/// draws, docs/DATA_LOOP.md).
const TABLE: [(&str, f64); 10] = [
    ("purse_ramp", 120.0),
    ("purse_ramp", 600.0),
    ("drag", 100.0),
    ("drag", 1000.0),
    ("fluidisation", FLUIDISATION_AT_TABLE_POWER),
    ("fluidisation", 3.0),
    ("area_growth", 1e-4),
    ("area_growth", -1e-4),
    ("purse_relax", 3e-4),
    ("purse_relax", 1e-3),
];

/// Rows whose signature in A(t) the base parameters (γ_V, ε_w) absorb (the refitted
/// base leaves less than [`IDENTIFIABLE`]): growth of the cells' preferred area at
/// +1e-4 1/s. Until session 17, under the followed rim, both area rows were absorbed.
const ABSORBED: [(&str, f64); 1] = [("area_growth", 1e-4)];

/// Rows whose signature the base does not absorb, yet leaves below [`IDENTIFIABLE`]:
/// the shrinking area rate at −1e-4 1/s under the ghost rim (the default since session
/// 18). Shrinking cells pull the wound open against the far field's ghosts, which the
/// outline follows less than the cells (`tests/data_loop.rs::
/// the_area_rate_reaches_the_wound_through_what_the_rim_does_not_follow`), and the
/// opening is larger than the mirror closing of growth: session 18 measured refitted χ²
/// 10.49 here against 4.86 at +1e-4 (the row's magnitude beyond the loop's power-0.8
/// detection limit, −7.1e-5 1/s; its figure below the margin). Such a row must leave
/// more than every [`ABSORBED`] row and less than [`IDENTIFIABLE`];
/// `table_area_growth` asks the loop for it.
const SEEN: [(&str, f64); 1] = [("area_growth", -1e-4)];

/// Rows whose effect the series cannot tell from a rival candidate: the row passes when
/// the loop says so (`Ambiguous(effect, rival)`, the effect the better fit and recovered
/// within 30 %, Cox's pair not rejecting the rival), as `finds_drag` does. The shrinking
/// area rate and the purse string's relaxation both slow the late closure (session 18,
/// ghost rim: at −1e-4 seed 107 ΔBIC 14.3 against 12.8; at −2e-4, `finds_area_shrinkage`,
/// 85.8 against 82.0, told apart).
const RIVALS: [((&str, f64), &str); 1] = [(("area_growth", -1e-4), "purse_relax")];

/// χ² (in the tests' noise units) below which what an effect leaves after the base is
/// refitted cannot be told from noise reliably: ln n for the extra parameter, the
/// calibrated threshold (≈ 2) and a margin of a few σ of a χ² fluctuation.
const IDENTIFIABLE: f64 = 25.0;

/// The noise draw of seed `seed` on the clean series `clean` along the signature the
/// base fit `refit` leaves there: (z, |s|), s the weighted residual with the base
/// Jacobian projected out (weights of the noisy series, as its fit has them) and z the
/// weighted noise's component on s/|s|. Under the noise model z ~ N(0, 1); since the
/// noisy residual is s − e, a draw with z > 0 cancels that much of the signature, and a
/// refit of the effect finds about (1 − z/|s|) of its size where the signature grows in
/// proportion to it.
fn noise_along_signature(clean: &Series, refit: &FitResult, seed: u64) -> (f64, f64) {
    let data = noisy(clean, seed, exact);
    let sigma = Objective::new(base_config(), data.clone(), NOISE).sigma;
    let clean_sigma = Objective::new(base_config(), clean.clone(), NOISE).sigma;
    let n = clean.values.len() - 1;
    let frame = |i: usize, y: &[f64]| {
        refit.best.prediction[i + 1].map_or(0.0, |p| (p - y[i + 1]) / sigma[i + 1])
    };
    let r = DVector::from_fn(n, |i, _| frame(i, &clean.values));
    let e = DVector::from_fn(n, |i, _| {
        (data.values[i + 1] - clean.values[i + 1]) / sigma[i + 1]
    });
    let j = DMatrix::from_fn(n, refit.jacobian_u.ncols(), |i, c| {
        refit.jacobian_u[(i, c)] * clean_sigma[i + 1] / sigma[i + 1]
    });
    // The columns' span only: a parameter without effect here absorbs nothing.
    let svd = j.svd(true, false);
    let cut = 1e-10 * svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&c| svd.singular_values[c] > cut)
        .collect();
    let q = svd.u.expect("requested U").select_columns(&keep);
    let s = &r - &q * (q.transpose() * &r);
    let norm = s.norm();
    ((s.dot(&e)) / norm, norm)
}

/// Why an effect is or is not found, before any noise: on the noise-free series of each
/// magnitude of [`TABLE`], the χ² of the base held at the truth's parameters (the
/// effect's size) and of the base refitted to it (what the base cannot absorb: the
/// effect's signature). The identifiable rows must leave at least [`IDENTIFIABLE`]; the
/// [`ABSORBED`] row (area rate +1e-4) is asserted to be absorbed, and the [`SEEN`] row
/// (area rate −1e-4, under the ghost rim) to leave more than it and less than the margin
/// (a change of the model that moves a row out of its class fails here, and its table
/// row should then be run). Each line also gives the table row's noise draw along that
/// signature ([`noise_along_signature`], no simulation): how much of the signature the
/// row's draw cancels; a refit of the effect then removes about (|s| − z)² (session 18,
/// area −1e-4: (3.24 + 1.06)² = 18.5, the loop's run removed 18.0).
#[test]
fn effect_signatures_left_by_the_base() {
    let specs = &options().base;
    let mut wrong = Vec::new();
    let mut left = Vec::new();
    for (k, &(name, value)) in TABLE.iter().enumerate() {
        let data = synthetic_clean(&with_effect(name, value));
        let obj = Objective::new(base_config(), data, NOISE);
        let cache = SimCache::default();
        let truth: Vec<f64> = specs
            .iter()
            .map(|s| s.read(&truth_config()).unwrap())
            .collect();
        let held = evaluate(&obj, &cache, specs, &truth).chi2();
        let refit = epimech::fit::fit(&obj, &cache, specs, &[truth], FitOptions::local(15));
        let (z, norm) = noise_along_signature(&obj.data, &refit, 100 + k as u64);
        let line = format!(
            "{name} {value:e}: held base χ² {held:.1}, refitted base χ² {:.2} at {:?}; the \
             row's noise draw (seed {}) along the signature: z {z:+.2} of |s| {norm:.2}",
            refit.chi2(),
            refit.values(),
            100 + k
        );
        eprintln!("{line}");
        let below = ABSORBED.contains(&(name, value)) || SEEN.contains(&(name, value));
        if held < 4.0 * IDENTIFIABLE || below != (refit.chi2() < IDENTIFIABLE) {
            wrong.push(line.clone());
        }
        left.push(((name, value), refit.chi2(), line));
    }
    let absorbed = left
        .iter()
        .filter(|r| ABSORBED.contains(&r.0))
        .map(|r| r.1)
        .fold(0.0, f64::max);
    for (_, chi2, line) in left.iter().filter(|r| SEEN.contains(&r.0)) {
        if *chi2 <= absorbed {
            wrong.push(format!(
                "{line}: not above the absorbed rows' {absorbed:.2}"
            ));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// A measurement distortion outside the library: a focus drift that modulates the
/// segmented area by ±4 % with a period of 4 min.
fn focus_drift(t: f64, v: f64) -> f64 {
    v * (1.0 + 0.04 * (std::f64::consts::TAU * t / 240.0).sin())
}

/// Rows of the table of docs/DATA_LOOP.md for the library: the effect `name` at both of
/// its magnitudes in [`TABLE`], noise seeds 100 + the row's index (as when the table was
/// one test). An effect must be claimed and recovered within 30 %, unless the loop itself
/// reports its magnitude below what the series can show (`Diagnosis::detection`, session
/// 7: the area rate at ±1e-4 1/s under the followed rim; under the ghost, session 18,
/// +1e-4 only); then nothing may be claimed. A row of [`RIVALS`] also passes when the
/// loop says it cannot tell the effect from its rival (never a claim of the rival). The
/// loop's limit counts only at a base fit whose run reaches every frame: at a run that
/// stops early the effect may act only where the run does not reach (session 9: on
/// purse ramp 600 s the base run reaches the rim at 255 s, and the ramp's signature
/// there is 0 at every magnitude).
fn table_rows(name: &str) {
    let mut table = Table::default();
    for (k, &(row, value)) in TABLE.iter().enumerate().filter(|(_, r)| r.0 == name) {
        let label = format!("{row} {value:e}");
        let d = run(&with_effect(row, value), 100 + k as u64, &label, exact);
        let rival = RIVALS.iter().find(|r| r.0 == (row, value)).map(|r| r.1);
        let found = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match rival {
            Some(rival) => assert_found_or_cannot_tell(&d, row, value, &label, rival),
            None => assert_found(&d, row, value),
        }))
        .is_ok();
        let e = effect(row);
        let unseen = d
            .detection
            .iter()
            .find(|l| l.name == row)
            .is_some_and(|l| !l.detects(e.off, value))
            && d.base.fit.best.prediction.iter().all(Option::is_some);
        eprintln!("{label}: detection {:?}", d.detection);
        let ok = found || (unseen && !matches!(d.verdict, Verdict::Explained(_)));
        let fitted = d
            .chosen()
            .and_then(|c| c.fit.value(effect(row).key))
            .map_or("–".into(), |v| format!("{v:.3e}"));
        table.add(&label, &d, ok, fitted);
    }
    table.finish();
}

#[test]
#[ignore = "2 loop runs of ≈ 300–600 simulations each: figures in docs/DATA_LOOP.md"]
fn table_purse_ramp() {
    table_rows("purse_ramp");
}

#[test]
#[ignore = "2 loop runs of ≈ 300–600 simulations each: figures in docs/DATA_LOOP.md"]
fn table_drag() {
    table_rows("drag");
}

#[test]
#[ignore = "2 loop runs of ≈ 300–600 simulations each; passes on the fixed wound edge (session 15: ×2.125 at seed 104 claimed at 1.817, −14.5 %; on the buggy edge, session 11, 1.786, −30.1 %): figures in docs/DATA_LOOP.md"]
fn table_fluidisation() {
    table_rows("fluidisation");
}

#[test]
#[ignore = "2 loop runs of ≈ 330 simulations each (session 18, ghost rim: +1e-4 NoneNeeded, below the loop's limit +2.0e-4; −1e-4 Ambiguous(area, relaxation), area −1.249e-4, +24.9 %): figures in docs/DATA_LOOP.md"]
fn table_area_growth() {
    table_rows("area_growth");
}

#[test]
#[ignore = "2 loop runs of ≈ 300–600 simulations each: figures in docs/DATA_LOOP.md"]
fn table_purse_relax() {
    table_rows("purse_relax");
}

/// The rest of the table: no effect, and two cases outside the library (the focus drift
/// above, and a mechanism the library lacks: a larger wound, radius 2.6 instead of 1.5).
/// No claim on any of them.
#[test]
#[ignore = "3 loop runs beyond the CI set: figures in docs/DATA_LOOP.md"]
fn no_claim_outside_the_library() {
    let mut table = Table::default();
    let mut wide = truth_config();
    wide.wound.radius = 2.6;
    for (label, truth, measure) in [
        (
            "focus drift ±4 % (measurement)",
            truth_config(),
            focus_drift as fn(f64, f64) -> f64,
        ),
        ("larger wound (mechanism)", wide, exact),
        ("no effect", truth_config(), exact),
    ] {
        let d = run(&truth, 200 + label.len() as u64, label, measure);
        let ok = !matches!(d.verdict, Verdict::Explained(_));
        table.add(label, &d, ok, "–".into());
    }
    table.finish();
}
