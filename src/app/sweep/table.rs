//! The outcome of each sweep member, read from a run's summary (fresh or on disk), and
//! `sweep.csv`, one row per member in run order.

use crate::config::{Config, OutputConfig};
use crate::protocol::Summary;
use std::path::Path;

/// The figures of one finished run that a sweep compares, from its `summary.toml`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    pub completed: bool,
    pub stop_reason: String,
    pub closed: bool,
    pub closure_time_s: Option<f64>,
    pub peak_recoil: f64,
    pub peak_recoil_time_s: f64,
    pub n_remodel: usize,
    pub energy_before_ablation: f64,
    pub energy_at_peak_recoil: f64,
    pub energy_final: f64,
    pub energy_peak: f64,
}

impl RunResult {
    /// From the `[result]` table of a `summary.toml`; None when a field is missing, so
    /// that a file of an older or foreign layout is rerun rather than misread.
    pub fn from_table(t: &toml::Table) -> Option<RunResult> {
        let f = |k: &str| {
            t.get(k)
                .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        };
        let b = |k: &str| t.get(k).and_then(toml::Value::as_bool);
        Some(RunResult {
            completed: b("completed")?,
            stop_reason: t.get("stop_reason")?.as_str()?.to_owned(),
            closed: b("closed")?,
            // Absent when the run did not close: TOML has no null.
            closure_time_s: f("closure_time_s"),
            peak_recoil: f("peak_recoil")?,
            peak_recoil_time_s: f("peak_recoil_time_s")?,
            n_remodel: usize::try_from(t.get("n_remodel")?.as_integer()?).ok()?,
            energy_before_ablation: f("energy_elastic_before_ablation")?,
            energy_at_peak_recoil: f("energy_elastic_at_peak_recoil")?,
            energy_final: f("energy_elastic_final")?,
            energy_peak: f("peak_energy_elastic")?,
        })
    }

    /// From a fresh summary, through the same TOML form as one read back, so that a
    /// resumed sweep reports exactly what the first pass reported.
    pub fn from_summary(s: &Summary) -> Option<RunResult> {
        match toml::Value::try_from(s).ok()? {
            toml::Value::Table(t) => RunResult::from_table(&t),
            _ => None,
        }
    }

    fn interrupted(&self) -> bool {
        self.stop_reason == "interrupted"
    }
}

/// A run already on disk: its result and wall time, if `summary.toml` in `dir` is complete,
/// was written for the same run as `config` ([`same_run`]) and is not of an interrupted
/// run (which must go on).
pub fn read_back(dir: &Path, config: &Config) -> Option<(RunResult, f64)> {
    let text = std::fs::read_to_string(dir.join("summary.toml")).ok()?;
    let root: toml::Table = toml::from_str(&text).ok()?;
    let stored = Config::from_table(root.get("config")?.as_table()?.clone()).ok()?;
    let digest = root.get("centres_digest").and_then(toml::Value::as_str);
    if !same_run(&stored, digest, config) {
        return None;
    }
    let result = RunResult::from_table(root.get("result")?.as_table()?)?;
    if result.interrupted() {
        return None;
    }
    let wall = root.get("wall_time_s")?.as_float()?;
    Some((result, wall))
}

/// Whether a run stored with configuration `stored` (and `stored_digest`, its centres
/// file's [`centres_digest`]) is the run `config` asks for. A run's identity is what
/// decides its results, and nothing of the machine it ran on: shards made in different
/// folders or by different builds must merge. So the `[output]` section (which files
/// are written, and the measured curve drawn, a path) is left out, and a centres file
/// counts by its contents, not by its absolute path.
pub fn same_run(stored: &Config, stored_digest: Option<&str>, config: &Config) -> bool {
    let identity = |c: &Config| {
        let mut c = c.clone();
        c.output = OutputConfig::default();
        if let Some(p) = c.tissue.centres_file.as_mut() {
            p.clear();
        }
        c
    };
    if identity(stored) != identity(config) {
        return false;
    }
    config.tissue.centres_file.is_none()
        || stored_digest.is_some_and(|d| Some(d) == centres_digest(config).as_deref())
}

/// A digest of the contents of the configuration's centres file (64-bit FNV-1a, hex),
/// stored in `summary.toml`; None without a centres file or when it cannot be read.
pub fn centres_digest(config: &Config) -> Option<String> {
    let bytes = std::fs::read(config.tissue.centres_file.as_ref()?).ok()?;
    Some(crate::digest::fnv1a64_text(&bytes))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Ok,
    Failed,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
        }
    }
}

/// One member of a sweep and what became of it.
#[derive(Clone, Debug)]
pub struct SweepRow {
    /// Position in run order, from 0.
    pub index: usize,
    /// Folder of the run inside the sweep's output folder.
    pub dir_name: String,
    pub assignments: Vec<(String, toml::Value)>,
    pub status: Status,
    /// Why the run failed; empty for a run that completed.
    pub reason: String,
    /// None when no run took place (invalid configuration, error before the first step).
    pub result: Option<RunResult>,
    pub wall_s: f64,
    /// Read back from an earlier pass rather than run.
    pub reused: bool,
    /// Started in this pass (false when read back, invalid, or not started because the
    /// sweep was interrupted).
    pub started: bool,
    /// Gone on from the checkpoint an interrupted earlier pass left, not run from the
    /// start.
    pub resumed: bool,
}

