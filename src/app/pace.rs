//! How fast a run goes: steps per second and the wall time left, per phase, for the
//! progress line. The end of a phase is an upper bound (preconditioning stops once the
//! tissue is steady, closure when the wound closes), so the time left is one too.

use crate::output::StepRecord;
use std::time::{Duration, Instant};

/// The pace of the current phase, measured from its first row.
#[derive(Default)]
pub struct Pace {
    start: Option<(String, Instant, f64)>,
    steps: usize,
}

/// Steps per second and the wall time left at that pace, as [`Pace::update`] saw them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Speed {
    pub steps_per_s: f64,
    /// At most this long until the phase's end time (model time left over model time per
    /// wall second so far).
    pub left: Duration,
}

impl Pace {
    /// Counts row `r`, reached at wall time `now`, in a phase that ends by model time
    /// `end`; `None` on a phase's first row, which has no pace yet.
    pub fn update(&mut self, r: &StepRecord, now: Instant, end: f64) -> Option<Speed> {
        match &self.start {
            Some((phase, _, _)) if *phase == r.phase => self.steps += 1,
            _ => {
                self.start = Some((r.phase.clone(), now, r.time_s));
                self.steps = 0;
                return None;
            }
        }
        let (_, wall0, t0) = self.start.as_ref()?;
        let wall = now.duration_since(*wall0).as_secs_f64();
        let model = r.time_s - t0;
        if !(wall > 0.0 && model > 0.0) {
            return None;
        }
        let left = ((end - r.time_s).max(0.0) * wall / model).min(1e9);
        Some(Speed {
            steps_per_s: self.steps as f64 / wall,
            left: Duration::from_secs_f64(left),
        })
    }
}

impl std::fmt::Display for Speed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.left.as_secs();
        let left = match s {
            0..=99 => format!("{:.1} s", self.left.as_secs_f64()),
            100..=5999 => format!("{} min {} s", s / 60, s % 60),
            _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
        };
        write!(f, "{:.1} steps/s, ETA ≤ {left}", self.steps_per_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(phase: &str, t: f64) -> StepRecord {
        StepRecord {
            phase: phase.into(),
            time_s: t,
            ..StepRecord::default()
        }
    }

    /// Four rows 0.5 s apart, 30 s of model time each: 2 steps/s, and 600 s of model time
    /// left at 60 model seconds per wall second is 10 s. A new phase starts its own pace.
    #[test]
    fn the_pace_is_the_phases_steps_and_model_time_per_wall_second() {
        let start = Instant::now();
        let at = |s: f64| start + Duration::from_secs_f64(s);
        let mut p = Pace::default();
        assert_eq!(p.update(&row("recoil", 100.0), at(0.0), 790.0), None);
        for k in 1..4 {
            let speed = p.update(
                &row("recoil", 100.0 + 30.0 * k as f64),
                at(0.5 * k as f64),
                790.0,
            );
            assert!(speed.is_some());
        }
        let s = p.update(&row("recoil", 220.0), at(2.0), 820.0).unwrap();
        assert!((s.steps_per_s - 2.0).abs() < 1e-12, "{s:?}");
        assert!((s.left.as_secs_f64() - 10.0).abs() < 1e-9, "{s:?}");
        assert_eq!(s.to_string(), "2.0 steps/s, ETA ≤ 10.0 s");
        assert_eq!(p.update(&row("closure", 230.0), at(2.1), 820.0), None);
        let s = p.update(&row("closure", 240.0), at(2.6), 820.0).unwrap();
        assert!((s.steps_per_s - 2.0).abs() < 1e-12, "{s:?}");
        assert!((s.left.as_secs_f64() - 29.0).abs() < 1e-9, "{s:?}");
    }
}
