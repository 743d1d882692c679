//! `epimech run`: the wound protocol with time series, VTK snapshots and pictures.

use super::checkpoint::{self, Checkpoint};
use super::folder::{claim, Existing};
use super::picture_shots::{PictureShots, PictureShotsState, PICTURES};
pub use super::run_pictures::{wound_area_axis, write_pictures};
use crate::config::Config;
use crate::model::protocol::{Progress as ModelProgress, Protocol};
use crate::model::Tissue;
use crate::output::{
    log_name, logs_in, write_movie, MovieRecorder, MovieState, OutputError, Snapshot, SnapshotLog,
    StepRecord, TensionScale, TimeSeriesWriter, VtkSeries,
};
use crate::protocol::{self, Observer, RunError, Summary};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Called with each record, e.g. to move a progress bar.
pub type Progress = Box<dyn FnMut(&StepRecord)>;

/// Writes every step to `timeseries.csv` as it comes, VTK every `snapshot_every` steps, and
/// keeps the four snapshots of Fig 6 for pictures and the movie's in `snapshots.log`.
pub struct RunOutputs {
    pub dir: PathBuf,
    series: TimeSeriesWriter,
    vtk: Option<VtkSeries>,
    /// Preconditioning snapshots: their own series, because they keep the preconditioning
    /// clock (time from its start), which one `.pvd` would sort after the recoil.
    vtk_pre: Option<VtkSeries>,
    every: usize,
    steps: usize,
    pub records: Vec<StepRecord>,
    /// Where the movie's and the pictures' snapshots go (when either is on).
    log: Option<SnapshotLog>,
    /// The generation of `log` (its file name, `log_name`).
    log_generation: u64,
    /// The log a compaction replaced, removed once a checkpoint names the new one.
    retired_log: Option<SnapshotLog>,
    shots: PictureShots,
    keep_pictures: bool,
    movie: Option<MovieRecorder>,
    pub progress: Option<Progress>,
}

/// What the outputs of a run hold between two steps, for its checkpoint: how much of
/// `timeseries.csv` and of `snapshots.log` is written, the rows, the VTK series and the
/// places in the log of the snapshots kept for the pictures and the movie.
#[derive(Serialize, Deserialize)]
pub struct OutputsState {
    timeseries_bytes: u64,
    steps: usize,
    records: Vec<StepRecord>,
    vtk: Option<Vec<(f64, String)>>,
    vtk_pre: Option<Vec<(f64, String)>>,
    snapshot_log_bytes: u64,
    /// Which generation of the log the places are in (`log_name`).
    snapshot_log_generation: u64,
    shots: PictureShotsState,
    movie: Option<MovieState>,
}

