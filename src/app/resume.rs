//! `epimech run --resume DIR`: an interrupted (or killed) run goes on from its
//! checkpoint, with its own stored configuration, and ends with the outputs an
//! uninterrupted run writes, byte for byte (but the wall time in `summary.toml`, which
//! adds up every part of the run).

use super::checkpoint::{self, CHECKPOINT_FILE};
use super::folder::{claim, Existing};
use super::run::{finish, Drive, Progress, RunOutputs};
use crate::config::{Config, ConfigError};
use crate::model::protocol::Protocol;
use crate::model::Tissue;
use crate::output::StepRecord;
use crate::protocol::{self, Observer, RunError, Summary};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// What a resumed run gives back.
pub struct Resumed {
    /// The run's configuration, its `config.toml`.
    pub config: Config,
    pub summary: Summary,
    pub warnings: Vec<String>,
    /// Every row of the run, those before the checkpoint included, exactly as computed.
    pub records: Vec<StepRecord>,
}

/// Goes on with the run in `dir` from its checkpoint, as [`super::run::run_to_dir_with`]
/// would have gone on had it not stopped, passing the steps after the checkpoint to
/// `extra`. Refused, naming the file and the
/// reason: a run that has ended (`summary.toml` says how), a missing or damaged
/// checkpoint, one of another version, or one whose configuration or centres file is
/// not the run's any more.
pub fn resume_dir(
    dir: &Path,
    cancel: &AtomicBool,
    progress: Option<Progress>,
    extra: &mut dyn Observer,
) -> Result<Resumed, RunError> {
    let start = Instant::now();
    let _lock = claim(dir, Existing::Resume).map_err(RunError::Observer)?;
    let config_path = dir.join("config.toml");
    let config_toml = std::fs::read_to_string(&config_path).map_err(|source| {
        RunError::Config(ConfigError::Io {
            path: config_path.clone(),
            source,
        })
    })?;
    let config = Config::from_toml_str(&config_toml).map_err(|e| {
        RunError::Config(ConfigError::File {
            path: config_path.clone(),
            source: Box::new(e),
        })
    })?;
    refuse_ended(dir)?;
    let c = checkpoint::read(dir).map_err(RunError::Resume)?;
    let ck = dir.join(CHECKPOINT_FILE);
    if c.config_toml != config_toml {
        return Err(RunError::Resume(format!(
            "{}: written for another configuration: {} changed since the checkpoint; put \
             it back as it was, or start a new run",
            ck.display(),
            config_path.display()
        )));
    }
    if c.config_digest != checkpoint::config_digest(&config) {
        return Err(RunError::Resume(format!(
            "{}: written for the configuration {} but this build reads {} as {}; resume \
             it with the build that wrote it, or start a new run",
            ck.display(),
            c.config_digest,
            config_path.display(),
            checkpoint::config_digest(&config)
        )));
    }
    if c.centres_digest != crate::app::sweep::centres_digest(&config) {
        return Err(RunError::Resume(format!(
            "{}: written for other cell centres: the centres file {} changed since the \
             checkpoint (or cannot be read)",
            ck.display(),
            config.tissue.centres_file.as_deref().unwrap_or("")
        )));
    }
    let tissue = Tissue::from_keyed_state(protocol::params(&config), c.tissue).map_err(|e| {
        RunError::Resume(format!(
            "{}: its tissue cannot be rebuilt ({e}); the file is damaged",
            ck.display()
        ))
    })?;
    let mut p = Protocol::new(protocol::setup(&config), tissue);
    p.summary = c.summary;
    let mut at = c.progress;
    let mut out = RunOutputs::resume(dir, &config, c.outputs)?;
    out.progress = progress;
    let drive = Drive {
        config: &config,
        config_toml: &config_toml,
        wall_before: c.wall_time_s,
        start,
        cancel,
    };
    let summary = drive
        .run(&mut p, &mut at, &mut out, extra)
        .map(|()| p.summary.clone());
    let (summary, warnings) = finish(&mut out, &config, summary, c.wall_time_s, start)?;
    Ok(Resumed {
        config,
        summary,
        warnings,
        records: std::mem::take(&mut out.records),
    })
}

/// Refuses a run whose `summary.toml` says it ended (closed, open, or stopped): only an
/// interrupted run, or one killed before it wrote a summary, has anything to resume.
fn refuse_ended(dir: &Path) -> Result<(), RunError> {
    let path = dir.join("summary.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let reason = toml::from_str::<toml::Table>(&text).ok().and_then(|t| {
        let r = t.get("result")?.as_table()?.get("stop_reason")?;
        r.as_str().map(str::to_owned)
    });
    match reason {
        Some(r) if r != "interrupted" => Err(RunError::Resume(format!(
            "{}: the run has ended ({r}); there is nothing to resume",
            path.display()
        ))),
        _ => Ok(()),
    }
}
