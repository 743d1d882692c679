//! `checkpoint.cbor`: where an `epimech run` stands, to go on from with `run --resume`.
//!
//! A checkpoint holds the tissue's keyed state (with every bar's rate), the protocol's
//! progress and summary, and the outputs' state (the lengths of `timeseries.csv` and of
//! `snapshots.log`, the rows, the places in the log of the snapshots kept for the
//! pictures and the movie, the VTK series), with the
//! configuration it was made for (its text and a digest of it as this build reads it)
//! and the build that wrote it: the program's version and a digest of the sources it
//! was built from (`build.rs`), so that a checkpoint of another build, whose model may
//! differ, is refused by name. It is CBOR (`ciborium`,
//! serde's binary format already built for criterion): compact, and every float exact.
//! It is written to a temporary file and renamed over the last one, so that a kill
//! mid-write leaves the previous checkpoint whole. A run that ends (closed, open, or a
//! numerical stop) removes it: only an interrupted or killed run has one.

use super::run::OutputsState;
use crate::config::Config;
use crate::model::protocol::{Progress, Summary};
use crate::model::KeyedState;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The checkpoint's name in a run's folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.cbor";

/// The temporary file a checkpoint is written to before it is renamed.
pub const CHECKPOINT_TMP: &str = "checkpoint.cbor.tmp";

/// The layout of [`Checkpoint`]; a checkpoint of another layout is refused. (4: the
/// snapshot log's generation, since the log is compacted.)
pub const CHECKPOINT_FORMAT: u32 = 4;

/// This build: a digest of the sources of every crate that decides a run's results
/// (`build.rs`), uncommitted changes included.
pub const BUILD: &str = env!("EPIMECH_BUILD");

/// The git revision this build was made from, when git knew it (empty otherwise): for
/// the messages only, the sources' digest is what must match.
pub const GIT_REVISION: &str = env!("EPIMECH_GIT");

/// What a checkpoint is for: read first, so that a checkpoint of another format,
/// version or build is refused by name rather than by a decoding error.
#[derive(Serialize, Deserialize)]
struct Header {
    format: u32,
    version: String,
    /// Absent in the checkpoints of format 1 and 2, which the format refuses.
    #[serde(default)]
    build: String,
    #[serde(default)]
    git_revision: String,
}

/// Everything `run --resume` needs to go on as if the run had not stopped.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    /// The program's version (`CARGO_PKG_VERSION`) that wrote it.
    pub version: String,
    /// The build that wrote it ([`BUILD`]) and its git revision ([`GIT_REVISION`]).
    pub build: String,
    pub git_revision: String,
    /// The run's `config.toml` as written, to refuse a checkpoint of another
    /// configuration.
    pub config_toml: String,
    /// The configuration in effect ([`config_digest`]).
    pub config_digest: String,
    /// The centres file by content, if the run has one (its path alone says little).
    pub centres_digest: Option<String>,
    /// Wall time of the run up to the checkpoint, over every part of it [s].
    pub wall_time_s: f64,
    pub progress: Progress,
    pub summary: Summary,
    pub tissue: KeyedState,
    pub outputs: OutputsState,
}

/// A digest of the configuration in effect (every value, defaults included, as this
/// build reads them), to refuse a checkpoint whose `config.toml` reads otherwise now.
pub fn config_digest(config: &Config) -> String {
    let text = toml::to_string(config).unwrap_or_default();
    crate::digest::fnv1a64_text(text.as_bytes())
}

/// A build for a message: its digest and, when known, its git revision.
fn build_text(build: &str, git: &str) -> String {
    match (build, git) {
        ("", _) => "no build stamp".to_owned(),
        (b, "") => format!("build {b}"),
        (b, g) => format!("build {b}, git {g}"),
    }
}

fn path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_FILE)
}

/// Writes `c` as `dir/checkpoint.cbor`, atomically (a temporary file renamed over it).
pub fn write(dir: &Path, c: &Checkpoint) -> Result<(), String> {
    let target = path(dir);
    let tmp = dir.join(CHECKPOINT_TMP);
    let io = |e: &dyn std::fmt::Display| format!("{}: {e}", tmp.display());
    let file = std::fs::File::create(&tmp).map_err(|e| io(&e))?;
    let mut w = std::io::BufWriter::new(file);
    ciborium::into_writer(c, &mut w).map_err(|e| io(&e))?;
    std::io::Write::flush(&mut w).map_err(|e| io(&e))?;
    drop(w);
    std::fs::rename(&tmp, &target).map_err(|e| format!("{}: {e}", target.display()))
}

/// Removes the checkpoint of a run that has ended; a missing one is fine.
pub fn remove(dir: &Path) -> Result<(), String> {
    match std::fs::remove_file(path(dir)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(format!("{}: {e}", path(dir).display()))
        }
        _ => Ok(()),
    }
}

/// Reads `dir/checkpoint.cbor`; refuses, naming the file and the reason, one that is
/// missing, cannot be decoded, or was written in another format or by another version.
pub fn read(dir: &Path) -> Result<Checkpoint, String> {
    let p = path(dir);
    let bytes = std::fs::read(&p).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => format!(
            "{}: no checkpoint (the run stopped before its first step, or its folder is \
             not a run's); start it again with `epimech run`",
            p.display()
        ),
        _ => format!("{}: {e}", p.display()),
    })?;
    let corrupt = |e: &dyn std::fmt::Display| {
        format!(
            "{}: not a readable checkpoint ({e}); the file is damaged",
            p.display()
        )
    };
    let header: Header = ciborium::from_reader(bytes.as_slice()).map_err(|e| corrupt(&e))?;
    let version = env!("CARGO_PKG_VERSION");
    if header.format != CHECKPOINT_FORMAT || header.version != version || header.build != BUILD {
        return Err(format!(
            "{}: written by epimech {} ({}, checkpoint format {}), this is epimech \
             {version} ({}, format {CHECKPOINT_FORMAT}); another build may compute another \
             run: resume it with the build that wrote it, or start the run again",
            p.display(),
            header.version,
            build_text(&header.build, &header.git_revision),
            header.format,
            build_text(BUILD, GIT_REVISION),
        ));
    }
    ciborium::from_reader(bytes.as_slice()).map_err(|e| corrupt(&e))
}