impl RunOutputs {
    pub fn new(dir: &Path, config: &Config) -> Result<Self, RunError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::Observer(format!("cannot create {}: {e}", dir.display())))?;
        let series =
            TimeSeriesWriter::in_dir(dir).map_err(|e| RunError::Observer(e.to_string()))?;
        let mut o = Self::over(dir, config, series);
        if o.movie.is_some() || o.keep_pictures {
            let log = SnapshotLog::create(dir.join(log_name(0)))
                .map_err(|e| RunError::Observer(e.to_string()))?;
            o.log = Some(log);
        }
        Ok(o)
    }

    /// The outputs of a stopped run in `dir` as its checkpoint left them: the rows, VTK
    /// files and logged snapshots written after it are dropped, and the run goes on
    /// appending.
    pub fn resume(dir: &Path, config: &Config, s: OutputsState) -> Result<Self, RunError> {
        let out = |e: crate::output::OutputError| RunError::Observer(e.to_string());
        let series = TimeSeriesWriter::resume(dir.join("timeseries.csv"), s.timeseries_bytes)
            .map_err(out)?;
        let mut o = Self::over(dir, config, series);
        let resume_vtk = |v: Option<VtkSeries>, entries: Option<Vec<(f64, String)>>| {
            v.map(|v| v.resume(entries.unwrap_or_default())).transpose()
        };
        o.vtk = resume_vtk(o.vtk, s.vtk).map_err(out)?;
        o.vtk_pre = resume_vtk(o.vtk_pre, s.vtk_pre).map_err(out)?;
        o.steps = s.steps;
        o.records = s.records;
        if o.movie.is_some() || o.keep_pictures {
            let name = log_name(s.snapshot_log_generation);
            let log = SnapshotLog::resume(dir.join(&name), s.snapshot_log_bytes)
                .map_err(|e| RunError::Resume(e.to_string()))?;
            // A generation the checkpoint does not name: a compaction's old log (killed
            // before its removal) or its new one (killed before the checkpoint).
            for stale in logs_in(dir).into_iter().filter(|n| *n != name) {
                std::fs::remove_file(dir.join(&stale)).map_err(|e| {
                    RunError::Resume(format!("cannot remove {}: {e}", dir.join(&stale).display()))
                })?;
            }
            o.log = Some(log);
            o.log_generation = s.snapshot_log_generation;
            o.shots = PictureShots::from_state(s.shots);
            if o.movie.is_some() {
                o.movie = s.movie.map(MovieRecorder::from_state);
            }
        }
        Ok(o)
    }

    /// The state of the outputs now, for a checkpoint; the snapshots held in memory go
    /// to the log, and the log is compacted if its dead records outweigh the live ones.
    pub fn state(&mut self) -> Result<OutputsState, String> {
        let text = |e: OutputError| e.to_string();
        let (mut shots, mut movie) = match self.log.as_mut() {
            Some(log) => {
                let shots = self.shots.state(log).map_err(text)?;
                let movie = self.movie.as_mut().map(|m| m.state(log));
                (shots, movie.transpose().map_err(text)?)
            }
            None => (PictureShotsState::default(), None),
        };
        self.compact_log(&mut shots, &mut movie).map_err(text)?;
        let snapshot_log_bytes = self.log.as_ref().map_or(0, SnapshotLog::len);
        Ok(OutputsState {
            timeseries_bytes: self.series.written_bytes().map_err(text)?,
            steps: self.steps,
            records: self.records.clone(),
            vtk: self.vtk.as_ref().map(|v| v.entries().to_vec()),
            vtk_pre: self.vtk_pre.as_ref().map(|v| v.entries().to_vec()),
            snapshot_log_bytes,
            snapshot_log_generation: self.log_generation,
            shots,
            movie,
        })
    }

    /// Copies the live records of the log (those `shots` and `movie` hold, the movie's
    /// thinning having dropped the others' places) to the log's next generation when the
    /// dead ones outweigh them, so that the log stays within twice what it holds; the
    /// states, the pictures and the movie then hold the new places. The old log is kept
    /// until a checkpoint names the new one ([`RunOutputs::checkpoint_written`]); while
    /// it is, no other compaction starts, so the last checkpoint's log is always on disk.
    fn compact_log(
        &mut self,
        shots: &mut PictureShotsState,
        movie: &mut Option<MovieState>,
    ) -> Result<(), OutputError> {
        let Some(log) = self.log.as_ref() else {
            return Ok(());
        };
        let mut live = PictureShots::places(shots);
        live.extend(movie.iter().flat_map(MovieState::places));
        if self.retired_log.is_some() || !log.mostly_dead(&live) {
            return Ok(());
        }
        let generation = self.log_generation + 1;
        let (new, moved) = log.compacted(self.dir.join(log_name(generation)), &live)?;
        PictureShots::remap(shots, &moved);
        self.shots = PictureShots::from_state(shots.clone());
        if let Some(m) = movie.as_mut() {
            m.remap(&moved);
            self.movie = Some(MovieRecorder::from_state(m.clone()));
        }
        self.retired_log = self.log.replace(new);
        self.log_generation = generation;
        Ok(())
    }

    /// Called once a checkpoint is written: the log a compaction replaced is no longer
    /// named by any checkpoint, so it goes. (Should that fail, a resumed run removes it.)
    pub fn checkpoint_written(&mut self) {
        if let Some(old) = self.retired_log.take() {
            let _ = old.remove();
        }
    }

    /// Outputs of `config` in `dir` that write the rows to `series`, nothing kept yet.
    fn over(dir: &Path, config: &Config, series: TimeSeriesWriter) -> Self {
        let o = &config.output;
        Self {
            dir: dir.to_path_buf(),
            series,
            vtk: (o.vtk && o.snapshot_every > 0).then(|| VtkSeries::new(dir.join("vtk"), "tissue")),
            vtk_pre: (o.vtk && o.snapshot_every > 0).then(|| {
                VtkSeries::with_collection(dir.join("vtk"), "precondition", "precondition.pvd")
            }),
            every: o.snapshot_every,
            steps: 0,
            records: Vec::new(),
            log: None,
            log_generation: 0,
            retired_log: None,
            shots: PictureShots::default(),
            keep_pictures: o.pictures,
            movie: o.movie.then(|| MovieRecorder::new(o.movie_frames)),
            progress: None,
        }
    }
}

