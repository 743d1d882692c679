//! A wound that has stopped moving: the purse string in equilibrium with the tissue.

use super::StepRecord;

/// The closure rows since the last topology change, to tell a wound that has stopped
/// moving (the purse string in equilibrium with the tissue) from one still closing.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StallWatch {
    since_change: Vec<(f64, f64)>,
    n_remodel: usize,
}

impl StallWatch {
    /// The stop reason once A/A(t_ab) (`a_rel`, of the row `rec`) has stayed within
    /// `tolerance` over `window` seconds with no topology change; `window` = 0 never stalls.
    pub(super) fn stalled(
        &mut self,
        rec: &StepRecord,
        a_rel: f64,
        window: f64,
        tolerance: f64,
    ) -> Option<String> {
        if rec.n_remodel != self.n_remodel {
            self.n_remodel = rec.n_remodel;
            self.since_change.clear();
        }
        self.since_change.push((rec.time_s, a_rel));
        let (t_now, a_now) = (rec.time_s, a_rel);
        let start = self
            .since_change
            .partition_point(|&(t, _)| t < t_now - window);
        // Rows older than the one that opens the window are never looked at again.
        self.since_change.drain(..start.saturating_sub(1));
        let span = &self.since_change[..];
        let covered = window > 0.0 && t_now - span[0].0 >= window;
        let moved = span
            .iter()
            .map(|&(_, a)| (a - a_now).abs())
            .fold(0.0, f64::max);
        (covered && moved < tolerance).then(|| {
            format!(
                "stalled open at A/A(t_ab) = {a_now:.4}: moved by less than {tolerance} over \
                 the last {window} s, with no topology change (the purse string and the tissue \
                 are in equilibrium)"
            )
        })
    }
}
