//! The four snapshots of Fig 6 that a run keeps for its pictures: just after ablation,
//! at maximum recoil, at 10 min and the last with a wound. They stay in memory (the last
//! changes every step) and go to the run's snapshot log only when a checkpoint needs
//! them, so a checkpoint holds their places, not the snapshots.

use crate::output::{Held, LogEntry, OutputError, Snapshot, SnapshotLog, StepRecord};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Each picture's file name and what it shows, in the order of [`PictureShots::load`].
pub const PICTURES: [(&str, &str); 4] = [
    ("tissue_after_ablation", "just after ablation"),
    ("tissue_peak_recoil", "at maximum recoil"),
    ("tissue_10min", "at 10 min"),
    ("tissue_before_closure", "just before closure"),
];

/// The snapshots kept so far, each in memory or in the log.
#[derive(Debug, Default)]
pub struct PictureShots {
    after_ablation: Option<Held>,
    /// With its A/A(t_ab), the largest of the recoil so far.
    peak: Option<(f64, Held)>,
    ten_min: Option<Held>,
    last: Option<Held>,
}

/// [`PictureShots`] in a checkpoint: the places of its snapshots in the log.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PictureShotsState {
    after_ablation: Option<LogEntry>,
    peak: Option<(f64, LogEntry)>,
    ten_min: Option<LogEntry>,
    last: Option<LogEntry>,
}

impl PictureShots {
    /// Takes the snapshot of a step after ablation, `wound_open` if the tissue has a wound.
    pub fn offer(&mut self, r: &StepRecord, snap: Snapshot, wound_open: bool) {
        if self.after_ablation.is_none() {
            self.after_ablation = Some(Held::Memory(snap.clone()));
        }
        if r.phase == "recoil" && self.peak.as_ref().is_none_or(|p| r.wound_area_rel > p.0) {
            self.peak = Some((r.wound_area_rel, Held::Memory(snap.clone())));
        }
        if self.ten_min.is_none() && r.time_s >= 600.0 {
            self.ten_min = Some(Held::Memory(snap.clone()));
        }
        if wound_open {
            self.last = Some(Held::Memory(snap));
        }
    }

    /// Which of [`PICTURES`] have a snapshot.
    pub fn taken(&self) -> [bool; 4] {
        [
            self.after_ablation.is_some(),
            self.peak.is_some(),
            self.ten_min.is_some(),
            self.last.is_some(),
        ]
    }

    /// The snapshots in the order of [`PICTURES`], read back from `log` where they are
    /// there.
    pub fn load(&self, log: &SnapshotLog) -> Result<[Option<Snapshot>; 4], OutputError> {
        let one = |h: Option<&Held>| {
            h.map(|h| h.load(log).map(std::borrow::Cow::into_owned))
                .transpose()
        };
        Ok([
            one(self.after_ablation.as_ref())?,
            one(self.peak.as_ref().map(|p| &p.1))?,
            one(self.ten_min.as_ref())?,
            one(self.last.as_ref())?,
        ])
    }

    /// The state for a checkpoint, logging the snapshots held in memory.
    pub fn state(&mut self, log: &mut SnapshotLog) -> Result<PictureShotsState, OutputError> {
        let peak = match self.peak.as_mut() {
            Some((a, h)) => Some((*a, h.log_in(log)?)),
            None => None,
        };
        let mut place = |h: &mut Option<Held>| h.as_mut().map(|h| h.log_in(log)).transpose();
        Ok(PictureShotsState {
            after_ablation: place(&mut self.after_ablation)?,
            peak,
            ten_min: place(&mut self.ten_min)?,
            last: place(&mut self.last)?,
        })
    }

    /// The places in the log of the snapshots it holds.
    pub fn places(s: &PictureShotsState) -> Vec<LogEntry> {
        let peak = s.peak.map(|(_, e)| e);
        [s.after_ablation, peak, s.ten_min, s.last]
            .into_iter()
            .flatten()
            .collect()
    }

    /// `s` over a compacted log: each place as `moved` maps it (every place of
    /// [`PictureShots::places`] is a key of it).
    pub fn remap(s: &mut PictureShotsState, moved: &BTreeMap<LogEntry, LogEntry>) {
        let peak = s.peak.as_mut().map(|(_, e)| e);
        for e in [
            s.after_ablation.as_mut(),
            peak,
            s.ten_min.as_mut(),
            s.last.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            *e = moved[e];
        }
    }

    /// The shots a checkpoint's `state` was taken of, over the same log.
    pub fn from_state(s: PictureShotsState) -> Self {
        Self {
            after_ablation: s.after_ablation.map(Held::Logged),
            peak: s.peak.map(|(a, e)| (a, Held::Logged(e))),
            ten_min: s.ten_min.map(Held::Logged),
            last: s.last.map(Held::Logged),
        }
    }
}
