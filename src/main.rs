//! The `epimech` command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use epimech::app::check::check_run;
use epimech::app::folder::Existing;
use epimech::app::pace::Pace;
use epimech::app::run::run_to_dir_with;
use epimech::config::{default_toml, parse_assignment, Config, SizeEstimate};
use epimech::output::StepRecord;
use epimech::protocol;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "epimech",
    version,
    about = "Epithelial wound-healing mechanics (hybrid cell-centre/vertex model)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

const DATA_HELP: &str = "Measured wound-area series (CSV). Header names carry the units: \
    time_min or time_s (time after ablation, ≥ 0, increasing), area_percent or area_rel \
    (area over the area at the first frame after ablation), optionally std_percent or \
    std_rel; lines starting with # are comments. `embedded` is the measured series built \
    into the program, data/wing_disc_wound_area.csv";

const CONFIG_HELP: &str = "Base configuration (TOML, as `epimech config` prints it); without \
    it the embedded default (paper Table 1). Relative paths inside it are relative to it";

#[derive(clap::Args)]
struct RunArgs {
    /// Configuration file (TOML); without it the embedded default (paper Table 1).
    /// Relative paths inside it are relative to it.
    config: Option<PathBuf>,
    /// Output folder; one that holds an earlier run is refused unless --force.
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// Override a key, e.g. --set material.k_v=4 (repeatable; all are applied before
    /// the result is validated; paths are relative to the working directory).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Replace the outputs of an earlier run in --out.
    #[arg(long)]
    force: bool,
    /// Run a tissue above tissue.max_cells (up to the hard limit and the memory of
    /// this machine).
    #[arg(long)]
    allow_large: bool,
    /// Validate the configuration, then run up to the first frame after ablation
    /// (preconditioning included) and stop, writing nothing: the wound is tried on the
    /// tissue the run ablates. Ctrl-C ends the check after the initial tissue's.
    #[arg(long)]
    check: bool,
    /// Go on with the interrupted run in DIR from its checkpoint (checkpoint.cbor), with
    /// the configuration it stored (DIR/config.toml); its outputs end as an
    /// uninterrupted run's.
    #[arg(
        long,
        value_name = "DIR",
        conflicts_with_all = ["config", "out", "set", "force", "allow_large", "check"]
    )]
    resume: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the wound protocol: precondition, ablate, recoil, purse string, closure.
    Run(RunArgs),
    /// Print the full default configuration, every key commented.
    Config,
    /// Sweep one or two configuration keys; runs in parallel and resumes.
    Sweep {
        /// Sweep file (TOML, see examples/studies/); relative paths inside it are
        /// relative to it.
        spec: PathBuf,
        /// Output folder: a sub-folder per run, sweep.csv and pictures; running the same
        /// sweep into it again resumes it.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only members I, I+N, I+2N, … (0 ≤ I < N), e.g. one task of a job array.
        #[arg(long, value_name = "I/N", value_parser = epimech::app::sweep::Shard::parse)]
        shard: Option<epimech::app::sweep::Shard>,
        /// Join the shards' output folders into --out instead of running.
        #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with = "shard")]
        merge: Vec<PathBuf>,
    },
    /// Fit the model to a measured wound-area series (docs/DATA_LOOP.md).
    Fit {
        #[arg(long, help = DATA_HELP)]
        data: PathBuf,
        #[arg(long, help = CONFIG_HELP)]
        config: Option<PathBuf>,
        /// Output folder for the fit's table, report and pictures.
        #[arg(long, default_value = "out/fit")]
        out: PathBuf,
    },
    /// Fit, analyse the residual, try candidate effects and report (docs/DATA_LOOP.md).
    Diagnose {
        #[arg(long, help = DATA_HELP)]
        data: PathBuf,
        #[arg(long, help = CONFIG_HELP)]
        config: Option<PathBuf>,
        /// Output folder for the report, tables and pictures.
        #[arg(long, default_value = "out/diagnose")]
        out: PathBuf,
    },
}

fn load(config: Option<&PathBuf>, set: &[String]) -> Result<Config> {
    let mut c = match config {
        // The error names the file already.
        Some(p) => Config::from_file(p)?,
        None => Config::default(),
    };
    let assignments = set
        .iter()
        .map(|s| parse_assignment(s))
        .collect::<Result<Vec<_>, _>>()?;
    // All --set are applied before validating, so their order does not matter and only
    // the final configuration has to be admissible.
    if !assignments.is_empty() {
        c = c
            .with_values(&assignments)
            .context("the configuration after --set")?;
    }
    // Paths given on the command line are relative to the working directory.
    c.resolve_paths(std::path::Path::new(""));
    Ok(c)
}

/// Ctrl-C for a run: the flag the run polls, and whether it has computed a step yet.
struct Interrupt {
    cancel: Arc<AtomicBool>,
    stepping: Arc<AtomicBool>,
}

