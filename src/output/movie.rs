//! `closure.gif`: the run after ablation as an animation, drawn like the tissue pictures
//! (junctions coloured by tension, cells faintly by A/A0, the wound shaded) with the time
//! in each frame.
//!
//! Frames are drawn with plotters' bitmap backend and encoded with the `gif` crate (the
//! encoder behind plotters' GIF backend) directly, so that they can be drawn in parallel,
//! and indexed into one fixed palette of the known colour maps (`movie_palette`).
//!
//! A run's length is not known in advance (it ends at closure), so [`MovieRecorder`]
//! keeps a bounded, evenly thinned set of snapshots as the run goes: about twice the
//! number of frames whatever the number of steps, in the run's snapshot log
//! (`snapshot_log`), so that memory holds only their places.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::movie_palette::{MoviePalette, WOUND};
use super::picture::{
    area_colour, font, font_ready, tension_colour, tick_label, DrawResult, TensionScale,
};
use super::snapshot::{BarKind, Snapshot};
use super::snapshot_log::{Held, LogEntry, SnapshotLog};
use super::{ensure_parent, OutputError};
use std::collections::BTreeMap;

/// Display time of one frame [ms]; 40 frames make a movie of about five seconds.
const FRAME_MS: u32 = 120;
/// Height of the caption strip above the tissue [pixels].
const CAPTION: u32 = 44;

/// Snapshots for a movie of at most `frames` frames, offered one per step.
#[derive(Debug, Clone)]
pub struct MovieRecorder {
    frames: usize,
    /// Every `every`-th offered snapshot is kept; doubled whenever the store is full.
    every: usize,
    offered: usize,
    /// The kept snapshots, each appended to the log when it was offered.
    kept: Vec<Held>,
    /// The latest snapshot that was not kept, so the movie ends where the run ended: in
    /// memory, logged only when a checkpoint needs it.
    last: Option<Held>,
}

/// A [`MovieRecorder`] in a checkpoint: its counters and the places of its snapshots.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MovieState {
    frames: usize,
    every: usize,
    offered: usize,
    kept: Vec<LogEntry>,
    last: Option<LogEntry>,
}

impl MovieState {
    /// The places in the log of the snapshots it holds.
    pub fn places(&self) -> impl Iterator<Item = LogEntry> + '_ {
        self.kept.iter().chain(&self.last).copied()
    }

    /// The same state over a compacted log: each place as `moved` maps it (every place
    /// of [`MovieState::places`] is a key of it).
    pub fn remap(&mut self, moved: &BTreeMap<LogEntry, LogEntry>) {
        for e in self.kept.iter_mut().chain(&mut self.last) {
            *e = moved[e];
        }
    }
}

impl MovieRecorder {
    pub fn new(frames: usize) -> Self {
        Self {
            frames: frames.max(2),
            every: 1,
            offered: 0,
            kept: Vec::new(),
            last: None,
        }
    }

    /// Takes the snapshot of one step; one that is kept goes to `log` at once.
    pub fn offer(&mut self, snapshot: &Snapshot, log: &mut SnapshotLog) -> Result<(), OutputError> {
        let on_schedule = self.offered % self.every == 0;
        self.offered += 1;
        if !on_schedule {
            self.last = Some(Held::Memory(snapshot.clone()));
            return Ok(());
        }
        self.last = None;
        self.kept.push(Held::Logged(log.append(snapshot)?));
        if self.kept.len() >= 2 * self.frames {
            // The newest one is off the thinned schedule but may be the run's last step.
            self.last = self.kept.pop();
            // Keeping every other one leaves snapshots spaced 2·every steps apart.
            let mut k = 0;
            self.kept.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            self.every *= 2;
        }
        Ok(())
    }

    /// The frames of the movie: `frames` snapshots evenly spaced in steps, from the first
    /// to the last offered (all of them when fewer were offered).
    pub fn frames(&self) -> Vec<&Held> {
        let all: Vec<&Held> = self.kept.iter().chain(self.last.as_ref()).collect();
        if all.len() <= self.frames {
            return all;
        }
        let n = self.frames;
        (0..n)
            .map(|j| all[(j * (all.len() - 1) + (n - 1) / 2) / (n - 1)])
            .collect()
    }

    /// The [`frames`](Self::frames), read back from `log`.
    pub fn load_frames(&self, log: &SnapshotLog) -> Result<Vec<Snapshot>, OutputError> {
        self.frames()
            .into_iter()
            .map(|h| h.load(log).map(std::borrow::Cow::into_owned))
            .collect()
    }

