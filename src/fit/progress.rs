//! Progress lines of a minutes-long fit or loop (issue 23 item 7): the stage the loop is
//! in, the simulations done and the best χ² evaluated so far, written to a sink (stderr
//! for `epimech fit` and `epimech diagnose`, a collector in the tests).

use std::time::{Duration, Instant};

/// Where progress lines go.
pub type Sink = Box<dyn Fn(&str) + Send + Sync>;

/// What a [`super::SimCache`] knows of the loop's progress, and where it reports it.
#[derive(Default)]
pub(crate) struct Progress {
    /// None: no lines (the tests' and library callers' default).
    sink: Option<Sink>,
    /// Least time between two periodic lines.
    every: Duration,
    /// What the loop is doing, for the periodic lines.
    stage: String,
    best_chi2: Option<f64>,
    started: Option<Instant>,
    last: Option<Instant>,
}

impl Progress {
    /// Reporting to `sink`, a periodic line at most every `every`.
    pub(crate) fn to(sink: Sink, every: Duration) -> Self {
        Self {
            sink: Some(sink),
            every,
            started: Some(Instant::now()),
            ..Self::default()
        }
    }

    fn elapsed(&self, now: Instant) -> f64 {
        self.started
            .map_or(0.0, |s| now.duration_since(s).as_secs_f64())
    }

    /// Records an evaluated χ² (the best so far is kept whether reporting or not), and
    /// writes a line if one is due; `simulations` is the count done.
    pub(crate) fn note_chi2(&mut self, chi2: f64, simulations: usize) {
        if chi2.is_finite() && self.best_chi2.is_none_or(|b| chi2 < b) {
            self.best_chi2 = Some(chi2);
        }
        let Some(sink) = &self.sink else {
            return;
        };
        let now = Instant::now();
        if self
            .last
            .is_some_and(|l| now.duration_since(l) < self.every)
        {
            return;
        }
        self.last = Some(now);
        let best = self
            .best_chi2
            .map_or("none yet".to_owned(), |b| format!("{b:.2}"));
        sink(&format!(
            "[{:.0} s] {}: {simulations} simulations, best χ² so far {best}",
            self.elapsed(now),
            self.stage
        ));
    }

    /// Names the current stage, with a line at once when reporting.
    pub(crate) fn stage(&mut self, what: &str, simulations: usize) {
        self.stage = what.to_owned();
        if let Some(sink) = &self.sink {
            sink(&format!(
                "[{:.0} s] {what} ({simulations} simulations so far)",
                self.elapsed(Instant::now())
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    fn collecting(every: Duration) -> (Progress, Arc<Mutex<Vec<String>>>) {
        let lines = Arc::new(Mutex::new(Vec::new()));
        let l = lines.clone();
        let p = Progress::to(
            Box::new(move |s: &str| l.lock().unwrap().push(s.to_owned())),
            every,
        );
        (p, lines)
    }

    #[test]
    fn periodic_lines_carry_the_stage_the_count_and_the_best_chi2_and_wait_their_turn() {
        let (mut p, lines) = collecting(Duration::ZERO);
        p.stage("base fit", 0);
        p.note_chi2(12.5, 1);
        p.note_chi2(f64::NAN, 2);
        p.note_chi2(30.0, 3);
        let got = lines.lock().unwrap().clone();
        assert_eq!(got.len(), 4, "{got:?}");
        assert!(
            got[0].ends_with("base fit (0 simulations so far)"),
            "{got:?}"
        );
        // A failed run (NaN) and a worse one leave the best where it was.
        for (line, count) in got[1..].iter().zip([1, 2, 3]) {
            assert!(
                line.ends_with(&format!(
                    "base fit: {count} simulations, best χ² so far 12.50"
                )),
                "{line}"
            );
        }
        // With a long period, only the first periodic line is written.
        let (mut p, lines) = collecting(Duration::from_secs(3600));
        p.note_chi2(f64::INFINITY, 1);
        p.note_chi2(1.0, 2);
        let got = lines.lock().unwrap().clone();
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(got[0].ends_with("best χ² so far none yet"), "{got:?}");
        assert_eq!(p.best_chi2, Some(1.0));
    }
}
