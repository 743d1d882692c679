//! Issue 21, resumable runs: a run stopped by Ctrl-C (or killed between two checkpoints)
//! and resumed with `run --resume` ends with every output file of the uninterrupted run,
//! byte for byte (`summary.toml` but its wall time), also with fluidisation; and a
//! checkpoint that is damaged, of another configuration, or of a run that has ended is
//! refused, naming the file.

use epimech::app::checkpoint::{self, CHECKPOINT_FILE};
use epimech::app::folder::{Existing, LOCK_FILE};
use epimech::app::resume::resume_dir;
use epimech::app::run::{run_to_dir, run_to_dir_with};
use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::{logs_in, StepRecord};
use epimech::protocol::{Observer, RecordLog, RunError};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[path = "common/run_files.rs"]
mod run_files;
use run_files::{assert_same_files, files};

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("resume-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small jittered disc whose wound closes through topology changes within a short
/// schedule, with every output on (pictures, VTK in both phases, a small movie), so that
/// each output's state has to survive the checkpoint.
fn small() -> Config {
    let mut c = Config::default();
    c.tissue.rings = 6;
    c.tissue.jitter = 0.15;
    c.purse_string.eps_w = 3.0;
    c.remodel.delta = 0.2;
    c.protocol.recoil_duration = 60.0;
    c.protocol.t_end = 300.0;
    c.output.data_file = None;
    c.output.snapshot_every = 9;
    c.output.movie_frames = 4;
    c.output.movie_width = 64;
    c.output.movie_height = 64;
    c
}

/// The uninterrupted run of `c` in `dir`, with its rows.
fn uninterrupted(c: &Config, dir: &Path) -> Vec<StepRecord> {
    let mut rows = RecordLog::default();
    let never = AtomicBool::new(false);
    let (s, _) = run_to_dir_with(c, dir, &never, None, Existing::Refuse, &mut rows).unwrap();
    assert!(s.completed, "{}", s.stop_reason);
    assert!(
        !dir.join(CHECKPOINT_FILE).exists() && logs_in(dir).is_empty(),
        "an ended run keeps no checkpoint and no snapshot log"
    );
    rows.0
}

/// A progress callback that presses Ctrl-C after row `k`.
fn ctrl_c_after(k: usize, flag: Arc<AtomicBool>) -> Box<dyn FnMut(&StepRecord)> {
    let mut n = 0;
    Box::new(move |_: &StepRecord| {
        n += 1;
        if n == k {
            flag.store(true, Ordering::Relaxed);
        }
    })
}

/// Runs `c` in `dir`, pressing Ctrl-C after each row of `stops` in turn (the first in
/// the run, each later one in the run resumed after the one before), then resumes it
/// to its end; returns the rows the resumed run gives back (all of them).
fn interrupted_and_resumed(c: &Config, dir: &Path, stops: &[usize]) -> Vec<StepRecord> {
    let flag = Arc::new(AtomicBool::new(false));
    let (s, _) = run_to_dir(c, dir, &flag, Some(ctrl_c_after(stops[0], flag.clone()))).unwrap();
    assert_eq!(s.stop_reason, "interrupted");
    for w in stops.windows(2) {
        // One generation of the log: the one the checkpoint names.
        assert!(dir.join(CHECKPOINT_FILE).exists() && logs_in(dir).len() == 1);
        let flag = Arc::new(AtomicBool::new(false));
        let progress = ctrl_c_after(w[1] - w[0], flag.clone());
        let r = resume_dir(dir, &flag, Some(progress), &mut RecordLog::default()).unwrap();
        assert_eq!(
            r.summary.stop_reason, "interrupted",
            "stopped after row {}",
            w[1]
        );
    }
    let never = AtomicBool::new(false);
    let r = resume_dir(dir, &never, None, &mut RecordLog::default()).unwrap();
    assert!(r.summary.completed, "{}", r.summary.stop_reason);
    assert!(!dir.join(CHECKPOINT_FILE).exists() && logs_in(dir).is_empty());
    r.records
}

/// Rows at which to stop: in preconditioning, just after ablation, in closure past the
/// first topology change, and one at random.
fn stops(rows: &[StepRecord]) -> Vec<usize> {
    let n_pre = rows.iter().filter(|r| r.phase == "precondition").count();
    let changed = rows
        .iter()
        .position(|r| r.phase == "closure" && r.n_remodel > 0)
        .expect("a topology change in closure");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let random = rng.gen_range(1..rows.len() - 1);
    vec![n_pre / 2, n_pre + 1, changed + 2, random]
}

#[test]
fn a_run_interrupted_and_resumed_writes_the_files_of_the_uninterrupted_run() {
    let c = small();
    let want = scratch("whole");
    let rows = uninterrupted(&c, &want);
    for (k, stop) in stops(&rows).into_iter().enumerate() {
        let dir = scratch(&format!("stopped-{k}"));
        let resumed = interrupted_and_resumed(&c, &dir, &[stop]);
        assert_same_files(&dir, &want, &format!("stopped after row {stop}"));
        // As text (`{:?}` is exact): the rows before ablation hold NaN.
        assert_eq!(
            format!("{resumed:?}"),
            format!("{rows:?}"),
            "stopped after row {stop}"
        );
    }
    // Stopped three times, each time resumed.
    let s = stops(&rows);
    let dir = scratch("stopped-thrice");
    interrupted_and_resumed(&c, &dir, &[s[0], s[1], s[2]]);
    assert_same_files(&dir, &want, "stopped three times");
}

#[test]
fn a_fluidised_run_interrupted_in_closure_and_resumed_is_the_uninterrupted_run() {
    let mut c = small();
    c.effects.fluidisation = 3.0;
    let want = scratch("fluidised-whole");
    let rows = uninterrupted(&c, &want);
    let s = stops(&rows);
    let dir = scratch("fluidised-stopped");
    interrupted_and_resumed(&c, &dir, &[s[2]]);
    assert_same_files(&dir, &want, "fluidised, stopped in closure");
}

/// Copies the run's folder as a kill would leave it after row `at`: rows past the last
/// checkpoint on disk, no summary, a lock of a process that is gone.
struct KillAfter {
    dir: PathBuf,
    copy: PathBuf,
    at: usize,
    seen: usize,
}

impl Observer for KillAfter {
    fn record(&mut self, _: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.seen += 1;
        if self.seen == self.at {
            copy_dir(&self.dir, &self.copy);
            std::fs::remove_file(self.copy.join(LOCK_FILE)).unwrap();
        }
        Ok(())
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let target = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &target);
        } else {
            std::fs::copy(&p, &target).unwrap();
        }
    }
}