    /// The recorder's state for a checkpoint, logging the snapshot it holds in memory.
    pub fn state(&mut self, log: &mut SnapshotLog) -> Result<MovieState, OutputError> {
        Ok(MovieState {
            frames: self.frames,
            every: self.every,
            offered: self.offered,
            kept: self
                .kept
                .iter_mut()
                .map(|h| h.log_in(log))
                .collect::<Result<_, _>>()?,
            last: self.last.as_mut().map(|h| h.log_in(log)).transpose()?,
        })
    }

    /// The recorder a checkpoint's `state` was taken of, over the same log.
    pub fn from_state(s: MovieState) -> Self {
        Self {
            frames: s.frames,
            every: s.every,
            offered: s.offered,
            kept: s.kept.into_iter().map(Held::Logged).collect(),
            last: s.last.map(Held::Logged),
        }
    }
}

/// Writes `frames` to the GIF `path`, `size` pixels, with one view for the whole movie
/// and the colour scale `tension` (the run's, [`TensionScale::of`] its pictures and
/// frames), so that colours compare between frames and with the run's pictures. Returns
/// the number of frames written.
pub fn write_movie(
    path: impl AsRef<Path>,
    frames: &[&Snapshot],
    size: (u32, u32),
    tension: TensionScale,
) -> Result<usize, OutputError> {
    let path = path.as_ref();
    if frames.is_empty() {
        return Err(OutputError::input(path, "no snapshot to animate"));
    }
    for s in frames {
        s.check().map_err(|m| OutputError::input(path, m))?;
    }
    if !font_ready() {
        return Err(draw_error(
            path,
            "the embedded font could not be registered",
        ));
    }
    let view = View::of(frames, size, tension)
        .ok_or_else(|| OutputError::input(path, "nothing to draw"))?;
    ensure_parent(path)?;
    let (w, h) = (size.0 as u16, size.1 as u16);
    // Frames are drawn and indexed in parallel, then written in order.
    let palette = MoviePalette::new();
    let encoded = frames
        .par_iter()
        .map(|s| {
            let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                root.fill(&WHITE).map_err(|e| draw_error(path, e))?;
                view.paint(&root, s).map_err(|e| draw_error(path, e))?;
                root.present().map_err(|e| draw_error(path, e))?;
            }
            let mut frame = gif::Frame::from_indexed_pixels(w, h, &palette.indices(&rgb), None);
            frame.delay = (FRAME_MS / 10) as u16;
            Ok(frame)
        })
        .collect::<Result<Vec<_>, OutputError>>()?;
    let file = std::fs::File::create(path).map_err(|e| OutputError::io(path, e))?;
    let mut gif = gif::Encoder::new(std::io::BufWriter::new(file), w, h, &palette.bytes())
        .map_err(|e| draw_error(path, e))?;
    gif.set_repeat(gif::Repeat::Infinite)
        .map_err(|e| draw_error(path, e))?;
    for frame in &encoded {
        gif.write_frame(frame).map_err(|e| draw_error(path, e))?;
    }
    Ok(frames.len())
}

