//! Measured wound-area series: reading, checking and writing.
//!
//! The files are small CSV tables whose header names carry the units
//! (`time_min` or `time_s`; `area_percent` or `area_rel`; optionally `std_percent` or
//! `std_rel`), so a file can be read without knowing who wrote it. In memory everything
//! is SI time and relative area (1.0 = 100 %), which is what the model and the fit use.
//!
//! Every malformed row is reported with the file and its 1-based line number, because
//! these files are edited by hand and a silent skip would shift a fit without warning.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// The `output.data_file` value that names the measured series built into the program.
pub const EMBEDDED: &str = "embedded";

/// `data/wing_disc_wound_area.csv` (provenance in `data/README.md`), compiled in so that
/// a binary or wheel draws the measured curve wherever it is used, with no path to the
/// source tree in it or in the runs it writes.
pub const EMBEDDED_SERIES: &str = include_str!("../data/wing_disc_wound_area.csv");

/// How the embedded series is named in errors and legends.
pub const EMBEDDED_SOURCE: &str = "embedded data/wing_disc_wound_area.csv";

/// A measured (or synthetic) wound-area time series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Time after ablation in seconds, strictly increasing.
    pub times_s: Vec<f64>,
    /// Wound area relative to the reference area (1.0 = 100 %).
    pub values: Vec<f64>,
    /// One standard deviation of `values`, same relative units.
    pub std: Option<Vec<f64>>,
    /// Where the numbers came from (the file path for read series).
    pub source: String,
}

/// What went wrong while reading or writing a series.
#[derive(Debug, Error)]
pub enum DataError {
    #[error("{}: {err}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        err: std::io::Error,
    },
    #[error("{}:{line}: {err}", path.display())]
    Csv {
        path: PathBuf,
        line: u64,
        #[source]
        err: csv::Error,
    },
    #[error("{}: the file is empty (no header)", path.display())]
    Empty { path: PathBuf },
    #[error("{}:{line}: header has no data rows below it", path.display())]
    NoRows { path: PathBuf, line: u64 },
    #[error("{}:{line}: header: {message}", path.display())]
    Header {
        path: PathBuf,
        line: u64,
        message: String,
    },
    #[error("{}:{line}: expected {expected} fields, found {found}", path.display())]
    FieldCount {
        path: PathBuf,
        line: u64,
        expected: usize,
        found: usize,
    },
    #[error("{}:{line}: column `{column}`: `{text}` is not a number", path.display())]
    BadNumber {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
    },
    #[error("{}:{line}: column `{column}`: {value} is not finite", path.display())]
    NotFinite {
        path: PathBuf,
        line: u64,
        column: String,
        value: f64,
    },
    #[error("{}:{line}: column `{column}`: {value} is negative", path.display())]
    Negative {
        path: PathBuf,
        line: u64,
        column: String,
        value: f64,
    },
    #[error(
        "{}:{line}: time {time_s} s does not come after the previous time {previous_s} s",
        path.display()
    )]
    NonIncreasing {
        path: PathBuf,
        line: u64,
        time_s: f64,
        previous_s: f64,
    },
    /// A series built in memory is inconsistent (lengths, signs, order); `line` is the
    /// 1-based index of the offending sample so messages read like the file errors.
    #[error("series `{series}`: sample {line}: {message}")]
    Invalid {
        series: String,
        line: usize,
        message: String,
    },
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Time,
    Value,
    Std,
}

/// One recognised column: its role, the factor to SI / relative units and its name.
struct Column {
    role: Role,
    scale: f64,
    name: &'static str,
}

/// The columns read so far, each value checked as it comes: times increasing, values and
/// standard deviations not negative.
#[derive(Default)]
struct Rows {
    times_s: Vec<f64>,
    values: Vec<f64>,
    std: Vec<f64>,
}

impl Rows {
    /// Adds `value` (already in SI / relative units) of column `col` on `line`.
    fn push(&mut self, path: &Path, line: u64, col: &Column, value: f64) -> Result<(), DataError> {
        match col.role {
            Role::Time => {
                if let Some(&previous_s) = self.times_s.last() {
                    if value <= previous_s {
                        return Err(DataError::NonIncreasing {
                            path: path.to_path_buf(),
                            line,
                            time_s: value,
                            previous_s,
                        });
                    }
                }
                self.times_s.push(value);
            }
            Role::Value | Role::Std => {
                if value < 0.0 {
                    return Err(DataError::Negative {
                        path: path.to_path_buf(),
                        line,
                        column: col.name.to_string(),
                        value: value / col.scale,
                    });
                }
                if col.role == Role::Value {
                    self.values.push(value);
                } else {
                    self.std.push(value);
                }
            }
        }
        Ok(())
    }
}

fn recognise(name: &str) -> Option<Column> {
    let (role, scale, name) = match name {
        "time_min" => (Role::Time, 60.0, "time_min"),
        "time_s" => (Role::Time, 1.0, "time_s"),
        "area_percent" => (Role::Value, 0.01, "area_percent"),
        "area_rel" => (Role::Value, 1.0, "area_rel"),
        "std_percent" => (Role::Std, 0.01, "std_percent"),
        "std_rel" => (Role::Std, 1.0, "std_rel"),
        _ => return None,
    };
    Some(Column { role, scale, name })
}