/// The snapshots a run kept, read back for its pictures and movie.
pub struct Kept {
    /// In the order of [`PICTURES`].
    pub shots: [Option<Snapshot>; 4],
    pub frames: Vec<Snapshot>,
}

impl Kept {
    /// One tension scale for the run's pictures and its movie, so that all their colours
    /// compare: the scale that covers the pictures' snapshots and the movie's frames.
    pub fn tension_scale(&self) -> TensionScale {
        TensionScale::of(self.shots.iter().flatten().chain(&self.frames))
    }
}

impl RunOutputs {
    /// The snapshots kept for the pictures and the movie, from the log where they are.
    pub fn kept(&self) -> Result<Kept, OutputError> {
        let Some(log) = &self.log else {
            return Ok(Kept {
                shots: Default::default(),
                frames: Vec::new(),
            });
        };
        let frames = self.movie.as_ref().map(|m| m.load_frames(log));
        Ok(Kept {
            shots: self.shots.load(log)?,
            frames: frames.transpose()?.unwrap_or_default(),
        })
    }

    /// The Fig 6 pictures that a run cannot have, and why: the README lists all four.
    pub fn picture_notes(&self, s: &Summary) -> Vec<(String, String)> {
        let end = match s.closure_time_s {
            Some(t) => format!("the wound closed at {t:.0} s"),
            None => format!("the run ended ({})", s.stop_reason),
        };
        let why = [
            format!("{end} before ablation"),
            format!("{end} before any recoil step"),
            format!("{end}, before t = 10 min"),
            format!("{end} with no wound drawn"),
        ];
        let taken = self.shots.taken();
        PICTURES
            .iter()
            .zip(why)
            .zip(taken)
            .filter(|(_, taken)| !taken)
            .map(|(((name, _), why), _)| (name.to_string(), why))
            .collect()
    }
}

impl Observer for RunOutputs {
    fn record(&mut self, r: &StepRecord, tissue: &Tissue) -> Result<(), String> {
        self.series.write(r).map_err(|e| e.to_string())?;
        self.records.push(r.clone());
        self.steps += 1;
        let post = r.phase != "precondition";
        let want_vtk = self.vtk.is_some() && self.every > 0 && self.steps % self.every == 0;
        let want_movie = post && self.movie.is_some();
        if want_vtk || want_movie || (post && self.keep_pictures) {
            let snap = tissue.snapshot(r.time_s, &r.phase);
            if let (Some(m), Some(log)) = (self.movie.as_mut().filter(|_| post), &mut self.log) {
                m.offer(&snap, log).map_err(|e| e.to_string())?;
            }
            if want_vtk {
                let series = if post {
                    self.vtk.as_mut()
                } else {
                    self.vtk_pre.as_mut()
                };
                if let Some(v) = series {
                    v.write(&snap).map_err(|e| e.to_string())?;
                }
            }
            if post && self.keep_pictures {
                self.shots.offer(r, snap, tissue.wound_loop().is_some());
            }
        }
        if let Some(p) = self.progress.as_mut() {
            p(r);
        }
        Ok(())
    }
}

/// Runs `config` into `dir` with every output; returns the summary and any warnings.
/// A folder holding an earlier run is refused (see [`run_to_dir_with`]).
pub fn run_to_dir(
    config: &Config,
    dir: &Path,
    cancel: &AtomicBool,
    progress: Option<Progress>,
) -> Result<(Summary, Vec<String>), RunError> {
    run_to_dir_with(
        config,
        dir,
        cancel,
        progress,
        Existing::Refuse,
        &mut protocol::RecordLog::default(),
    )
}

/// [`run_to_dir`], with what to do about an earlier run in `dir`, that also passes every
/// step to `extra` (e.g. to keep snapshots in memory for the Python package). The run
/// holds the folder's lock until it returns, writes `checkpoint.cbor` every
/// `output.checkpoint_every_s` of wall time and when interrupted, and removes it when it ends
/// (`run --resume` goes on from it: [`super::resume::resume_dir`]).
pub fn run_to_dir_with(
    config: &Config,
    dir: &Path,
    cancel: &AtomicBool,
    progress: Option<Progress>,
    existing: Existing,
    extra: &mut dyn Observer,
) -> Result<(Summary, Vec<String>), RunError> {
    let start = Instant::now();
    let _lock = claim(dir, existing).map_err(RunError::Observer)?;
    let mut out = RunOutputs::new(dir, config)?;
    out.progress = progress;
    let config_toml = config.to_commented_toml();
    std::fs::write(dir.join("config.toml"), &config_toml)
        .map_err(|e| RunError::Observer(e.to_string()))?;
    let summary = protocol::protocol_of(config, cancel).and_then(|p| match p {
        Some(mut p) => {
            let drive = Drive {
                config,
                config_toml: &config_toml,
                wall_before: 0.0,
                start,
                cancel,
            };
            drive.run(&mut p, &mut ModelProgress::start(), &mut out, extra)?;
            Ok(p.summary)
        }
        None => Ok(protocol::interrupted_before_start()),
    });
    finish(&mut out, config, summary, 0.0, start)
}