fn draw_error(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// What stays fixed across the frames: the pixel mapping and the tension scale.
struct View {
    centre: [f64; 2],
    /// Pixels per unit length.
    scale: f64,
    origin: (i32, i32),
    t_max: f64,
}

impl View {
    fn of(frames: &[&Snapshot], (w, h): (u32, u32), tension: TensionScale) -> Option<Self> {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for (a, b) in frames.iter().filter_map(|s| s.bounds()) {
            for k in 0..2 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
            }
        }
        if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
            return None;
        }
        let (pw, ph) = (w as f64 - 16.0, h.saturating_sub(CAPTION) as f64 - 16.0);
        let scale = (pw / (hi[0] - lo[0]).max(1e-12)).min(ph / (hi[1] - lo[1]).max(1e-12));
        Some(View {
            centre: [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])],
            scale: scale.max(1e-12),
            origin: ((w / 2) as i32, (CAPTION + (h - CAPTION.min(h)) / 2) as i32),
            t_max: tension.max,
        })
    }

    /// Pixel of a point; y points up in the tissue and down on the screen.
    fn px(&self, p: &[f64; 2]) -> (i32, i32) {
        (
            self.origin.0 + ((p[0] - self.centre[0]) * self.scale).round() as i32,
            self.origin.1 - ((p[1] - self.centre[1]) * self.scale).round() as i32,
        )
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: &Snapshot,
    ) -> DrawResult<DB> {
        let poly = |pts: &[[f64; 2]]| pts.iter().map(|p| self.px(p)).collect::<Vec<_>>();
        if let Some(w) = s.wound.as_ref().filter(|w| w.len() >= 3) {
            root.draw(&Polygon::new(poly(w), WOUND.filled()))?;
        }
        for (c, &r) in s.cells.iter().zip(&s.cell_area_ratio) {
            root.draw(&Polygon::new(poly(c), area_colour(r).filled()))?;
        }
        for (kind, width) in [(BarKind::Vertex, 2), (BarKind::WoundEdge, 4)] {
            for b in s.bars.iter().filter(|b| b.kind == kind) {
                let colour = tension_colour(b.tension, self.t_max);
                root.draw(&PathElement::new(
                    vec![self.px(&b.a), self.px(&b.b)],
                    colour.stroke_width(width),
                ))?;
            }
        }
        let minutes = s.time_s / 60.0;
        let time = if s.time_s.abs() < 120.0 {
            format!("t = {:.0} s", s.time_s)
        } else {
            format!("t = {minutes:.1} min")
        };
        let size = f64::from(CAPTION) * 0.42;
        root.draw(&Text::new(
            format!("{time}  ({})", s.phase),
            (8, 4),
            font(size),
        ))?;
        root.draw(&Text::new(
            format!(
                "junction tension: white 0 → red {}",
                tick_label(&self.t_max)
            ),
            (8, 4 + size as i32 + 2),
            font(size * 0.7),
        ))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(t: f64) -> Snapshot {
        Snapshot {
            time_s: t,
            ..Snapshot::default()
        }
    }

    fn log(name: &str) -> SnapshotLog {
        let p = std::env::temp_dir().join(format!("epimech-{name}-{}", std::process::id()));
        SnapshotLog::create(p).unwrap()
    }

    fn times(r: &MovieRecorder, log: &SnapshotLog) -> Vec<f64> {
        let frames = r.load_frames(log).unwrap();
        frames.iter().map(|s| s.time_s).collect()
    }

    #[test]
    fn recorder_keeps_bounded_evenly_spaced_frames_ending_at_the_last_step() {
        let mut log = log("recorder-bounded");
        let mut r = MovieRecorder::new(5);
        for k in 0..1000 {
            r.offer(&snap(k as f64), &mut log).unwrap();
            assert!(r.kept.len() < 10, "store grew to {}", r.kept.len());
        }
        let f = times(&r, &log);
        assert_eq!(f.len(), 5);
        assert_eq!((f[0], f[4]), (0.0, 999.0));
        assert!(f.windows(2).all(|w| w[1] > w[0]), "{f:?}");
        let gaps: Vec<f64> = f.windows(2).map(|w| w[1] - w[0]).collect();
        let (lo, hi) = gaps
            .iter()
            .fold((f64::MAX, 0.0_f64), |(a, b), &g| (a.min(g), b.max(g)));
        assert!(hi < 2.5 * lo, "uneven spacing {gaps:?}");
        log.remove().unwrap();
    }

    #[test]
    fn recorder_with_few_steps_gives_them_all() {
        let mut log = log("recorder-few");
        let mut r = MovieRecorder::new(40);
        for k in 0..7 {
            r.offer(&snap(k as f64), &mut log).unwrap();
        }
        assert_eq!(r.frames().len(), 7);
        log.remove().unwrap();
    }

    /// A recorder rebuilt from its state after any step, over the log cut back to the
    /// state's length, gives the frames of the one that went on.
    #[test]
    fn a_recorder_from_its_state_goes_on_as_the_one_it_was_taken_of() {
        let mut log = log("recorder-state");
        let mut r = MovieRecorder::new(3);
        let mut stops = Vec::new();
        for k in 0..40 {
            r.offer(&snap(k as f64), &mut log).unwrap();
            if k % 7 == 3 {
                stops.push((k, r.state(&mut log).unwrap(), log.len()));
            }
        }
        let want = times(&r, &log);
        let path = log.path().to_path_buf();
        drop(log);
        let whole = std::fs::read(&path).unwrap();
        for (stop, state, len) in stops {
            // Each resume cuts the log back: start from the whole one again.
            std::fs::write(&path, &whole).unwrap();
            let mut log = SnapshotLog::resume(&path, len).unwrap();
            let mut r = MovieRecorder::from_state(state);
            for k in stop + 1..40 {
                r.offer(&snap(k as f64), &mut log).unwrap();
            }
            assert_eq!(times(&r, &log), want, "stopped after {stop}");
        }
        SnapshotLog::resume(&path, 0).unwrap().remove().unwrap();
    }
}