impl Interrupt {
    /// Installs the handler. Once the run steps, the first Ctrl-C asks it to stop at its
    /// next step and keep its outputs, and a second one (a step can take long on a large
    /// tissue) ends the program at once. While the tissue is still being built there is
    /// nothing to keep, and a stage of the build (a Delaunay triangulation, the dressing
    /// of a large tissue) can run for minutes without a point at which to stop: the
    /// first Ctrl-C then ends the program at once.
    /// `out`: the run's folder, left as it was when the build is interrupted.
    fn install(out: Option<PathBuf>) -> Self {
        let cancel = Arc::new(AtomicBool::new(false));
        let stepping = Arc::new(AtomicBool::new(false));
        let (f, started) = (cancel.clone(), stepping.clone());
        let _ = ctrlc::set_handler(move || {
            if !started.load(Ordering::Relaxed) {
                if let Some(dir) = &out {
                    epimech::app::folder::forget_unstarted_run(dir);
                }
                eprintln!("interrupt: stopping now, while the tissue is built (no step computed)");
                std::process::exit(130);
            }
            if f.swap(true, Ordering::Relaxed) {
                eprintln!("second interrupt: stopping now; rows written so far are kept");
                std::process::exit(130);
            }
            eprintln!("interrupt: stopping after the current step (Ctrl-C again to stop now)");
        });
        Self { cancel, stepping }
    }

    /// `progress`, marking the run as stepping at its first record.
    fn watch(&self, mut progress: Box<dyn FnMut(&StepRecord)>) -> Box<dyn FnMut(&StepRecord)> {
        let stepping = self.stepping.clone();
        Box::new(move |r: &StepRecord| {
            stepping.store(true, Ordering::Relaxed);
            progress(r);
        })
    }
}

/// Progress in every phase: a bar on a terminal, otherwise a line every 300 s of
/// simulated time and at each change of phase, with the phase's steps per second and the
/// wall time left at most (`app::pace`). Preconditioning has its own clock (the time
/// since it began, as in `timeseries.csv`) and no wound yet.
fn progress(c: &Config) -> Box<dyn FnMut(&StepRecord)> {
    let (t_end, pre_max) = (c.protocol.t_end, c.protocol.precondition_max);
    // A(t) is reported over the area `protocol.normalisation` names.
    let reference = c.protocol.normalisation.symbol();
    let mut pace = Pace::default();
    let mut describe = move |r: &StepRecord| {
        let precondition = r.phase == "precondition";
        let end = if precondition { pre_max } else { t_end };
        let speed = pace
            .update(r, std::time::Instant::now(), end)
            .map_or(String::new(), |s| format!(", {s}"));
        if precondition {
            format!(
                "precondition t = {:.0} of at most {:.0} s, W_E = {:.4}{speed}",
                r.time_s, pre_max, r.energy_elastic
            )
        } else {
            format!(
                "{} t = {:.0} s, A/{reference} = {:.4}, W_E = {:.4}, N_remodel = {}{speed}",
                r.phase, r.time_s, r.wound_area_rel, r.energy_elastic, r.n_remodel
            )
        }
    };
    if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(t_end as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{bar:40}] {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Box::new(move |r: &StepRecord| {
            if r.phase == "precondition" {
                bar.set_length(pre_max.max(1.0) as u64);
            } else {
                bar.set_length(t_end.max(1.0) as u64);
            }
            bar.set_position(r.time_s.max(0.0) as u64);
            bar.set_message(describe(r));
        })
    } else {
        let mut last: Option<(String, f64)> = None;
        Box::new(move |r: &StepRecord| {
            let due = match &last {
                Some((phase, t)) => *phase != r.phase || r.time_s >= t + 300.0,
                None => true,
            };
            // Every row feeds the pace; only the due ones are printed.
            let line = describe(r);
            if due {
                last = Some((r.phase.clone(), r.time_s));
                eprintln!("{line}");
            }
        })
    }
}

/// `epimech run`: the protocol into `--out`, or with `--check` up to its first frame
/// after ablation only.
fn run_command(args: RunArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        return resume_command(dir);
    }
    let mut set = args.set;
    if args.allow_large {
        set.push(format!(
            "tissue.max_cells={}",
            epimech::config::HARD_MAX_NODES as u64
        ));
    }
    let c = load(args.config.as_ref(), &set)?;
    if let Some(size) = SizeEstimate::of_config(&c) {
        eprintln!("size: {size}");
    }
    let interrupt = Interrupt::install((!args.check).then(|| args.out.clone()));
    if args.check {
        return check(&c, &interrupt);
    }
    let start = std::time::Instant::now();
    let existing = if args.force {
        Existing::Replace
    } else {
        Existing::Refuse
    };
    let (s, warnings) = run_to_dir_with(
        &c,
        &args.out,
        &interrupt.cancel,
        Some(interrupt.watch(progress(&c))),
        existing,
        &mut epimech::protocol::RecordLog::default(),
    )?;
    report_run(&args.out, &s, &c, &warnings, start)
}