/// Writes what a run computed, whatever happened (the VTK collection, the pictures and
/// the movie), then, if it did not fail, `summary.toml` with the wall time since `start`
/// and `wall_before` seconds of the run's earlier parts. The snapshot log goes with the
/// checkpoint: it is removed unless a checkpoint is left to resume from.
pub(super) fn finish(
    out: &mut RunOutputs,
    config: &Config,
    summary: Result<Summary, RunError>,
    wall_before: f64,
    start: Instant,
) -> Result<(Summary, Vec<String>), RunError> {
    let dir = out.dir.clone();
    let mut warnings = Vec::new();
    for v in [&out.vtk, &out.vtk_pre].into_iter().flatten() {
        if let Err(e) = v.write_collection() {
            warnings.push(e.to_string());
        }
    }
    match out.kept() {
        Ok(kept) => warnings.extend(write_kept(out, &kept, config)),
        Err(e) => warnings.push(format!("pictures and movie not drawn: {e}")),
    }
    if !dir.join(checkpoint::CHECKPOINT_FILE).exists() {
        let logs = [out.log.take(), out.retired_log.take()];
        for e in logs.into_iter().flatten().filter_map(|l| l.remove().err()) {
            warnings.push(e.to_string());
        }
    }
    let summary = summary?;
    let wall = wall_before + start.elapsed().as_secs_f64();
    let notes = if config.output.pictures {
        out.picture_notes(&summary)
    } else {
        Vec::new()
    };
    write_summary(&dir, config, &summary, wall, &notes).map_err(RunError::Observer)?;
    Ok((summary, warnings))
}

/// The pictures and closure.gif of `kept`, as `config` asks; returns warnings.
fn write_kept(out: &RunOutputs, kept: &Kept, config: &Config) -> Vec<String> {
    let mut warnings = Vec::new();
    if config.output.pictures {
        warnings.extend(write_pictures(out, kept, config));
    }
    if out.movie.is_some() && !kept.frames.is_empty() {
        let frames: Vec<&Snapshot> = kept.frames.iter().collect();
        let size = (config.output.movie_width, config.output.movie_height);
        let path = out.dir.join("closure.gif");
        if let Err(e) = write_movie(path, &frames, size, kept.tension_scale()) {
            warnings.push(e.to_string());
        }
    }
    warnings
}

/// Drives a run's protocol to its end or to an interruption, with its checkpoints.
pub(super) struct Drive<'a> {
    pub config: &'a Config,
    /// The run's `config.toml` as written, which the checkpoints name.
    pub config_toml: &'a str,
    /// Wall time of the run's earlier parts (0 for a fresh run) [s], and this part's start.
    pub wall_before: f64,
    pub start: Instant,
    /// Ctrl-C.
    pub cancel: &'a AtomicBool,
}

/// Passes each step to the outputs and to `extra`, and asks the protocol to pause after
/// it when a checkpoint is due or Ctrl-C was pressed.
struct Watched<'a> {
    out: &'a mut RunOutputs,
    extra: &'a mut dyn Observer,
    /// When the next checkpoint is due, if ever.
    due: Option<Instant>,
    pause: &'a AtomicBool,
    cancel: &'a AtomicBool,
}

impl Observer for Watched<'_> {
    fn record(&mut self, r: &StepRecord, tissue: &Tissue) -> Result<(), String> {
        self.out.record(r, tissue)?;
        self.extra.record(r, tissue)?;
        let due = self.due.is_some_and(|t| Instant::now() >= t);
        if due || self.cancel.load(Ordering::Relaxed) {
            self.pause.store(true, Ordering::Relaxed);
        }
        Ok(())
    }
}

