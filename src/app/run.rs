//! `epimech run`: the wound protocol with time series, VTK snapshots and pictures.

use super::checkpoint::{self, Checkpoint};
use super::folder::{claim, Existing};
use crate::config::Config;
use crate::data::Series;
use crate::model::protocol::{Progress as ModelProgress, Protocol};
use crate::model::Tissue;
use crate::output::{
    draw_tissue_scaled, plot_lines, write_movie, LineSeries, MovieRecorder, SeriesStyle, Snapshot,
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
/// keeps the four snapshots of Fig 6 for pictures.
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
    after_ablation: Option<Snapshot>,
    peak: Option<(f64, Snapshot)>,
    ten_min: Option<Snapshot>,
    last: Option<Snapshot>,
    keep_pictures: bool,
    movie: Option<MovieRecorder>,
    pub progress: Option<Progress>,
}

/// What the outputs of a run hold between two steps, for its checkpoint: how much of
/// `timeseries.csv` is written, the rows, the VTK series and the snapshots kept for the
/// pictures and the movie.
#[derive(Serialize, Deserialize)]
pub struct OutputsState {
    timeseries_bytes: u64,
    steps: usize,
    records: Vec<StepRecord>,
    vtk: Option<Vec<(f64, String)>>,
    vtk_pre: Option<Vec<(f64, String)>>,
    after_ablation: Option<Snapshot>,
    peak: Option<(f64, Snapshot)>,
    ten_min: Option<Snapshot>,
    last: Option<Snapshot>,
    movie: Option<MovieRecorder>,
}

impl RunOutputs {
    pub fn new(dir: &Path, config: &Config) -> Result<Self, RunError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::Observer(format!("cannot create {}: {e}", dir.display())))?;
        let series =
            TimeSeriesWriter::in_dir(dir).map_err(|e| RunError::Observer(e.to_string()))?;
        Ok(Self::over(dir, config, series))
    }

    /// The outputs of a stopped run in `dir` as its checkpoint left them: the rows and
    /// VTK files written after it are dropped, and the run goes on appending.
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
        o.after_ablation = s.after_ablation;
        o.peak = s.peak;
        o.ten_min = s.ten_min;
        o.last = s.last;
        if o.movie.is_some() {
            o.movie = s.movie;
        }
        Ok(o)
    }

    /// The state of the outputs now, for a checkpoint.
    pub fn state(&self) -> Result<OutputsState, String> {
        Ok(OutputsState {
            timeseries_bytes: self.series.written_bytes().map_err(|e| e.to_string())?,
            steps: self.steps,
            records: self.records.clone(),
            vtk: self.vtk.as_ref().map(|v| v.entries().to_vec()),
            vtk_pre: self.vtk_pre.as_ref().map(|v| v.entries().to_vec()),
            after_ablation: self.after_ablation.clone(),
            peak: self.peak.clone(),
            ten_min: self.ten_min.clone(),
            last: self.last.clone(),
            movie: self.movie.clone(),
        })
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
            after_ablation: None,
            peak: None,
            ten_min: None,
            last: None,
            keep_pictures: o.pictures,
            movie: o.movie.then(|| MovieRecorder::new(o.movie_frames)),
            progress: None,
        }
    }
}

impl RunOutputs {
    /// One tension scale for the run's pictures and its movie, so that all their colours
    /// compare: the scale that covers the pictures' snapshots and the movie's frames.
    pub fn tension_scale(&self) -> TensionScale {
        let shots = [
            self.after_ablation.as_ref(),
            self.peak.as_ref().map(|p| &p.1),
            self.ten_min.as_ref(),
            self.last.as_ref(),
        ];
        let frames = self.movie.as_ref().map(|m| m.frames()).unwrap_or_default();
        TensionScale::of(shots.into_iter().flatten().chain(frames))
    }

    /// The Fig 6 pictures that a run cannot have, and why: the README lists all four.
    pub fn picture_notes(&self, s: &Summary) -> Vec<(String, String)> {
        let end = match s.closure_time_s {
            Some(t) => format!("the wound closed at {t:.0} s"),
            None => format!("the run ended ({})", s.stop_reason),
        };
        let mut notes = Vec::new();
        let mut missing = |name: &str, why: String| notes.push((name.to_owned(), why));
        if self.after_ablation.is_none() {
            missing("tissue_after_ablation", format!("{end} before ablation"));
        }
        if self.peak.is_none() {
            missing(
                "tissue_peak_recoil",
                format!("{end} before any recoil step"),
            );
        }
        if self.ten_min.is_none() {
            missing("tissue_10min", format!("{end}, before t = 10 min"));
        }
        if self.last.is_none() {
            missing(
                "tissue_before_closure",
                format!("{end} with no wound drawn"),
            );
        }
        notes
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
            if let Some(m) = self.movie.as_mut().filter(|_| post) {
                m.offer(snap.clone());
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
                if self.after_ablation.is_none() {
                    self.after_ablation = Some(snap.clone());
                }
                if r.phase == "recoil" && self.peak.as_ref().is_none_or(|p| r.wound_area_rel > p.0)
                {
                    self.peak = Some((r.wound_area_rel, snap.clone()));
                }
                if self.ten_min.is_none() && r.time_s >= 600.0 {
                    self.ten_min = Some(snap.clone());
                }
                if tissue.wound_loop().is_some() {
                    self.last = Some(snap);
                }
            }
        }
        if let Some(p) = self.progress.as_mut() {
            p(r);
        }
        Ok(())
    }
}

