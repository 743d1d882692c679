//! What the data loop's design can decide (docs/DATA_LOOP.md, "Session 6"): the loop is
//! run once on the noise-free series of an effect, and `epimech::fit::power` draws its
//! verdict on noise replicates in the linearised model of every fit. The noise-free run
//! gives each model's signature (what it cannot absorb of the effect: χ² of its fit to
//! the clean series) and the replicates the rates of every verdict; a miss on a noisy
//! series is then bad luck (high rate of the right claim), a weak design (a signature
//! that is small against the noise) or a rival that mimics the effect (its signature
//! small against the true one's).
//!
//! One loop run per magnitude (≈ 300–600 simulations): run by hand, `-- --ignored`.

#[allow(dead_code)] // the table itself is tests/data_loop_table.rs
#[path = "common/decision_table.rs"]
mod decision_table;
#[allow(dead_code)] // shared by the data-loop test binaries, each uses a part
#[path = "common/synthetic.rs"]
mod synthetic;

use decision_table::verdict_text;
use epimech::fit::selection::{diagnose, Diagnosis, ModelFit, Verdict};
use epimech::fit::verdict::{select_with, Pairwise};
use epimech::fit::{verdict_rates, verdict_rates_under, VerdictRates};
use synthetic::*;

/// Noise replicates per noise-free run: the rates to about ±1 %.
const REPLICATES: usize = 2000;

/// The share of replicates in which the loop must claim the true effect for the design
/// to count as deciding it (the power conventionally asked of a test).
const POWER: f64 = 0.8;

