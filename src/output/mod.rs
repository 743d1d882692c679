//! Everything the simulation writes: the per-step time series (CSV), tissue snapshots
//! for ParaView (VTK XML), pictures (SVG and PNG, drawn with plotters) and the movie
//! `closure.gif`.
//!
//! The writers take plain data ([`Snapshot`], [`StepRecord`], point lists) rather than
//! model types, so output can be tested, and the model changed, independently.

use std::path::{Path, PathBuf};

use thiserror::Error;

pub mod movie;
mod movie_palette;
pub mod picture;
pub mod series;
mod snapshot_codec;
pub mod snapshot_log;
pub use epimech_model::snapshot;
pub mod vtk;

pub use movie::{write_movie, MovieRecorder, MovieState};
pub use picture::{
    contour_map, draw_tissue, draw_tissue_scaled, plot_lines, plot_with_residual,
    plot_with_residual_labelled, LineSeries, MapCell, SeriesStyle, TensionScale,
};
pub use series::{read_timeseries, StepRecord, TimeSeriesWriter, TIMESERIES_HEADER};
pub use snapshot::{BarKind, BarSample, Snapshot};
pub use snapshot_log::{
    log_generation, log_name, logs_in, Held, LogEntry, SnapshotLog, SNAPSHOT_LOG,
};
pub use vtk::{write_collection, write_pvd, write_vtu, VtkSeries};

/// A failure to write (or read back) an output file; always names the file.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("{}: {err}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        err: std::io::Error,
    },
    #[error("{}: {err}", path.display())]
    Csv {
        path: PathBuf,
        #[source]
        err: csv::Error,
    },
    #[error("{}: drawing failed: {message}", path.display())]
    Draw { path: PathBuf, message: String },
    #[error("{}: invalid input: {message}", path.display())]
    Input { path: PathBuf, message: String },
}

impl OutputError {
    pub(crate) fn io(path: &Path, err: std::io::Error) -> Self {
        OutputError::Io {
            path: path.to_path_buf(),
            err,
        }
    }

    pub(crate) fn input(path: &Path, message: impl Into<String>) -> Self {
        OutputError::Input {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            OutputError::Io { path, .. }
            | OutputError::Csv { path, .. }
            | OutputError::Draw { path, .. }
            | OutputError::Input { path, .. } => path,
        }
    }
}

/// Opens a file that a stopped run wrote, to read and write, cut back to its first `len`
/// bytes (its length when the run's checkpoint was taken); a shorter file is refused as
/// damaged.
pub(crate) fn reopen_cut_back(path: &Path, len: u64) -> Result<std::fs::File, OutputError> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(|e| OutputError::io(path, e))?;
    let found = file.metadata().map_err(|e| OutputError::io(path, e))?.len();
    if found < len {
        return Err(OutputError::input(
            path,
            format!(
                "{found} bytes, shorter than the {len} it had at the checkpoint: the file \
                 is damaged"
            ),
        ));
    }
    file.set_len(len).map_err(|e| OutputError::io(path, e))?;
    Ok(file)
}

/// Creates the parent folder of `path`, so callers can name files in fresh run folders.
pub(crate) fn ensure_parent(path: &Path) -> Result<(), OutputError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))
        }
        _ => Ok(()),
    }
}
