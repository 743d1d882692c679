//! The observation model: what the simulator predicts for a measured frame, and how far
//! a measured frame may be from it.

use crate::config::Config;
use crate::data::Series;
use crate::protocol::{self, RecordLog};
use std::sync::atomic::AtomicBool;

/// A simulated A(t)/A(t_ab) after ablation.
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    /// Time after ablation [s], from 0 (the instantaneous elastic response).
    pub times_s: Vec<f64>,
    pub values: Vec<f64>,
    /// Time of closure; the wound area reads 0 from then on.
    pub closed_at: Option<f64>,
    /// Why the run stopped before `t_end` without closing (a failed step, or the wound
    /// reaching the patch's rim), if it did.
    pub failure: Option<String>,
}

impl Trajectory {
    /// A(t)/A(t_ab) at model time `t`: 1 before ablation is seen (the data's first frame
    /// is defined as 100 %), 0 after closure, None beyond what was computed.
    pub fn at(&self, t: f64) -> Option<f64> {
        if let Some(tc) = self.closed_at {
            if t >= tc {
                return Some(0.0);
            }
        }
        let (ts, vs) = (&self.times_s, &self.values);
        let last = *ts.last()?;
        if t <= ts[0] {
            return Some(vs[0]);
        }
        if t > last + 1e-9 {
            return None;
        }
        let k = ts.partition_point(|&x| x < t).clamp(1, ts.len() - 1);
        let (t0, t1) = (ts[k - 1], ts[k]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        Some(vs[k - 1] + w * (vs[k] - vs[k - 1]))
    }

    /// The prediction at data times `times_s` for a time offset τ (model time is data
    /// time plus τ), renormalised so that the data's first frame is 100 % as the measured series
    /// is. None where the run did not reach.
    pub fn observe(&self, times_s: &[f64], offset_s: f64) -> Vec<Option<f64>> {
        let t0 = times_s.first().copied().unwrap_or(0.0);
        let norm = self.at((t0 + offset_s).max(0.0)).filter(|&v| v > 0.0);
        times_s
            .iter()
            .map(|&t| {
                let v = self.at((t + offset_s).max(0.0))?;
                Some(v / norm?)
            })
            .collect()
    }
}

/// Set (by a Ctrl-C handler) to stop the data loop: the running simulations stop at
/// their next step and later ones do not start, so a fit or diagnosis ends within a
/// step; its caller then reports the interrupt instead of the results.
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Runs `config` and keeps the wound-area series after ablation. Never panics: a failed
/// step is a `failure`, a setup error or a panic inside the simulator is an `Err`.
pub fn simulate(config: &Config) -> Result<Trajectory, String> {
    if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
        return Err("interrupted".into());
    }
    let mut obs = RecordLog::default();
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        protocol::run(config, &mut obs, &INTERRUPT)
    }));
    let summary = match outcome {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return Err(e.to_string()),
        Err(_) => return Err("the simulator panicked".into()),
    };
    let mut t = Trajectory::default();
    for r in obs.0.iter().filter(|r| r.phase != "precondition") {
        if r.wound_area_rel.is_finite() {
            t.times_s.push(r.time_s);
            t.values.push(r.wound_area_rel);
        }
    }
    if t.times_s.is_empty() {
        return Err(format!("no step after ablation ({})", summary.stop_reason));
    }
    t.closed_at = summary.closure_time_s;
    // A run can also end open before t_end without a failed step: the wound reached the
    // patch's rim (the model calls that a completed run). The frames beyond are not
    // computed either, so for the fit it is a stop like a failure, and is reported.
    let last = t.times_s.last().copied().unwrap_or(0.0);
    let stopped_open =
        t.closed_at.is_none() && last + config.protocol.closure_dt < config.protocol.t_end;
    if !summary.completed || stopped_open {
        t.failure = Some(summary.stop_reason);
    }
    Ok(t)
}

/// Measurement uncertainty of a relative wound area: σ = √((r·y)² + f²).
///
/// The measured file gives a mean over an unknown number of wounds and no spread. The
/// relative part stands for wound-to-wound variability of the mean (the paper's Fig 5
/// had N = 5), the absolute floor for the segmentation error of a small wound, which
/// does not shrink with its area: without it the late, small values would be weighted
/// as if they were known to a fraction of a percent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    pub relative: f64,
    pub floor: f64,
}

impl Default for NoiseModel {
    fn default() -> Self {
        Self {
            relative: 0.05,
            floor: 0.02,
        }
    }
}

impl NoiseModel {
    /// σ at a measured value: the weights depend on the data only, so the noise model
    /// is fixed while the parameters move and χ² is a proper −2 ln L + const.
    pub fn sigma(&self, y: f64) -> f64 {
        (self.relative * y).hypot(self.floor)
    }

    pub fn sigmas(&self, data: &Series) -> Vec<f64> {
        match &data.std {
            // A stated spread replaces the relative part; the floor still applies.
            Some(s) => s.iter().map(|&s| s.hypot(self.floor)).collect(),
            None => data.values.iter().map(|&y| self.sigma(y)).collect(),
        }
    }
}

/// Weighted residuals (model − data)/σ for the frames after the first (which is 100 %
/// by definition on both sides and carries no information). A frame the run did not
/// reach costs `PENALTY` σ, so that a failed run is a bad fit rather than an error.
pub fn weighted_residuals(pred: &[Option<f64>], data: &Series, sigma: &[f64]) -> Vec<f64> {
    (1..data.len())
        .map(|i| match pred[i] {
            Some(p) => (p - data.values[i]) / sigma[i],
            None => PENALTY,
        })
        .collect()
}

pub const PENALTY: f64 = 10.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> Trajectory {
        Trajectory {
            times_s: vec![0.0, 10.0, 20.0],
            values: vec![1.0, 2.0, 4.0],
            closed_at: None,
            failure: None,
        }
    }

    #[test]
    fn interpolates_and_stops_where_the_run_stopped() {
        let t = traj();
        assert_eq!(t.at(5.0), Some(1.5));
        assert_eq!(t.at(15.0), Some(3.0));
        assert_eq!(t.at(25.0), None);
        let mut c = t.clone();
        c.closed_at = Some(20.0);
        assert_eq!(c.at(100.0), Some(0.0));
    }

    #[test]
    fn offset_renormalises_to_the_first_frame() {
        let p = traj().observe(&[0.0, 10.0], 10.0);
        assert_eq!(p, vec![Some(1.0), Some(2.0)]);
    }
}