impl Drive<'_> {
    /// Runs `p` from `progress`: it pauses (as if interrupted) after the first step that
    /// ends `output.checkpoint_every_s` of wall time after the last checkpoint (or the
    /// start), writes a checkpoint and goes on, until the run ends (its checkpoint is then
    /// removed) or Ctrl-C stops it (the checkpoint of where it stopped is kept). Pausing
    /// changes nothing in the run (`Protocol::run_from` goes on as if it had not).
    pub fn run(
        &self,
        p: &mut Protocol,
        progress: &mut ModelProgress,
        out: &mut RunOutputs,
        extra: &mut dyn Observer,
    ) -> Result<(), RunError> {
        let pause = AtomicBool::new(false);
        let every = self.config.output.checkpoint_every_s;
        loop {
            pause.store(self.cancel.load(Ordering::Relaxed), Ordering::Relaxed);
            // A cadence past what an `Instant` can hold is never due.
            let due = Duration::try_from_secs_f64(every)
                .ok()
                .filter(|_| every > 0.0)
                .and_then(|d| Instant::now().checked_add(d));
            let mut watched = Watched {
                out,
                extra,
                due,
                pause: &pause,
                cancel: self.cancel,
            };
            p.run_from(progress, &mut watched, &pause)
                .map_err(|e| RunError::of_protocol(e, self.config))?;
            if p.summary.stop_reason != "interrupted" {
                return checkpoint::remove(&out.dir).map_err(RunError::Observer);
            }
            self.checkpoint(p, progress, out)?;
            if self.cancel.load(Ordering::Relaxed) {
                return Ok(());
            }
        }
    }

    fn checkpoint(
        &self,
        p: &Protocol,
        progress: &ModelProgress,
        out: &mut RunOutputs,
    ) -> Result<(), RunError> {
        let c = Checkpoint {
            format: checkpoint::CHECKPOINT_FORMAT,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            build: checkpoint::BUILD.to_owned(),
            git_revision: checkpoint::GIT_REVISION.to_owned(),
            config_toml: self.config_toml.to_owned(),
            config_digest: checkpoint::config_digest(self.config),
            centres_digest: crate::app::sweep::centres_digest(self.config),
            wall_time_s: self.wall_before + self.start.elapsed().as_secs_f64(),
            progress: progress.clone(),
            summary: p.summary.clone(),
            tissue: p.tissue.keyed_state(),
            outputs: out.state().map_err(RunError::Observer)?,
        };
        checkpoint::write(&out.dir, &c).map_err(RunError::Observer)?;
        out.checkpoint_written();
        Ok(())
    }
}

/// `summary.toml`: parameters used, outcome and counts.
/// `pictures` names each picture that was not drawn, with the reason.
pub fn write_summary(
    dir: &Path,
    config: &Config,
    s: &Summary,
    wall: f64,
    pictures: &[(String, String)],
) -> Result<(), String> {
    #[derive(serde::Serialize)]
    struct File<'a> {
        version: &'a str,
        wall_time_s: f64,
        /// The centres file by content (a value, so before the tables): part of the
        /// run's identity, unlike its path.
        #[serde(skip_serializing_if = "Option::is_none")]
        centres_digest: Option<String>,
        result: &'a Summary,
        #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
        pictures_not_drawn: std::collections::BTreeMap<&'a str, &'a str>,
        config: &'a Config,
    }
    let text = toml::to_string_pretty(&File {
        version: env!("CARGO_PKG_VERSION"),
        wall_time_s: wall,
        centres_digest: crate::app::sweep::centres_digest(config),
        result: s,
        pictures_not_drawn: pictures
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect(),
        config,
    })
    .map_err(|e| e.to_string())?;
    std::fs::write(dir.join("summary.toml"), text).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pictures and closure.gif share one tension scale, the one that covers both:
    /// the movie's frames run past the last picture (the purse string keeps tightening),
    /// so a scale of the pictures alone would saturate them.
    #[test]
    fn pictures_and_movie_share_the_run_tension_scale() {
        let mut c = Config::default();
        c.tissue.rings = 4;
        c.protocol.recoil_duration = 60.0;
        c.protocol.t_end = 300.0;
        c.output.data_file = None;
        let dir = std::env::temp_dir().join(format!("epimech-scale-{}", std::process::id()));
        let mut out = RunOutputs::new(&dir, &c).unwrap();
        protocol::run(&c, &mut out, &AtomicBool::new(false)).unwrap();
        let kept = out.kept().unwrap();
        let pictures = TensionScale::of(kept.shots.iter().flatten());
        let frames = TensionScale::of(&kept.frames);
        let run = kept.tension_scale();
        assert!(kept.shots[0].is_some() && kept.frames.len() > 2);
        assert_eq!(run.max, pictures.max.max(frames.max));
        assert!(run.max >= frames.max && run.max >= pictures.max);
        let _ = std::fs::remove_dir_all(dir);
    }
}