const KNOWN: &str = "time_min|time_s, area_percent|area_rel, optional std_percent|std_rel";

impl Series {
    /// Reads a series; see the module documentation for the accepted columns.
    pub fn read(path: impl AsRef<Path>) -> Result<Series, DataError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|err| DataError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Series::parse(&bytes, path)
    }

    /// The measured series built into the program ([`EMBEDDED_SERIES`]).
    pub fn embedded() -> Series {
        Series::parse(EMBEDDED_SERIES.as_bytes(), Path::new(EMBEDDED_SOURCE))
            .expect("the embedded series is checked by a test")
    }

    /// The series a setting names (`output.data_file`, `--data`): [`EMBEDDED`] for the
    /// built-in one, else a file.
    pub fn from_setting(setting: impl AsRef<Path>) -> Result<Series, DataError> {
        let setting = setting.as_ref();
        if setting == Path::new(EMBEDDED) {
            Ok(Series::embedded())
        } else {
            Series::read(setting)
        }
    }

    /// Parses the text of a series; `path` names it in errors and in `source`.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Series, DataError> {
        // Field counts are checked here rather than by the csv crate so that the
        // error carries the line number and both counts in one message.
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(bytes);

        let mut columns: Option<(u64, Vec<Column>)> = None;
        let mut rows = Rows::default();
        let mut record = csv::StringRecord::new();
        loop {
            let line = reader.position().line();
            let more = reader
                .read_record(&mut record)
                .map_err(|err| DataError::Csv {
                    path: path.to_path_buf(),
                    line,
                    err,
                })?;
            if !more {
                break;
            }
            let line = record.position().map_or(line, |p| p.line());
            // A line of only commas/blanks is not data; skipping it keeps the file
            // editable without changing what the remaining line numbers mean.
            if record.iter().all(str::is_empty) {
                continue;
            }
            let Some((_, cols)) = &columns else {
                columns = Some((line, parse_header(path, line, &record)?));
                continue;
            };
            if record.len() != cols.len() {
                return Err(DataError::FieldCount {
                    path: path.to_path_buf(),
                    line,
                    expected: cols.len(),
                    found: record.len(),
                });
            }
            for (col, text) in cols.iter().zip(record.iter()) {
                let value = parse_number(path, line, col.name, text)?;
                rows.push(path, line, col, value * col.scale)?;
            }
        }
        let Some((header_line, cols)) = columns else {
            return Err(DataError::Empty {
                path: path.to_path_buf(),
            });
        };
        if rows.times_s.is_empty() {
            return Err(DataError::NoRows {
                path: path.to_path_buf(),
                line: header_line,
            });
        }
        let has_std = cols.iter().any(|c| c.role == Role::Std);
        Ok(Series {
            times_s: rows.times_s,
            values: rows.values,
            std: has_std.then_some(rows.std),
            source: path.display().to_string(),
        })
    }

    /// Writes `time_min,area_percent[,std_percent]`, the same layout as the measured
    /// file, with shortest round-trip number formatting and nothing else: a synthetic
    /// file must not reveal how it was made.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), DataError> {
        let path = path.as_ref();
        self.validate()?;
        let mut text = String::from("time_min,area_percent");
        if self.std.is_some() {
            text.push_str(",std_percent");
        }
        text.push('\n');
        for i in 0..self.len() {
            let _ = write!(
                text,
                "{},{}",
                self.times_s[i] / 60.0,
                self.values[i] * 100.0
            );
            if let Some(std) = &self.std {
                let _ = write!(text, ",{}", std[i] * 100.0);
            }
            text.push('\n');
        }
        std::fs::write(path, text).map_err(|err| DataError::Io {
            path: path.to_path_buf(),
            err,
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// Times in minutes, the unit of the measured file and of most plots.
    pub fn times_min(&self) -> Vec<f64> {
        self.times_s.iter().map(|t| t / 60.0).collect()
    }

    /// Checks the invariants that `read` guarantees, for series built in memory.
    pub fn validate(&self) -> Result<(), DataError> {
        let invalid = |line: usize, message: String| DataError::Invalid {
            series: self.source.clone(),
            line,
            message,
        };
        if self.is_empty() {
            return Err(invalid(0, "no samples".into()));
        }
        if self.values.len() != self.len() {
            return Err(invalid(
                0,
                format!("{} times but {} values", self.len(), self.values.len()),
            ));
        }
        if let Some(std) = &self.std {
            if std.len() != self.len() {
                return Err(invalid(
                    0,
                    format!("{} times but {} std values", self.len(), std.len()),
                ));
            }
        }
        for i in 0..self.len() {
            let t = self.times_s[i];
            let v = self.values[i];
            let s = self.std.as_ref().map_or(0.0, |s| s[i]);
            if !(t.is_finite() && v.is_finite() && s.is_finite()) {
                return Err(invalid(i + 1, "not finite".into()));
            }
            if v < 0.0 || s < 0.0 {
                return Err(invalid(i + 1, "negative area or std".into()));
            }
            if i > 0 && t <= self.times_s[i - 1] {
                return Err(invalid(i + 1, "time does not increase".into()));
            }
        }
        Ok(())
    }

    /// Rescales values (and std) so that the first value is 1.0, the normalisation the
    /// measured file uses (area at the first frame after ablation).
    pub fn normalise_to_first(&mut self) -> Result<(), DataError> {
        let first = self.values.first().copied().unwrap_or(f64::NAN);
        if !(first.is_finite() && first > 0.0) {
            return Err(DataError::Invalid {
                series: self.source.clone(),
                line: 1,
                message: format!("cannot normalise by a first value of {first}"),
            });
        }
        for v in &mut self.values {
            *v /= first;
        }
        if let Some(std) = &mut self.std {
            for s in std {
                *s /= first;
            }
        }
        Ok(())
    }
}

fn parse_header(
    path: &Path,
    line: u64,
    record: &csv::StringRecord,
) -> Result<Vec<Column>, DataError> {
    let header_err = |message: String| DataError::Header {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut cols: Vec<Column> = Vec::with_capacity(record.len());
    for (k, name) in record.iter().enumerate() {
        // Spreadsheet exports often start with a byte-order mark.
        let name = if k == 0 {
            name.trim_start_matches('\u{feff}')
        } else {
            name
        };
        let col = recognise(name)
            .ok_or_else(|| header_err(format!("unknown column `{name}` (expected {KNOWN})")))?;
        if cols.iter().any(|c| c.role == col.role) {
            return Err(header_err(format!("column `{name}` duplicates another")));
        }
        cols.push(col);
    }
    for (role, what) in [(Role::Time, "time"), (Role::Value, "area")] {
        if !cols.iter().any(|c| c.role == role) {
            return Err(header_err(format!("no {what} column (expected {KNOWN})")));
        }
    }
    Ok(cols)
}

fn parse_number(path: &Path, line: u64, column: &str, text: &str) -> Result<f64, DataError> {
    let value: f64 = text.parse().map_err(|_| DataError::BadNumber {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        text: text.to_string(),
    })?;
    if !value.is_finite() {
        return Err(DataError::NotFinite {
            path: path.to_path_buf(),
            line,
            column: column.to_string(),
            value,
        });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("epimech-data-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn embedded_series_is_the_shipped_file() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/wing_disc_wound_area.csv");
        let shipped = Series::read(&file).unwrap();
        let e = Series::from_setting(EMBEDDED).unwrap();
        assert_eq!(
            (e.times_s, e.values, e.std),
            (shipped.times_s, shipped.values, shipped.std)
        );
        assert_eq!(e.source, EMBEDDED_SOURCE);
    }

    #[test]
    fn units_are_converted() {
        let p = temp(
            "units.csv",
            "time_s,area_rel,std_rel\n0,1,0.1\n30,0.5,0.05\n",
        );
        let s = Series::read(&p).unwrap();
        assert_eq!(s.times_s, vec![0.0, 30.0]);
        assert_eq!(s.values, vec![1.0, 0.5]);
        assert_eq!(s.std, Some(vec![0.1, 0.05]));
        let p = temp("units2.csv", "area_percent,time_min\n50,1\n");
        let s = Series::read(&p).unwrap();
        assert_eq!(s.times_s, vec![60.0]);
        assert_eq!(s.values, vec![0.5]);
        assert_eq!(s.std, None);
    }

    #[test]
    fn byte_order_mark_is_ignored() {
        let p = temp("bom.csv", "\u{feff}time_min,area_percent\n0,100\n");
        assert_eq!(Series::read(&p).unwrap().values, vec![1.0]);
    }

    #[test]
    fn duplicate_role_is_a_header_error() {
        let p = temp("dup.csv", "time_s,time_min,area_rel\n0,0,1\n");
        assert!(matches!(
            Series::read(&p),
            Err(DataError::Header { line: 1, .. })
        ));
    }

    #[test]
    fn normalise_scales_std_too() {
        let mut s = Series {
            times_s: vec![0.0, 1.0],
            values: vec![2.0, 1.0],
            std: Some(vec![0.2, 0.4]),
            source: "mem".into(),
        };
        s.normalise_to_first().unwrap();
        assert_eq!(s.values, vec![1.0, 0.5]);
        assert_eq!(s.std, Some(vec![0.1, 0.2]));
        s.values[0] = 0.0;
        assert!(s.normalise_to_first().is_err());
    }

    #[test]
    fn validate_rejects_bad_memory_series() {
        let s = Series {
            times_s: vec![0.0, 0.0],
            values: vec![1.0, 1.0],
            std: None,
            source: "mem".into(),
        };
        assert!(matches!(
            s.validate(),
            Err(DataError::Invalid { line: 2, .. })
        ));
    }
}
