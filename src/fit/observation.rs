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

/// What a frame costs when the run does not predict it.
///
/// A frame is *missing* when the run stopped before it (a failed step, the wound at the
/// patch's rim) or when its prediction is outside the range a complete run can show,
/// [0, `top`]: `top` is the patch's capacity (the whole patch as wound, in units of the
/// wound's own size; no wound inside the patch can be larger) or the data's largest value
/// if that is larger. Inside that range a frame's residual is at most
/// b_i = max(y_i, top − y_i)/σ_i, so no complete run can score more than Σ b_i²; a
/// missing frame costs `missing` = √(Σ b_i² + 1), and a run with a missing frame scores
/// more than any complete run, by at least one χ² unit (one frame's 1σ). The fit can then
/// never prefer a run that stops, whatever the noise level or how badly every complete
/// run fits; among runs that stop, one that gets further is better. (Session 9's fixed
/// 10 σ a frame was cheaper than the complete runs' misfit at 1 % noise, so a fit chose a
/// run that stopped at the rim: docs/DATA_LOOP.md, session 10.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCosts {
    /// Largest prediction a complete run can make, in units of the data.
    pub top: f64,
    /// Weighted residual of a missing frame.
    pub missing: f64,
}

impl FrameCosts {
    /// The costs for `data` with weights `sigma` and a patch of `capacity`.
    pub fn new(data: &Series, sigma: &[f64], capacity: f64) -> Self {
        let top = data.values.iter().copied().fold(capacity, f64::max);
        let worst: f64 = (1..data.len())
            .map(|i| {
                let y = data.values[i];
                (y.max(top - y) / sigma[i]).powi(2)
            })
            .sum();
        Self {
            top,
            missing: (worst + 1.0).sqrt(),
        }
    }

    /// The residual of one frame: (p − y)/σ, or `missing`.
    fn residual(&self, p: Option<f64>, y: f64, sigma: f64) -> f64 {
        match p {
            Some(p) if (0.0..=self.top).contains(&p) => (p - y) / sigma,
            _ => self.missing,
        }
    }
}

/// The patch's capacity for a wound: its cells over the cells the configured wound
/// removes (the wound's area if it took the whole patch, in units of its own at the cut,
/// every cell at its reference area). Cut on the initial tissue, no step run, by the
/// protocol's own ablation ([`protocol::Protocol::ablate`], which `epimech run` and every
/// fit run use, `wound.edge_cytoplasm` included), not by a second copy of it.
pub fn patch_capacity(config: &Config) -> Result<f64, String> {
    let mut p = protocol::protocol_of(config, &AtomicBool::new(false))
        .map_err(|e| e.to_string())?
        .ok_or("interrupted while the tissue was built")?;
    let cells = p.tissue.centres.len();
    let w = &config.wound;
    let centre = crate::elements::Vector2::new(w.centre[0], w.centre[1]);
    let removed = p.ablate(centre, w.radius).map_err(|e| e.to_string())?;
    Ok(cells as f64 / removed.max(1) as f64)
}