fn rates_text(d: &Diagnosis, rates: &VerdictRates) -> String {
    rates
        .verdicts
        .iter()
        .map(|(v, r)| format!("{} {:.3}", verdict_text(d, v), r))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The rule of sessions 5 and 6: Vuong's test for condition (iv) in place of the loop's
/// Cox pair (`epimech::fit::verdict`).
fn vuong_rule(base: &ModelFit, candidates: &[ModelFit], threshold: f64) -> Verdict {
    select_with(base, candidates, threshold, Pairwise::Vuong)
}

/// The noise-free loop run on the clean series of `truth`, printed as a row of
/// docs/DATA_LOOP.md: base χ² (the base's signature), each candidate's χ² on the clean
/// series (its signature) and mean Δχ² over the replicates, threshold, share of
/// replicates with a structured base residual, and the verdict rates under the loop's
/// rule (returned) and under Vuong's test.
fn design_run(label: &str, truth: &epimech::config::Config) -> (Diagnosis, VerdictRates) {
    let data = synthetic_clean(truth);
    let d = diagnose(&data, &base_config(), &options());
    let rates = verdict_rates(&d, REPLICATES, 0xd5);
    let vuong = verdict_rates_under(&d, REPLICATES, 0xd5, &vuong_rule);
    let signatures = d
        .candidates
        .iter()
        .zip(&rates.mean_delta_chi2)
        .map(|(c, m)| {
            format!(
                "{} {:.1} at {:.3e} (Δχ² {:.1})",
                c.name,
                c.fit.chi2(),
                c.fit.values()[d.base.k],
                m
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    eprintln!(
        "| {label} | {:.1} | {signatures} | {:.2} | {:.3} | loop (Cox pair, 2.5 %): {} | Vuong: \
         {} | {} simulations |",
        d.base.fit.chi2(),
        d.calibration.threshold,
        rates.base_structured,
        rates_text(&d, &rates),
        rates_text(&d, &vuong),
        d.simulations
    );
    (d, rates)
}

/// One library row under the loop's rule: the share of replicates that claim the true
/// effect `name`, the share that claim it with the linearised refit's magnitude within
/// 30 % of the truth's (a table row's two conditions), and the fitted magnitude's
/// relative error on the clean series.
fn design_row(name: &str, value: f64) -> (f64, f64, f64) {
    let (d, rates) = design_run(&format!("{name} {value:e}"), &with_effect(name, value));
    let truth = d
        .candidates
        .iter()
        .position(|c| c.name == name)
        .expect("a library effect");
    let e = effect(name);
    let fitted = d.candidates[truth].fit.value(e.key).unwrap();
    let claimed = |v: &Verdict| *v == Verdict::Explained(truth);
    let close = |v: f64| ((v - value) / (value - e.off)).abs() <= 0.3;
    (
        rates.rate(claimed),
        rates.rate_with_value(claimed, truth, close),
        (fitted - value) / (value - e.off),
    )
}

/// Rows that the design must decide: the true effect claimed in at least [`POWER`] of
/// the replicates under the loop's rule and recovered within 30 % on the clean series.
fn decided(rows: &[(&str, f64)]) {
    let mut weak = Vec::new();
    for &(name, value) in rows {
        let (claimed, _, error) = design_row(name, value);
        if claimed < POWER || error.abs() > 0.3 {
            weak.push(format!(
                "{name} {value:e}: claimed {claimed:.3}, error {error:+.2}"
            ));
        }
    }
    assert!(weak.is_empty(), "{weak:#?}");
}

/// Drag 300 is decided. Drag 100 and 1000 are recovered on the clean series (session 7:
/// the drag refit's finer screening reaches 1000 instead of session 6's local optimum at
/// 254) and claimed in about 0.7 of the replicates: an early purse ramp (57 s, 82 s)
/// reproduces their clean curves to χ² 6.6 and 6.9, which the pairwise test at 2.5 % per
/// side resolves in 71 % and 75 % of draws (0.80 and 0.83 at 5 % per side, at the price
/// of mimic claims outside the library; session 9, on session 8's model: drag 100 / 300 /
/// 1000 claimed in 0.644 / 0.886 / 0.877, ramps of 52 / 92 / 67 s at χ² 5.7 / 10.8 /
/// 10.9). What may not happen: the ramp claimed for drag in more than 5 % of draws.
#[test]
#[ignore = "3 noise-free loop runs: figures in docs/DATA_LOOP.md"]
fn design_decides_drag() {
    decided(&[("drag", 300.0)]);
    let mut weak = Vec::new();
    for value in [100.0, 1000.0] {
        let (d, rates) = design_run(&format!("drag {value:e}"), &with_effect("drag", value));
        let idx = |name: &str| d.candidates.iter().position(|c| c.name == name).unwrap();
        let (drag, ramp) = (idx("drag"), idx("purse_ramp"));
        let claimed = rates.rate(|v| *v == Verdict::Explained(drag));
        let wrong = rates.rate(|v| *v == Verdict::Explained(ramp));
        let fitted = d.candidates[drag].fit.value(effect("drag").key).unwrap();
        if claimed < 0.6 || wrong > 0.05 || ((fitted - value) / value).abs() > 0.3 {
            weak.push(format!(
                "drag {value}: claimed {claimed}, ramp {wrong}, fitted {fitted}"
            ));
        }
    }
    assert!(weak.is_empty(), "{weak:#?}");
}

/// Fluidisation ×1.5, ×2 and ×3 are decided: ×1.5 (its signature χ² 33.9 over 40 frames
/// after the base refit) since session 7, when the slow-mode test lets the base
/// residual count as structured in 91 % of draws instead of 78 % and the Cox pair tells
/// it from relaxation (docs/DATA_LOOP.md).
#[test]
#[ignore = "3 noise-free loop runs: figures in docs/DATA_LOOP.md"]
fn design_decides_fluidisation() {
    decided(&[
        ("fluidisation", 1.5),
        ("fluidisation", 2.0),
        ("fluidisation", 3.0),
    ]);
}

/// The decision table's lower fluidisation factor passes its row with the table's
/// stated power: the design claims it *and* its linearised refit recovers it within 30 %
/// (the row's two conditions) in at least [`TABLE_POWER`] of the draws. A table row is
/// one noise draw; at a magnitude claimed in 0.856 of draws (×1.5, session 10) one row
/// in seven fails by construction, so the table tests magnitudes the loop decides with
/// the power it states. The factor is the smallest on a grid of [`FLUIDISATION_STEP`]
/// that reaches it; the step below is printed (docs/DATA_LOOP.md, session 11: claimed
/// and within 30 % in 0.9295 / 0.946 / 0.9525 / 0.959 at ×1.875 / 2 / 2.125 / 2.25; the
/// claim alone reaches 0.95 at ×1.75, 0.974, and stays below ≈ 0.98 at any factor, so
/// 0.99 is out of reach).
#[test]
#[ignore = "2 noise-free loop runs: figures in docs/DATA_LOOP.md"]
fn table_fluidisation_has_the_stated_power() {
    let rows = [
        FLUIDISATION_AT_TABLE_POWER,
        FLUIDISATION_AT_TABLE_POWER - FLUIDISATION_STEP,
    ];
    let rates: Vec<(f64, f64)> = rows
        .iter()
        .map(|&value| {
            let (claimed, passed, _) = design_row("fluidisation", value);
            (claimed, passed)
        })
        .collect();
    for (value, (claimed, passed)) in rows.iter().zip(&rates) {
        eprintln!("fluidisation ×{value}: claimed {claimed:.4}, claimed within 30 % {passed:.4}");
    }
    let (_, passed) = rates[0];
    assert!(
        passed >= TABLE_POWER,
        "×{FLUIDISATION_AT_TABLE_POWER}: claimed within 30 % in {passed}"
    );
}

/// Fluidisation ×2 confined to the wound edge (decay length 0.5 cell sizes where the
/// candidate's is the configuration's 2): the one-parameter candidate must still be
/// claimed in at least [`POWER`] of the draws (a two-parameter candidate, factor and
/// length, is needed if not). The factor is not asked to match: with another length
/// the same effect has another factor at the edge's mean. Session 9: claimed in 94 %,
/// at factor 3.73 leaving χ² 0.6 over 40 frames on the clean series: A(t) sees one
/// combination of factor and length, so a fitted length would be a ridge, not a
/// parameter (docs/DATA_LOOP.md).
#[test]
#[ignore = "1 noise-free loop run: figures in docs/DATA_LOOP.md"]
fn design_decides_fluidisation_of_another_length() {
    let mut truth = with_effect("fluidisation", 2.0);
    truth.effects.fluidisation_length = 0.5;
    let (d, rates) = design_run("fluidisation ×2, length 0.5", &truth);
    let fluid = d
        .candidates
        .iter()
        .position(|c| c.name == "fluidisation")
        .expect("a library effect");
    let claimed = rates.rate(|v| *v == Verdict::Explained(fluid));
    assert!(claimed >= POWER, "claimed {claimed}: {:?}", rates.verdicts);
}

/// Without any effect the loop may claim something in at most 5 % of the replicates, the
/// rate its threshold is set for. Outside the library (a larger wound, radius 2.6: a
/// mechanism no effect makes) a claim is a false one unless the claimed effect
/// reproduces the series to within the noise (its χ² on the clean series at most the
/// frames' number, the χ² of noise alone): then no rule can refute it on this design,
/// and its claims are counted, not forbidden.
#[test]
#[ignore = "2 noise-free loop runs: figures in docs/DATA_LOOP.md"]
fn design_claims_nothing_outside_the_library() {
    let mut wide = truth_config();
    wide.wound.radius = 2.6;
    let mut wrong = Vec::new();
    for (label, truth) in [("larger wound", wide), ("no effect", truth_config())] {
        let (d, rates) = design_run(label, &truth);
        let n = d.base.stats.n as f64;
        for (v, r) in &rates.verdicts {
            let Verdict::Explained(i) = v else { continue };
            let mimic = d.candidates[*i].fit.chi2() <= n && label != "no effect";
            if !mimic && *r > 0.01 {
                wrong.push(format!(
                    "{label}: {} claimed in {r:.3}",
                    d.candidates[*i].name
                ));
            }
        }
        let claims = rates.rate(|v| matches!(v, Verdict::Explained(_)));
        if label == "no effect" && claims > 0.05 {
            wrong.push(format!("{label}: claims in {claims:.3}"));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}