#[test]
fn a_run_killed_after_a_checkpoint_resumes_from_it() {
    // A checkpoint after every step: the run, paused for each, writes the files of the
    // run without checkpoints (but its configuration, which names the cadence).
    let mut c = small();
    c.output.checkpoint_every_s = 1e-9;
    let want = scratch("kill-whole");
    let copy = scratch("killed");
    let none = scratch("kill-no-checkpoints");
    let mut none_c = c.clone();
    none_c.output.checkpoint_every_s = 0.0;
    uninterrupted(&none_c, &none);
    // Killed while row 110 is written (after ablation; 87 rows of preconditioning): the
    // row is on disk, the checkpoint is the one after row 109.
    let mut kill = KillAfter {
        dir: want.clone(),
        copy: copy.clone(),
        at: 110,
        seen: 0,
    };
    let never = AtomicBool::new(false);
    let (s, _) = run_to_dir_with(&c, &want, &never, None, Existing::Refuse, &mut kill).unwrap();
    assert!(s.completed && kill.seen > kill.at, "{} rows", kill.seen);
    assert!(copy.join(CHECKPOINT_FILE).exists() && !copy.join("summary.toml").exists());
    let r = resume_dir(&copy, &never, None, &mut RecordLog::default()).unwrap();
    assert!(r.summary.completed, "{}", r.summary.stop_reason);
    assert_same_files(&copy, &want, "killed after row 110");
    let (mut with, mut without) = (files(&want), files(&none));
    for config_named in ["config.toml", "summary.toml"] {
        with.remove(config_named);
        without.remove(config_named);
    }
    assert!(with == without, "a run with checkpoints wrote other files");
}