/// Weighted residuals (model − data)/σ for the frames after the first (which is 100 %
/// by definition on both sides and carries no information); a frame the run did not
/// predict costs `costs.missing`, so that a failed run is a bad fit rather than an error.
pub fn weighted_residuals(
    pred: &[Option<f64>],
    data: &Series,
    sigma: &[f64],
    costs: &FrameCosts,
) -> Vec<f64> {
    (1..data.len())
        .map(|i| costs.residual(pred[i], data.values[i], sigma[i]))
        .collect()
}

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

    /// 40 frames every 30 s of a smooth curve, the tests' 1 % + 0.5 % noise.
    fn series_and_sigma() -> (Series, Vec<f64>) {
        let times_s: Vec<f64> = (0..=40).map(|k| 30.0 * k as f64).collect();
        let values = times_s
            .iter()
            .map(|t| 1.0 + 0.4 * (t / 200.0).min(1.0) - 0.5 * (t / 1200.0))
            .collect();
        let data = Series {
            times_s,
            values,
            std: None,
            source: "test".into(),
        };
        let noise = NoiseModel {
            relative: 0.01,
            floor: 0.005,
        };
        let sigma = noise.sigmas(&data);
        (data, sigma)
    }

    fn chi2(pred: &[Option<f64>], data: &Series, sigma: &[f64], costs: &FrameCosts) -> f64 {
        let r = weighted_residuals(pred, data, sigma, costs);
        r.iter().map(|x| x * x).sum()
    }

    /// Priority 1 of session 10: a run that misses a frame scores more than every complete
    /// run, the worst one included (each frame at the end of the range farther from the
    /// data), however well it fits the frames it reached. Session 9's fixed 10 σ a frame
    /// fails this: a run exact up to frame 8 and missing 32 frames scored 3200, the
    /// complete runs here score up to ~10⁷.
    #[test]
    fn a_run_that_stops_scores_more_than_any_complete_run() {
        use rand::{Rng, SeedableRng};
        let (data, sigma) = series_and_sigma();
        let costs = FrameCosts::new(&data, &sigma, 61.0 / 7.0);
        let worst: Vec<Option<f64>> = data
            .values
            .iter()
            .map(|&y| Some(if y > 0.5 * costs.top { 0.0 } else { costs.top }))
            .collect();
        let worst_chi2 = chi2(&worst, &data, &sigma, &costs);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
        for _ in 0..2000 {
            let stop = rng.gen_range(1..data.len());
            let scale = rng.gen_range(0.0..1.0f64).powi(3);
            let complete: Vec<Option<f64>> = data
                .values
                .iter()
                .map(|&y| {
                    Some((y + scale * rng.gen_range(-y..costs.top - y)).clamp(0.0, costs.top))
                })
                .collect();
            let mut stops = data.values.iter().map(|&y| Some(y)).collect::<Vec<_>>();
            stops.truncate(stop);
            stops.resize(data.len(), None);
            let (c, s) = (
                chi2(&complete, &data, &sigma, &costs),
                chi2(&stops, &data, &sigma, &costs),
            );
            assert!(
                c <= worst_chi2 && s >= worst_chi2 + 1.0,
                "stop at {stop}: {s} against {c}"
            );
        }
        // The more frames a run misses, the more it costs.
        let missing = |k: usize| {
            let mut p: Vec<Option<f64>> = data.values.iter().map(|&y| Some(y)).collect();
            p[data.len() - k..].iter_mut().for_each(|x| *x = None);
            chi2(&p, &data, &sigma, &costs)
        };
        assert!(missing(1) < missing(2) && missing(2) < missing(32));
    }

    /// A prediction outside the range a complete run can show (negative, or a wound larger
    /// than the patch) is not a prediction: it costs what a missing frame costs.
    #[test]
    fn a_prediction_beyond_the_patch_is_a_missing_frame() {
        let (data, sigma) = series_and_sigma();
        let costs = FrameCosts::new(&data, &sigma, 5.0);
        let y = data.values[3];
        let at = |p: f64| costs.residual(Some(p), y, sigma[3]);
        assert_eq!(at(5.0 + 1e-9), costs.missing);
        assert_eq!(at(-1e-9), costs.missing);
        assert_eq!(costs.residual(None, y, sigma[3]), costs.missing);
        assert!((at(5.0) - (5.0 - y) / sigma[3]).abs() < 1e-12);
        // The data's own largest value is always inside the range.
        let small = FrameCosts::new(&data, &sigma, 0.5);
        let top = data.values.iter().copied().fold(0.0, f64::max);
        assert_eq!(small.top, top);
    }

    /// The capacity is the patch's cells over the wound's: a disc of r rings has
    /// 1 + 3r(r + 1) cells, and the default wound (radius 1.5) takes the centre cell and
    /// its first ring.
    #[test]
    fn the_capacity_is_the_patch_over_the_wound() {
        for rings in [3usize, 4, 5] {
            let mut c = Config::default();
            c.tissue.rings = rings;
            let cells = 1 + 3 * rings * (rings + 1);
            let got = patch_capacity(&c).unwrap();
            assert!(
                (got - cells as f64 / 7.0).abs() < 1e-12,
                "{rings} rings: {got}"
            );
        }
    }
}
