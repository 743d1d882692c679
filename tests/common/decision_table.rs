//! The decision table of `tests/data_loop.rs` (docs/DATA_LOOP.md): one row per loop run,
//! with the verdict of the current rule and of session 4's beside it.

use epimech::fit::bootstrap::power;
use epimech::fit::selection::{Diagnosis, Verdict};

/// A verdict in words, with the candidates' names.
pub fn verdict_text(d: &Diagnosis, v: &Verdict) -> String {
    let name = |i: &usize| d.candidates[*i].name.clone();
    match v {
        Verdict::Explained(i) => format!("explained: {}", name(i)),
        Verdict::Improves(i) => format!("improves: {}", name(i)),
        Verdict::Ambiguous(i, j) => format!("ambiguous: {} / {}", name(i), name(j)),
        v => format!("{v:?}"),
    }
}

/// The verdict as session 4 drew it (threshold and the candidate's residual only), for
/// the table's before/after column.
fn session4_rule(d: &Diagnosis) -> Verdict {
    let best = (0..d.candidates.len()).max_by(|&a, &b| d.delta_bic(a).total_cmp(&d.delta_bic(b)));
    match best {
        Some(i) if d.delta_bic(i) > d.calibration.threshold => {
            if d.candidates[i].stats.structured() {
                Verdict::Improves(i)
            } else {
                Verdict::Explained(i)
            }
        }
        _ if !d.base.stats.structured() => Verdict::NoneNeeded,
        _ => Verdict::NoCandidate,
    }
}

/// Rows of the decision table of docs/DATA_LOOP.md, printed as they come (a table takes
/// most of an hour) and with the verdict session 4's rule would have drawn beside it.
#[derive(Default)]
pub struct Table {
    rows: Vec<String>,
    failures: Vec<String>,
}

impl Table {
    pub fn add(&mut self, label: &str, d: &Diagnosis, ok: bool, fitted: String) {
        let best = d
            .candidates
            .iter()
            .enumerate()
            .max_by(|a, b| d.delta_bic(a.0).total_cmp(&d.delta_bic(b.0)))
            .map(|(i, c)| (c.name.clone(), d.delta_bic(i), c.fit.chi2()))
            .unwrap();
        let lambda = (d.base.fit.chi2() - best.2 - 1.0).max(0.0);
        let line = format!(
            "| {label} | {:.1} ({}) | {} ({:.1}) | {:.2} | {} | {} | {fitted} | {:.2} | {} |",
            d.base.fit.chi2(),
            if d.base.stats.structured() {
                "structured"
            } else {
                "noise"
            },
            best.0,
            best.1,
            d.calibration.threshold,
            verdict_text(d, &d.verdict),
            verdict_text(d, &session4_rule(d)),
            power(lambda, d.calibration.threshold, d.base.stats.n),
            if ok { "pass" } else { "**fail**" }
        );
        eprintln!("{line}");
        self.rows.push(line);
        if !ok {
            self.failures.push(label.to_owned());
        }
    }

    pub fn finish(self) {
        eprintln!(
            "| series | base χ² (residual) | best candidate (ΔBIC) | threshold | verdict | \
             session-4 rule | fitted | power | |\n|---|---|---|---|---|---|---|---|---|\n{}",
            self.rows.join("\n")
        );
        assert!(self.failures.is_empty(), "failed: {:?}", self.failures);
    }
}