/// The end of a run on the terminal: warnings, where the outputs are, the summary.
fn report_run(
    out: &std::path::Path,
    s: &epimech::protocol::Summary,
    c: &Config,
    warnings: &[String],
    start: std::time::Instant,
) -> Result<()> {
    for w in warnings {
        eprintln!("warning: {w}");
    }
    println!("outputs in {}", out.display());
    print_summary(s, c);
    println!("wall time: {:.2} s", start.elapsed().as_secs_f64());
    if !s.completed {
        if s.stop_reason == "interrupted" {
            eprintln!("to go on: epimech run --resume {}", out.display());
        }
        anyhow::bail!("run did not complete: {}", s.stop_reason);
    }
    Ok(())
}

/// `epimech run --resume DIR`: the run in DIR from its checkpoint. Ctrl-C before its
/// first step ends the program at once and leaves the folder as it was (the checkpoint
/// is still there to resume from).
fn resume_command(dir: &std::path::Path) -> Result<()> {
    let start = std::time::Instant::now();
    let interrupt = Interrupt::install(None);
    let c = Config::from_file(dir.join("config.toml"))?;
    let r = epimech::app::resume::resume_dir(
        dir,
        &interrupt.cancel,
        Some(interrupt.watch(progress(&c))),
        &mut epimech::protocol::RecordLog::default(),
    )?;
    report_run(dir, &r.summary, &r.config, &r.warnings, start)
}

/// `run --check`: what [`epimech::app::check::check_run`] found, in one line.
fn check(c: &Config, interrupt: &Interrupt) -> Result<()> {
    if c.protocol.precondition_max > 0.0 {
        eprintln!("preconditioning, to try the wound on the tissue the run ablates");
    }
    let found = check_run(c, &interrupt.cancel, Some(interrupt.watch(progress(c))))?;
    let tissue = match found.cells {
        Some(n) => format!(
            "{n} cells; the wound fits the tissue after {:.0} s of preconditioning",
            found.preconditioning_s
        ),
        None => {
            "the wound fits the initial tissue, the one ablated without preconditioning".to_owned()
        }
    };
    println!(
        "configuration accepted: {tissue} ({} cells left after ablation, wound area {:.3})",
        found.cells_after_ablation, found.wound_area
    );
    Ok(())
}

/// The figures of a finished run a user asks for first.
fn print_summary(s: &protocol::Summary, c: &Config) {
    println!("cells: {} ({} ablated)", s.cells, s.ablated_cells);
    if s.steps == 0 || c.protocol.precondition_max == 0.0 {
        println!("preconditioning: none");
    } else {
        println!(
            "preconditioning: {:.0} s, strain deviation {:.2e} ({})",
            s.precondition_time_s,
            s.precondition_strain_deviation,
            if s.precondition_converged {
                "steady"
            } else {
                "NOT steady"
            }
        );
    }
    if !s.precondition_converged && s.ablated_cells > 0 {
        eprintln!(
            "warning: preconditioning did not reach a steady state within \
             protocol.precondition_max = {} s; the wound was made in a tissue that \
             was still relaxing (summary.toml: precondition_converged = false)",
            c.protocol.precondition_max
        );
    }
    println!(
        "peak recoil: {:.3} at {:.0} s",
        s.peak_recoil, s.peak_recoil_time_s
    );
    match (s.closure_time_s, &s.closure_criterion) {
        (Some(t), Some(c)) => println!("closure: {:.0} s ({:.1} min), by {c}", t, t / 60.0),
        _ => println!("closure: none ({})", s.stop_reason),
    }
    println!("N_remodel: {}", s.n_remodel);
    println!("max |A - A0|/A0: {:.3}", s.max_area_change);
    println!(
        "steps: {}, Newton iterations: {}",
        s.steps, s.newton_iterations
    );
}

/// Errors are printed as their chain of causes, one line, without a backtrace: they are
/// messages for the user, not crashes.
fn main() -> std::process::ExitCode {
    match run_cli() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The chain of causes, each once: our error types (thiserror) print their source in
/// their own message, so a cause already quoted by the error above it is skipped.
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !out.contains(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
    }
    out
}

fn run_cli() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Config => print!("{}", default_toml()),
        Command::Sweep {
            spec,
            out,
            jobs,
            shard,
            merge,
        } => if merge.is_empty() {
            epimech::app::sweep::run_sweep_shard(&spec, &out, jobs, shard)
        } else {
            epimech::app::sweep::run_merge(&spec, &merge, &out)
        }
        .map_err(|e| anyhow::anyhow!(e))?,
        Command::Fit { data, config, out } => {
            epimech::app::diagnose::run_fit(&data, config.as_deref(), &out)
                .map_err(|e| anyhow::anyhow!(e))?
        }
        Command::Diagnose { data, config, out } => {
            epimech::app::diagnose::run_diagnose(&data, config.as_deref(), &out)
                .map_err(|e| anyhow::anyhow!(e))?
        }
        Command::Run(args) => run_command(args)?,
    }
    Ok(())
}