/// `c` run in a folder `name` and stopped by Ctrl-C after row `at`.
fn stopped_after(c: &Config, name: &str, at: usize) -> PathBuf {
    let dir = scratch(name);
    let flag = Arc::new(AtomicBool::new(false));
    run_to_dir(c, &dir, &flag, Some(ctrl_c_after(at, flag.clone()))).unwrap();
    assert!(dir.join(CHECKPOINT_FILE).exists());
    dir
}

/// A run of `small()` stopped by Ctrl-C after its 30th row, for the refusals.
fn stopped(name: &str) -> PathBuf {
    stopped_after(&small(), name, 30)
}

/// The one snapshot log of a stopped run's folder (of whichever generation).
fn the_log(dir: &Path) -> PathBuf {
    let logs = logs_in(dir);
    assert_eq!(logs.len(), 1, "{logs:?}");
    dir.join(&logs[0])
}

fn size(path: &Path) -> u64 {
    std::fs::metadata(path).unwrap().len()
}

/// The movie's snapshots are in the log, not in the checkpoint: a movie keeping ten
/// times the frames grows the log by tens of snapshots, and the checkpoint by their
/// places only (less than a tenth of what the log grows by: two snapshots' worth).
#[test]
fn the_checkpoint_holds_the_movie_snapshots_places_not_the_snapshots() {
    let few = small();
    let mut many = few.clone();
    many.output.movie_frames = 40;
    let stop = |c: &Config, name| {
        let rows = uninterrupted(c, &scratch(&format!("{name}-whole")));
        stopped_after(c, name, rows.len() - 5)
    };
    let (a, b) = (stop(&few, "frames-4"), stop(&many, "frames-40"));
    let log = |d: &Path| size(&the_log(d));
    let ck = |d: &Path| size(&d.join(CHECKPOINT_FILE));
    assert!(log(&b) > log(&a), "{} {}", log(&b), log(&a));
    let grew = ck(&b).saturating_sub(ck(&a));
    assert!(
        grew < (log(&b) - log(&a)) / 10,
        "checkpoint {} -> {}, log {} -> {}",
        ck(&a),
        ck(&b),
        log(&a),
        log(&b)
    );
}

#[test]
fn a_snapshot_log_cut_short_is_refused_naming_it() {
    let dir = stopped_after(&small(), "log-short", 110);
    let name = the_log(&dir)
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .to_owned();
    refused_cut_in_half(&dir, &name);
}

/// Cuts `dir/name` to half its length and asserts that a resume is refused, naming the
/// file as damaged.
fn refused_cut_in_half(dir: &Path, name: &str) {
    let path = dir.join(name);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = refusal(dir);
    assert!(
        e.contains(&path.display().to_string()) && e.contains("damaged"),
        "{e}"
    );
}

/// The message of a refused resume of `dir`.
fn refusal(dir: &Path) -> String {
    let never = AtomicBool::new(false);
    match resume_dir(dir, &never, None, &mut RecordLog::default()) {
        Err(e @ (RunError::Resume(_) | RunError::Config(_))) => e.to_string(),
        Err(e) => panic!("not a refusal: {e}"),
        Ok(_) => panic!("resumed"),
    }
}

#[test]
fn a_damaged_checkpoint_is_refused_naming_the_file() {
    let dir = stopped("damaged");
    let ck = dir.join(CHECKPOINT_FILE);
    refused_cut_in_half(&dir, CHECKPOINT_FILE);
    std::fs::write(&ck, b"not a checkpoint").unwrap();
    let e = refusal(&dir);
    assert!(e.contains("not a readable checkpoint"), "{e}");
    std::fs::remove_file(&ck).unwrap();
    let e = refusal(&dir);
    assert!(e.contains("no checkpoint"), "{e}");
    // The refusals changed nothing: the rows are those of the stopped run.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 31);
}

#[test]
fn a_checkpoint_of_another_configuration_or_version_is_refused() {
    let dir = stopped("changed");
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let changed = text.replace("eps_w = 3.0", "eps_w = 2.5");
    assert_ne!(changed, text, "no eps_w = 3.0 in\n{text}");
    std::fs::write(&path, &changed).unwrap();
    let e = refusal(&dir);
    assert!(
        e.contains("another configuration") && e.contains(&path.display().to_string()),
        "{e}"
    );
    std::fs::write(&path, &text).unwrap();
    let mut c = checkpoint::read(&dir).unwrap();
    c.version = "0.0.0-other".into();
    checkpoint::write(&dir, &c).unwrap();
    let e = refusal(&dir);
    assert!(e.contains("written by epimech 0.0.0-other"), "{e}");
}

