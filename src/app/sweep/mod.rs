//! `epimech sweep`: the wound protocol over the cartesian product of one or two
//! configuration keys, in parallel, resumable, with a table and pictures of the results.
//!
//! Layout of the output folder:
//! - `sweep.toml`: the sweep as read (base and parameters), for the record;
//! - `<index>_<key=value,...>/`: one folder per run, as `epimech run` writes it, without
//!   pictures or VTK (they cost more than the run on small tissues);
//! - `sweep.csv`: one row per run, in run order;
//! - pictures: closure time and N_remodel maps (two keys), or W_E against time and
//!   against wound area (one key).
//!
//! With `--shard I/N` only a part of the members runs and the table is
//! `shard_I_of_N.csv`; `--merge` joins shards ([`shard`]).
//!
//! A run whose folder holds a complete `summary.toml` written for the same configuration
//! is read back instead of run, and one interrupted mid-run goes on from its checkpoint
//! (as `run --resume` does), so an interrupted or extended sweep only runs what is
//! missing. A run that fails (invalid configuration, a step that does not converge, a
//! panic) is a `failed` row; the other runs go on.

mod plots;
mod shard;
mod table;

pub use plots::write_pictures;
pub use shard::{merge_sweep, Shard};
pub use table::{
    centres_digest, dir_name, read_back, same_run, value_number, value_text, RunResult, Status,
    SweepRow,
};

use super::folder::Existing;
use super::resume::resume_dir;
use super::run::run_to_dir_with;
use super::JobError;
use crate::config::{describe_assignments, Config, SweepSpec};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// How a sweep is carried out (not what it computes).
#[derive(Clone, Debug, Default)]
pub struct SweepOptions {
    /// Worker threads; None = every core.
    pub jobs: Option<usize>,
    /// Set to stop: running members stop at their next step, the rest are not started.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Run only this part of the members (see [`Shard`]).
    pub shard: Option<Shard>,
}

/// What a sweep did.
#[derive(Clone, Debug)]
pub struct SweepReport {
    /// One per run, in run order.
    pub rows: Vec<SweepRow>,
    /// Runs computed in this pass (the others were read back).
    pub ran: usize,
    pub wall_s: f64,
    /// Problems that did not fail a run, e.g. a picture that could not be drawn.
    pub warnings: Vec<String>,
    pub interrupted: bool,
}

impl SweepReport {
    pub fn failed(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.status == Status::Failed)
            .count()
    }
}

/// A member of the sweep: its assignments and its configuration, or why there is none.
pub type Member = (Vec<(String, toml::Value)>, Result<Config, String>);

