//! The `epimech` command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use epimech::app::run::run_to_dir;
use epimech::config::{default_toml, Config};
use epimech::output::StepRecord;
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

#[derive(Subcommand)]
enum Command {
    /// Run the wound protocol: precondition, ablate, recoil, purse string, closure.
    Run {
        /// Configuration file (TOML); without it the embedded default (paper Table 1).
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// Override a key, e.g. --set material.k_v=4 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Print the full default configuration, every key commented.
    Config,
    /// Sweep one or two configuration keys; runs in parallel and resumes.
    Sweep {
        /// Sweep file (TOML).
        spec: PathBuf,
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
    /// Fit the model to a measured wound-area series.
    Fit {
        #[arg(long)]
        data: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long, default_value = "out/fit")]
        out: PathBuf,
    },
    /// Fit, analyse the residual, try candidate effects and report.
    Diagnose {
        #[arg(long)]
        data: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long, default_value = "out/diagnose")]
        out: PathBuf,
    },
}

fn load(config: Option<&PathBuf>, set: &[String]) -> Result<Config> {
    let mut c = match config {
        Some(p) => Config::from_file(p).with_context(|| format!("reading {}", p.display()))?,
        None => Config::default(),
    };
    for s in set {
        c = c.with_assignment(s).with_context(|| format!("--set {s}"))?;
    }
    Ok(c)
}

fn cancel_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // A second Ctrl-C is not caught, so a stuck run can still be killed.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::Relaxed));
    flag
}

fn progress(t_end: f64) -> Box<dyn FnMut(&StepRecord)> {
    if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(t_end as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {pos}/{len} s")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Box::new(move |r: &StepRecord| {
            bar.set_message(format!("{} A/A_ab={:.3}", r.phase, r.wound_area_rel));
            bar.set_position(r.time_s.max(0.0) as u64);
        })
    } else {
        let mut last = f64::NEG_INFINITY;
        Box::new(move |r: &StepRecord| {
            if r.time_s >= last + 300.0 || r.phase == "precondition" && r.time_s == 0.0 {
                last = r.time_s;
                eprintln!(
                    "t = {:8.0} s  {:12}  A/A_ab = {:.4}  W_E = {:.4}  N_remodel = {}",
                    r.time_s, r.phase, r.wound_area_rel, r.energy_elastic, r.n_remodel
                );
            }
        })
    }
}

/// Errors are printed as their chain of causes, one line, without a backtrace: they are
/// messages for the user, not crashes.
fn main() -> std::process::ExitCode {
    match run_cli() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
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
        Command::Run { config, out, set } => {
            let c = load(config.as_ref(), &set)?;
            let cancel = cancel_flag();
            let start = std::time::Instant::now();
            let (s, warnings) = run_to_dir(&c, &out, &cancel, Some(progress(c.protocol.t_end)))?;
            for w in warnings {
                eprintln!("warning: {w}");
            }
            println!("outputs in {}", out.display());
            println!("cells: {} ({} ablated)", s.cells, s.ablated_cells);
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
            println!("wall time: {:.2} s", start.elapsed().as_secs_f64());
            if !s.completed {
                anyhow::bail!("run did not complete: {}", s.stop_reason);
            }
        }
    }
    Ok(())
}