/// Issue 21: a checkpoint written by another build (other sources: the model may differ)
/// is refused naming both builds, and so is one whose configuration this build reads
/// otherwise than the build that wrote it.
#[test]
fn a_checkpoint_of_another_build_is_refused_naming_both() {
    let dir = stopped("other-build");
    let mut c = checkpoint::read(&dir).unwrap();
    let (build, digest) = (c.build.clone(), c.config_digest.clone());
    assert_eq!(build, checkpoint::BUILD);
    c.build = "src-0123456789abcdef".into();
    c.git_revision = "feedc0ffee00".into();
    checkpoint::write(&dir, &c).unwrap();
    let e = refusal(&dir);
    for part in [
        "src-0123456789abcdef, git feedc0ffee00",
        checkpoint::BUILD,
        "another build",
    ] {
        assert!(e.contains(part), "{part} not in: {e}");
    }
    c.build = build;
    c.config_digest = "fnv1a64:0000000000000000".into();
    checkpoint::write(&dir, &c).unwrap();
    let e = refusal(&dir);
    assert!(
        e.contains("this build reads") && e.contains(&digest) && e.contains("0000000000000000"),
        "{e}"
    );
    // Put back as written, the checkpoint resumes.
    c.config_digest = digest;
    checkpoint::write(&dir, &c).unwrap();
    let never = AtomicBool::new(false);
    let r = resume_dir(&dir, &never, None, &mut RecordLog::default()).unwrap();
    assert!(r.summary.completed, "{}", r.summary.stop_reason);
}

#[test]
fn a_run_that_has_ended_is_not_resumed() {
    let dir = scratch("ended");
    let (s, _) = run_to_dir(&small(), &dir, &AtomicBool::new(false), None).unwrap();
    let e = refusal(&dir);
    assert!(
        e.contains("has ended") && e.contains(&s.stop_reason) && e.contains("summary.toml"),
        "{e}"
    );
}

/// The movie's thinning and each checkpoint's logging of the snapshots held in memory
/// leave dead records; at a checkpoint where they outweigh the live ones the log is
/// rewritten as its next generation. With a checkpoint after every step, a run stopped
/// in closure has a compacted log; stale generations beside it (a kill between a
/// compaction and the removal of the old log, or before its checkpoint) are removed when
/// it resumes; stopped again and resumed to the end, it writes the uninterrupted run's
/// files, byte for byte.
#[test]
fn a_log_mostly_dead_is_compacted_at_a_checkpoint_and_the_outputs_stay_the_same() {
    let mut c = small();
    c.output.checkpoint_every_s = 1e-9;
    let want = scratch("compact-whole");
    let rows = uninterrupted(&c, &want);
    // Late in closure (the logs are written from ablation on): compacted by then.
    let first = rows.len() - 10;
    let dir = stopped_after(&c, "compact", first);
    let log = the_log(&dir);
    let name = log.file_name().unwrap().to_str().unwrap().to_owned();
    let generation = epimech::output::log_generation(&name).unwrap();
    assert!(generation >= 1, "{name}: the log was never compacted");
    for stale in [0, generation + 1, generation + 7] {
        std::fs::copy(&log, dir.join(epimech::output::log_name(stale))).unwrap();
    }
    let flag = Arc::new(AtomicBool::new(false));
    let progress = ctrl_c_after(3, flag.clone());
    let r = resume_dir(&dir, &flag, Some(progress), &mut RecordLog::default()).unwrap();
    assert_eq!(r.summary.stop_reason, "interrupted");
    let log = the_log(&dir); // one log: the stale generations are gone
    let later = epimech::output::log_generation(log.file_name().unwrap().to_str().unwrap());
    assert!(
        later >= Some(generation),
        "{log:?} after generation {generation}"
    );
    let never = AtomicBool::new(false);
    let r = resume_dir(&dir, &never, None, &mut RecordLog::default()).unwrap();
    assert!(r.summary.completed, "{}", r.summary.stop_reason);
    assert!(logs_in(&dir).is_empty());
    assert_same_files(&dir, &want, "compacted, stopped twice");
}