impl SweepRow {
    /// A member's row before anything is known of its run: failed, with no reason yet;
    /// `reused` for a merge, which only reads runs back.
    pub(crate) fn pending(
        index: usize,
        dir_name: String,
        assignments: &[(String, toml::Value)],
        reused: bool,
    ) -> Self {
        SweepRow {
            index,
            dir_name,
            assignments: assignments.to_vec(),
            status: Status::Failed,
            reason: String::new(),
            result: None,
            wall_s: 0.0,
            reused,
            started: false,
            resumed: false,
        }
    }

    /// A member whose configuration is invalid: the error as its reason, and a note in
    /// its folder, so that the folder listing explains itself.
    pub(crate) fn refused(mut self, out: &std::path::Path, error: &str) -> Self {
        self.reason = error.to_owned();
        let dir = out.join(&self.dir_name);
        let _ = std::fs::create_dir_all(&dir)
            .and_then(|_| std::fs::write(dir.join("error.txt"), format!("{error}\n")));
        self
    }

    /// Closure time of a run that completed and closed.
    pub fn closure_time_s(&self) -> Option<f64> {
        match (&self.status, &self.result) {
            (Status::Ok, Some(r)) if r.closed => r.closure_time_s,
            _ => None,
        }
    }

    /// How a map shows this run, given its value (None for a completed run without one).
    pub fn map_cell(&self, value: Option<f64>) -> crate::output::MapCell {
        use crate::output::MapCell;
        match (&self.status, &self.result) {
            (Status::Ok, Some(_)) => value.map_or(MapCell::NotClosed, MapCell::Value),
            (_, Some(r)) if !r.completed && !r.interrupted() => MapCell::Stopped,
            _ => MapCell::Missing,
        }
    }

    /// N_remodel of a run that completed; a run stopped part-way has no comparable count.
    pub fn n_remodel(&self) -> Option<usize> {
        match (&self.status, &self.result) {
            (Status::Ok, Some(r)) => Some(r.n_remodel),
            _ => None,
        }
    }
}

/// A swept value as written in folder names and in `sweep.csv`: numbers in their shortest
/// exact form, strings bare.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

/// The numeric value of a swept value, for plots.
pub fn value_number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// `03_material.k_d=0.1,material.k_v=2`: the index padded so that folders list in run
/// order; path separators in string values are replaced so every run stays one folder.
pub fn dir_name(index: usize, n_runs: usize, assignments: &[(String, toml::Value)]) -> String {
    let width = n_runs.saturating_sub(1).max(1).to_string().len();
    let parts: Vec<String> = assignments
        .iter()
        .map(|(k, v)| format!("{k}={}", value_text(v)))
        .collect();
    format!("{index:0width$}_{}", parts.join(",")).replace(['/', '\\'], "_")
}

pub const FIXED_COLUMNS: [&str; 13] = [
    "status",
    "closed",
    "closure_time_s",
    "peak_recoil",
    "peak_recoil_time_s",
    "n_remodel",
    "W_E_final",
    "W_E_peak",
    "W_E_before_ablation",
    "W_E_peak_recoil",
    "wall_s",
    "dir",
    "reason",
];

/// Writes `sweep.csv`: `index`, the swept keys, then [`FIXED_COLUMNS`]. Floats are
/// written in their shortest exact form, so two sweeps compare with `cmp` except `wall_s`.
pub fn write_csv(path: &Path, keys: &[String], rows: &[SweepRow]) -> Result<(), String> {
    let err = |e: csv::Error| format!("{}: {e}", path.display());
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    let header = std::iter::once("index")
        .chain(keys.iter().map(String::as_str))
        .chain(FIXED_COLUMNS);
    w.write_record(header).map_err(err)?;
    let num = |x: f64| format!("{x}");
    for row in rows {
        let mut rec = vec![row.index.to_string()];
        rec.extend(row.assignments.iter().map(|(_, v)| value_text(v)));
        rec.push(row.status.name().to_owned());
        match &row.result {
            Some(r) => {
                rec.push(r.closed.to_string());
                rec.push(match (r.closed, r.closure_time_s) {
                    (true, Some(t)) => num(t),
                    _ => "not_closed".to_owned(),
                });
                rec.push(num(r.peak_recoil));
                rec.push(num(r.peak_recoil_time_s));
                rec.push(r.n_remodel.to_string());
                for e in [
                    r.energy_final,
                    r.energy_peak,
                    r.energy_before_ablation,
                    r.energy_at_peak_recoil,
                ] {
                    rec.push(num(e));
                }
            }
            None => {
                rec.push("false".to_owned());
                rec.push("not_closed".to_owned());
                rec.extend(std::iter::repeat_n(String::new(), 7));
            }
        }
        rec.push(format!("{:.3}", row.wall_s));
        rec.push(row.dir_name.clone());
        rec.push(row.reason.clone());
        w.write_record(&rec).map_err(err)?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_sort_in_run_order() {
        let a = vec![("material.k_v".to_owned(), toml::Value::Float(2.0))];
        assert_eq!(dir_name(3, 12, &a), "03_material.k_v=2");
        assert_eq!(dir_name(0, 1, &a), "0_material.k_v=2");
        let s = vec![("tissue.centres_file".to_owned(), "a/b.csv".into())];
        assert!(!dir_name(0, 2, &s).contains('/'));
    }

    #[test]
    fn result_survives_the_toml_round_trip() {
        let s = Summary {
            completed: true,
            closed: false,
            stop_reason: "reached t_end".into(),
            n_remodel: 4,
            ..Summary::default()
        };
        let r = RunResult::from_summary(&s).unwrap();
        assert_eq!((r.closed, r.closure_time_s, r.n_remodel), (false, None, 4));
    }
}
