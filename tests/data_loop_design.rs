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
use epimech::fit::selection::{diagnose, select, Diagnosis, ModelFit, Verdict};
use epimech::fit::verdict::told_apart;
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

/// The loop's rule with Cox's pair of tests for its condition (iv) in place of Vuong's
/// (`epimech::fit::verdict`): what the data can decide with a pairwise test calibrated
/// under each of the two candidates.
fn cox_rule(base: &ModelFit, candidates: &[ModelFit], threshold: f64) -> Verdict {
    match select(base, candidates, threshold) {
        // Conditions (i)–(iii) hold for the best candidate i: (iv) by the Cox pair.
        Verdict::Explained(i) | Verdict::Ambiguous(i, _) => {
            let mut rivals: Vec<(usize, &ModelFit)> = candidates
                .iter()
                .enumerate()
                .filter(|&(j, o)| j != i && base.bic - o.bic > threshold)
                .collect();
            rivals.sort_by(|a, b| a.1.bic.total_cmp(&b.1.bic));
            match rivals
                .into_iter()
                .find(|(_, o)| !told_apart(&candidates[i], o))
            {
                Some((j, _)) => Verdict::Ambiguous(i, j),
                None => Verdict::Explained(i),
            }
        }
        v => v,
    }
}

/// The noise-free loop run on the clean series of `truth`, printed as a row of
/// docs/DATA_LOOP.md: base χ² (the base's signature), each candidate's χ² on the clean
/// series (its signature) and mean Δχ² over the replicates, threshold, share of
/// replicates with a structured base residual, and the verdict rates under the loop's
/// rule and under the Cox pair (returned).
fn design_run(label: &str, truth: &epimech::config::Config) -> (Diagnosis, VerdictRates) {
    let data = synthetic_clean(truth);
    let d = diagnose(&data, &base_config(), &options());
    let shipped = verdict_rates(&d, REPLICATES, 0xd5);
    let rates = verdict_rates_under(&d, REPLICATES, 0xd5, &cox_rule);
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
        "| {label} | {:.1} | {signatures} | {:.2} | {:.3} | loop (Vuong): {} | Cox pair: {} | {} \
         simulations |",
        d.base.fit.chi2(),
        d.calibration.threshold,
        rates.base_structured,
        rates_text(&d, &shipped),
        rates_text(&d, &rates),
        d.simulations
    );
    (d, rates)
}

/// One library row: the share of replicates that claim the true effect `name` under the
/// Cox pair, and the
/// fitted magnitude's relative error on the clean series.
fn design_row(name: &str, value: f64) -> (f64, f64) {
    let (d, rates) = design_run(&format!("{name} {value:e}"), &with_effect(name, value));
    let truth = d
        .candidates
        .iter()
        .position(|c| c.name == name)
        .expect("a library effect");
    let e = effect(name);
    let fitted = d.candidates[truth].fit.value(e.key).unwrap();
    (
        rates.rate(|v| *v == Verdict::Explained(truth)),
        (fitted - value) / (value - e.off),
    )
}

/// Rows that the design must decide: the true effect claimed in at least [`POWER`] of
/// the replicates with the Cox pair (the data carry the information; the loop's own
/// rule, with Vuong's test, claims less: docs/DATA_LOOP.md) and recovered within 30 % on
/// the clean series.
fn decided(rows: &[(&str, f64)]) {
    let mut weak = Vec::new();
    for &(name, value) in rows {
        let (claimed, error) = design_row(name, value);
        if claimed < POWER || error.abs() > 0.3 {
            weak.push(format!(
                "{name} {value:e}: claimed {claimed:.3}, error {error:+.2}"
            ));
        }
    }
    assert!(weak.is_empty(), "{weak:#?}");
}

#[test]
#[ignore = "3 noise-free loop runs; fails on drag 1000 (session 6): the drag refit ends in a local optimum, 254 at χ² 11.1 on the clean series, docs/DATA_LOOP.md"]
fn design_decides_drag() {
    decided(&[("drag", 100.0), ("drag", 300.0), ("drag", 1000.0)]);
}

/// Fluidisation ×2 and ×3 are decided; ×1.5 is at the edge of this design: the loop
/// claims it in about three replicates of four (it is not invisible), and what misses
/// is the first condition of the verdict: its signature (χ² 33.9 over 40 frames after
/// the base refit) leaves a base residual that the structure tests call noise in about
/// one replicate of five. A change that lets the design decide it fails here, and ×1.5
/// then belongs with the decided rows.
#[test]
#[ignore = "3 noise-free loop runs: figures in docs/DATA_LOOP.md"]
fn design_decides_fluidisation() {
    decided(&[("fluidisation", 2.0), ("fluidisation", 3.0)]);
    let (d, rates) = design_run("fluidisation 1.5", &with_effect("fluidisation", 1.5));
    let truth = d
        .candidates
        .iter()
        .position(|c| c.name == "fluidisation")
        .unwrap();
    let claimed = rates.rate(|v| *v == Verdict::Explained(truth));
    let unstructured = 1.0 - rates.base_structured;
    assert!(claimed > 0.5 && claimed < POWER, "claimed {claimed}");
    assert!(
        unstructured >= 0.8 * (1.0 - claimed),
        "misses {:.3}, of which the base residual unstructured {unstructured:.3}",
        1.0 - claimed
    );
}

/// Without any effect the loop (with the Cox pair, the more claiming of the two rules) may
/// claim something in at most 5 % of the replicates, the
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