/// Every member in run order (first key slowest). Unlike [`SweepSpec::runs`], an
/// inadmissible combination is kept as a member with its error, so that one bad corner of
/// a grid is a failed row instead of the end of the sweep.
pub fn members(spec: &SweepSpec) -> Result<Vec<Member>, JobError> {
    spec.check()?;
    let base = spec.base_config()?;
    let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for p in &spec.parameters {
        combos = combos
            .iter()
            .flat_map(|prefix| {
                p.values.iter().map(|v| {
                    let mut c = prefix.clone();
                    c.push((p.key.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    Ok(combos
        .into_iter()
        .map(|a| {
            let config = base.with_values(&a).map(|mut c| {
                c.output.pictures = false;
                c.output.vtk = false;
                c.output.movie = false;
                c
            });
            let config = config.map_err(|e| format!("configuration: {e}"));
            (a, config)
        })
        .collect())
}

/// `epimech sweep SPEC --merge DIR…`: joins the shards in `dirs` into `out`; fails (after
/// writing everything) when a member is in none of them.
pub fn run_merge(spec: &Path, dirs: &[std::path::PathBuf], out: &Path) -> Result<(), JobError> {
    let spec = SweepSpec::from_file(spec)?;
    let (report, missing) = merge_sweep(&spec, dirs, out)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "sweep {}: {} runs merged from {} folders ({} failed, {} missing); results in {}",
        spec.name,
        report.rows.len(),
        dirs.len(),
        report.failed() - missing,
        missing,
        out.join("sweep.csv").display()
    );
    if missing > 0 {
        return Err(format!("{missing} members are in none of the merged folders").into());
    }
    Ok(())
}

/// The `epimech sweep` job: reads `spec`, runs it into `out` on `jobs` threads and prints
/// a short account; Ctrl-C stops it, and running it again resumes.
pub fn run_sweep(spec: &Path, out: &Path, jobs: Option<usize>) -> Result<(), JobError> {
    run_sweep_shard(spec, out, jobs, None)
}

/// [`run_sweep`] of one shard only (`--shard I/N`).
pub fn run_sweep_shard(
    spec: &Path,
    out: &Path,
    jobs: Option<usize>,
    shard: Option<Shard>,
) -> Result<(), JobError> {
    let spec = SweepSpec::from_file(spec)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    // Fails when a handler is already installed (a host program); the sweep then simply
    // cannot be interrupted gracefully.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let opts = SweepOptions {
        jobs,
        cancel: Some(cancel),
        shard,
    };
    let report = run_sweep_spec(&spec, out, &opts)?;
    let table = shard.map_or_else(|| "sweep.csv".to_owned(), |s| s.file_name());
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let reused = report.rows.iter().filter(|r| r.reused).count();
    let not_started = report.rows.len() - report.ran - reused;
    println!(
        "sweep {}: {} runs ({} computed, {} read back, {} not run; {} failed) in {:.1} s; \
         results in {}",
        spec.name,
        report.rows.len(),
        report.ran,
        reused,
        not_started,
        report.failed(),
        report.wall_s,
        out.join(table).display()
    );
    if report.interrupted {
        return Err("sweep interrupted; run the same command again to resume".into());
    }
    if report.failed() == report.rows.len() {
        return Err(format!(
            "every run of the sweep failed ({} runs); see the reasons in {}",
            report.rows.len(),
            out.join("sweep.csv").display()
        )
        .into());
    }
    Ok(())
}

/// Runs `spec` into `out` (see the module documentation) and returns its rows.
pub fn run_sweep_spec(
    spec: &SweepSpec,
    out: &Path,
    opts: &SweepOptions,
) -> Result<SweepReport, JobError> {
    let start = Instant::now();
    let members = members(spec)?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    std::fs::write(out.join("sweep.toml"), toml::to_string_pretty(spec)?)
        .map_err(|e| format!("{}: {e}", out.join("sweep.toml").display()))?;
    let jobs = opts
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let never = Arc::new(AtomicBool::new(false));
    let cancel = opts.cancel.as_ref().unwrap_or(&never);
    let n = members.len();
    let chosen: Vec<(usize, &Member)> = members
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| s.contains(*i)))
        .collect();
    let progress = Progress::new(chosen.len());
    // The assembly's own parallel loops run inside this pool too, so `jobs` bounds the
    // threads of the whole sweep.
    let rows: Vec<SweepRow> = pool.install(|| {
        chosen
            .par_iter()
            .map(|&(i, m)| {
                let row = run_member(i, n, m, out, cancel);
                progress.done(&row);
                row
            })
            .collect()
    });
    progress.finish();
    let keys: Vec<String> = spec.parameters.iter().map(|p| p.key.clone()).collect();
    // A shard's pictures would show only its part; `--merge` draws them.
    let warnings = match opts.shard {
        Some(s) => {
            table::write_csv(&out.join(s.file_name()), &keys, &rows)?;
            Vec::new()
        }
        None => {
            table::write_csv(&out.join("sweep.csv"), &keys, &rows)?;
            write_pictures(out, &keys, &rows)
        }
    };
    Ok(SweepReport {
        ran: rows.iter().filter(|r| r.started).count(),
        interrupted: cancel.load(Ordering::Relaxed),
        rows,
        wall_s: start.elapsed().as_secs_f64(),
        warnings,
    })
}

fn run_member(
    index: usize,
    n_runs: usize,
    (assignments, config): &Member,
    out: &Path,
    cancel: &AtomicBool,
) -> SweepRow {
    let name = dir_name(index, n_runs, assignments);
    let dir = out.join(&name);
    let mut row = SweepRow::pending(index, name, assignments, false);
    let config = match config {
        Ok(c) => c,
        Err(e) => return row.refused(out, e),
    };
    if let Some((result, wall)) = read_back(&dir, config) {
        row.reused = true;
        row.wall_s = wall;
        set_result(&mut row, result);
        return row;
    }
    if cancel.load(Ordering::Relaxed) {
        row.reason = "not run: interrupted".into();
        return row;
    }
    let start = Instant::now();
    row.started = true;
    // A panic inside one run (a model bug met at some corner of the grid) must not take
    // the other runs down with it.
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let resumed = resume_member(&dir, config, cancel);
        row.resumed = resumed.is_some();
        // The sweep owns its members' folders: one that is not reusable is redone.
        resumed.unwrap_or_else(|| {
            run_to_dir_with(
                config,
                &dir,
                cancel,
                None,
                Existing::Replace,
                &mut crate::protocol::RecordLog::default(),
            )
        })
    }));
    row.wall_s = start.elapsed().as_secs_f64();
    record_outcome(&mut row, outcome, &dir, config);
    row
}

