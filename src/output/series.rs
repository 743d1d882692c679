//! The per-step time series `timeseries.csv`.
//!
//! Rows are flushed one by one so that a run that is stopped (Ctrl-C, a crash, a
//! time limit) leaves every completed step on disk. Numbers are written with a fixed
//! `{:.9e}` format, so two runs with the same input give byte-identical files and can be
//! compared with `cmp`.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::{ensure_parent, OutputError};

/// The header line of `timeseries.csv`, in column order.
pub const TIMESERIES_HEADER: [&str; 12] = [
    "time_s",
    "phase",
    "wound_area",
    "wound_area_rel",
    "energy_total",
    "energy_elastic",
    "energy_area",
    "n_remodel",
    "newton_iterations",
    "residual_norm",
    "dt_s",
    "max_area_change",
];

pub use crate::model::protocol::StepRecord;

/// Writes [`StepRecord`]s to a CSV file, one flushed row per call.
pub struct TimeSeriesWriter {
    writer: csv::Writer<File>,
    path: PathBuf,
}

/// A value as `timeseries.csv` stores it: ten significant digits, scientific.
fn csv_number(x: f64) -> String {
    format!("{x:.9e}")
}

impl TimeSeriesWriter {
    /// Creates (truncating) the file and writes the header.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, OutputError> {
        let path = path.as_ref().to_path_buf();
        ensure_parent(&path)?;
        let file = File::create(&path).map_err(|e| OutputError::io(&path, e))?;
        let mut this = TimeSeriesWriter {
            writer: csv::WriterBuilder::new().from_writer(file),
            path,
        };
        this.row(TIMESERIES_HEADER.iter().map(|s| s.to_string()))?;
        Ok(this)
    }

    /// Reopens a series that a stopped run wrote, cut back to its first `len` bytes (its
    /// length when the run's checkpoint was taken), to append the rows that follow.
    pub fn resume(path: impl AsRef<Path>, len: u64) -> Result<Self, OutputError> {
        use std::io::{Seek, SeekFrom};
        let path = path.as_ref().to_path_buf();
        let mut file = super::reopen_cut_back(&path, len)?;
        file.seek(SeekFrom::End(0))
            .map_err(|e| OutputError::io(&path, e))?;
        Ok(TimeSeriesWriter {
            writer: csv::WriterBuilder::new().from_writer(file),
            path,
        })
    }

    /// The bytes written so far (every row is flushed).
    pub fn written_bytes(&self) -> Result<u64, OutputError> {
        let file = self.writer.get_ref();
        Ok(file
            .metadata()
            .map_err(|e| OutputError::io(&self.path, e))?
            .len())
    }

    /// Creates `timeseries.csv` in `dir`.
    pub fn in_dir(dir: impl AsRef<Path>) -> Result<Self, OutputError> {
        Self::create(dir.as_ref().join("timeseries.csv"))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row and flushes it to the operating system.
    pub fn write(&mut self, r: &StepRecord) -> Result<(), OutputError> {
        self.row([
            csv_number(r.time_s),
            r.phase.clone(),
            csv_number(r.wound_area),
            csv_number(r.wound_area_rel),
            csv_number(r.energy_total),
            csv_number(r.energy_elastic),
            csv_number(r.energy_area),
            r.n_remodel.to_string(),
            r.newton_iterations.to_string(),
            csv_number(r.residual_norm),
            csv_number(r.dt_s),
            csv_number(r.max_area_change),
        ])
    }

    fn row(&mut self, fields: impl IntoIterator<Item = String>) -> Result<(), OutputError> {
        let csv_err = |path: &Path, err| OutputError::Csv {
            path: path.to_path_buf(),
            err,
        };
        self.writer
            .write_record(fields)
            .map_err(|e| csv_err(&self.path, e))?;
        self.writer
            .flush()
            .map_err(|e| OutputError::io(&self.path, e))
    }
}

/// Reads a `timeseries.csv` back, e.g. to plot a finished or interrupted run.
pub fn read_timeseries(path: impl AsRef<Path>) -> Result<Vec<StepRecord>, OutputError> {
    let path = path.as_ref();
    let csv_err = |err| OutputError::Csv {
        path: path.to_path_buf(),
        err,
    };
    let mut reader = csv::Reader::from_path(path).map_err(csv_err)?;
    let header = reader.headers().map_err(csv_err)?;
    if header.iter().ne(TIMESERIES_HEADER.iter().copied()) {
        return Err(OutputError::input(
            path,
            format!("header is not {}", TIMESERIES_HEADER.join(",")),
        ));
    }
    reader
        .deserialize()
        .collect::<Result<Vec<StepRecord>, _>>()
        .map_err(csv_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_is_fixed_width_scientific() {
        assert_eq!(csv_number(0.0), "0.000000000e0");
        assert_eq!(csv_number(1234.5), "1.234500000e3");
        assert_eq!(csv_number(-2.5e-7), "-2.500000000e-7");
        // `{:.9e}` parses back through serde/f64::from_str, which read_timeseries needs.
        assert_eq!("1.234500000e3".parse::<f64>().unwrap(), 1234.5);
    }
}