/// Pictures of a finished run: Fig 6-style snapshots, A(t)/A(t_ab) with the measured
/// curve, and W_E(t). Returns warnings (e.g. a missing data file), never fails the run.
pub fn write_pictures(out: &RunOutputs, config: &Config) -> Vec<String> {
    let mut warnings = Vec::new();
    let warn = |w: &mut Vec<String>, r: Result<(), crate::output::OutputError>| {
        if let Err(e) = r {
            w.push(e.to_string());
        }
    };
    let d = &out.dir;
    let shots = [
        (
            "tissue_after_ablation",
            "just after ablation",
            &out.after_ablation,
        ),
        (
            "tissue_peak_recoil",
            "at maximum recoil",
            &out.peak.as_ref().map(|p| p.1.clone()),
        ),
        ("tissue_10min", "at 10 min", &out.ten_min),
        ("tissue_before_closure", "just before closure", &out.last),
    ];
    let scale = out.tension_scale();
    for (name, what, snap) in &shots {
        if let Some(s) = snap {
            warn(
                &mut warnings,
                draw_tissue_scaled(s, d.join(name), what, scale),
            );
        }
    }
    let post: Vec<&StepRecord> = out
        .records
        .iter()
        .filter(|r| r.phase != "precondition")
        .collect();
    let (area, measured) = wound_area_curves(&post, config);
    warnings.extend(measured.err());
    warn(
        &mut warnings,
        plot_lines(
            d.join("wound_area"),
            "Wound area",
            "time after ablation (min)",
            "A / A(t_ab) (%)",
            &area,
        ),
    );
    let energy = vec![LineSeries::new(
        "W_E",
        post.iter()
            .map(|r| (r.time_s / 60.0, r.energy_elastic))
            .collect(),
        SeriesStyle::Line,
    )];
    warn(
        &mut warnings,
        plot_lines(
            d.join("energy"),
            "Elastic energy",
            "time after ablation (min)",
            "W_E",
            &energy,
        ),
    );
    warnings
}

/// The model's A(t)/A(t_ab) after ablation in %, and the measured series of
/// `output.data_file` when there is one; the error says why the measured curve is not
/// drawn.
fn wound_area_curves(
    post: &[&StepRecord],
    config: &Config,
) -> (Vec<LineSeries>, Result<(), String>) {
    let mut series = vec![LineSeries::new(
        "model",
        post.iter()
            .map(|r| (r.time_s / 60.0, 100.0 * r.wound_area_rel))
            .collect(),
        SeriesStyle::Line,
    )];
    let Some(setting) = &config.output.data_file else {
        return (series, Ok(()));
    };
    match Series::from_setting(setting) {
        Ok(s) => {
            let pts = s
                .times_s
                .iter()
                .zip(&s.values)
                .map(|(t, v)| (t / 60.0, 100.0 * v))
                .collect();
            series.push(LineSeries::new(
                format!("measured ({})", s.source),
                pts,
                SeriesStyle::Points,
            ));
            (series, Ok(()))
        }
        Err(e) => (series, Err(format!("measured curve not drawn: {e}"))),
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
    finish(&out, config, summary, 0.0, start)
}

/// Writes what a run computed, whatever happened (the VTK collection, the pictures and
/// the movie), then, if it did not fail, `summary.toml` with the wall time since `start`
/// and `wall_before` seconds of the run's earlier parts.
pub(super) fn finish(
    out: &RunOutputs,
    config: &Config,
    summary: Result<Summary, RunError>,
    wall_before: f64,
    start: Instant,
) -> Result<(Summary, Vec<String>), RunError> {
    let dir = &out.dir;
    let mut warnings = Vec::new();
    for v in [&out.vtk, &out.vtk_pre].into_iter().flatten() {
        if let Err(e) = v.write_collection() {
            warnings.push(e.to_string());
        }
    }
    if config.output.pictures {
        warnings.extend(write_pictures(out, config));
    }
    if let Some(m) = &out.movie {
        let frames = m.frames();
        let size = (config.output.movie_width, config.output.movie_height);
        if let Err(e) = (!frames.is_empty())
            .then(|| write_movie(dir.join("closure.gif"), &frames, size, out.tension_scale()))
            .transpose()
        {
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
    write_summary(dir, config, &summary, wall, &notes).map_err(RunError::Observer)?;
    Ok((summary, warnings))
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
        out: &RunOutputs,
    ) -> Result<(), RunError> {
        let c = Checkpoint {
            format: checkpoint::CHECKPOINT_FORMAT,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            config_toml: self.config_toml.to_owned(),
            centres_digest: crate::app::sweep::centres_digest(self.config),
            wall_time_s: self.wall_before + self.start.elapsed().as_secs_f64(),
            progress: progress.clone(),
            summary: p.summary.clone(),
            tissue: p.tissue.keyed_state(),
            outputs: out.state().map_err(RunError::Observer)?,
        };
        checkpoint::write(&out.dir, &c).map_err(RunError::Observer)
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
        let pictures = [&out.after_ablation, &out.ten_min, &out.last];
        let pictures = TensionScale::of(pictures.into_iter().flatten());
        let frames = TensionScale::of(out.movie.as_ref().unwrap().frames());
        let run = out.tension_scale();
        assert_eq!(run.max, pictures.max.max(frames.max));
        assert!(run.max >= frames.max && run.max >= pictures.max);
        let _ = std::fs::remove_dir_all(dir);
    }
}