/// What a member's run (or its panic) left, into its row.
fn record_outcome(
    row: &mut SweepRow,
    outcome: std::thread::Result<MemberRun>,
    dir: &Path,
    config: &Config,
) {
    match outcome {
        Ok(Ok((summary, _warnings))) => {
            // Taken from the file when possible, so that this pass and a resumed one
            // report the same numbers, wall time included.
            let fresh = read_back(dir, config)
                .or_else(|| RunResult::from_summary(&summary).map(|r| (r, row.wall_s)));
            match fresh {
                Some((r, wall)) => {
                    row.wall_s = wall;
                    set_result(row, r);
                }
                None => row.reason = "summary could not be read".into(),
            }
        }
        Ok(Err(e)) => row.reason = e.to_string(),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            row.reason = format!("panicked: {msg}");
        }
    }
}

/// What one member's run returns: its summary and warnings, or why it stopped.
type MemberRun = Result<(crate::protocol::Summary, Vec<String>), crate::protocol::RunError>;

/// A member that an earlier pass left interrupted, gone on from its checkpoint: None when
/// `dir` holds no checkpoint of this member's configuration (its `config.toml` is not the
/// one this member writes) or the checkpoint is refused (damaged, of another build), so
/// that the member is run again from the start.
fn resume_member(dir: &Path, config: &Config, cancel: &AtomicBool) -> Option<MemberRun> {
    use crate::protocol::RunError;
    if !dir.join(super::checkpoint::CHECKPOINT_FILE).is_file() {
        return None;
    }
    let written = std::fs::read_to_string(dir.join("config.toml")).ok()?;
    if written != config.to_commented_toml() {
        return None;
    }
    let mut rows = crate::protocol::RecordLog::default();
    match resume_dir(dir, cancel, None, &mut rows) {
        Ok(r) => Some(Ok((r.summary, r.warnings))),
        Err(RunError::Resume(_) | RunError::Config(_)) => None,
        Err(e) => Some(Err(e)),
    }
}

fn set_result(row: &mut SweepRow, r: RunResult) {
    if r.completed {
        row.status = Status::Ok;
    } else {
        row.reason = r.stop_reason.clone();
    }
    row.result = Some(r);
}

/// A bar on a terminal; elsewhere (logs, CI) one plain line per finished run.
struct Progress {
    bar: Option<ProgressBar>,
    count: Mutex<usize>,
    total: usize,
}

impl Progress {
    fn new(total: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template("{spinner} [{bar:40}] {pos}/{len} runs {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        });
        Progress {
            bar,
            count: Mutex::new(0),
            total,
        }
    }

    fn done(&self, row: &SweepRow) {
        let mut count = self.count.lock().unwrap_or_else(|e| e.into_inner());
        *count += 1;
        let outcome = match (row.status, row.closure_time_s()) {
            (Status::Ok, Some(t)) => format!("closed at {t:.0} s"),
            (Status::Ok, None) => "not closed".to_owned(),
            (Status::Failed, _) => format!("FAILED: {}", row.reason),
        };
        let line = format!(
            "[{}/{}] {} {}{} ({:.1} s)",
            *count,
            self.total,
            describe_assignments(&row.assignments),
            outcome,
            if row.reused {
                ", read back"
            } else if row.resumed {
                ", resumed from its checkpoint"
            } else {
                ""
            },
            row.wall_s
        );
        match &self.bar {
            Some(b) => {
                if row.status == Status::Failed {
                    b.println(&line);
                }
                b.set_message(describe_assignments(&row.assignments));
                b.inc(1);
            }
            None => eprintln!("{line}"),
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
