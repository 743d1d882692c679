//! Sweeps beyond one machine: `--shard I/N` runs every N-th member from the I-th, and
//! `--merge DIR…` joins the shards' folders into one sweep (docs/CLUSTER.md).
//!
//! The split is by member index (index mod N), which depends only on the sweep file, so
//! every shard agrees on it without talking to the others, and neighbouring members, which
//! cost about the same, land on different shards. A shard writes its run folders as an
//! unsharded sweep does, and its rows to `shard_I_of_N.csv` instead of `sweep.csv`, so
//! shards may share one output folder.

use super::table::{dir_name, read_back, write_csv, Status, SweepRow};
use super::{members, write_pictures, SweepReport};
use crate::app::JobError;
use crate::config::{Config, SweepSpec};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One of `count` parts of a sweep, `index` from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `I/N` with 0 ≤ I < N, as SLURM's `$SLURM_ARRAY_TASK_ID/$N` gives it.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = |why: &str| format!("--shard {s:?}: {why} (expected I/N with 0 ≤ I < N)");
        let (i, n) = s.split_once('/').ok_or_else(|| bad("no '/'"))?;
        let index: usize = i.trim().parse().map_err(|_| bad("I is not a count"))?;
        let count: usize = n.trim().parse().map_err(|_| bad("N is not a count"))?;
        if count == 0 || index >= count {
            return Err(bad("out of range"));
        }
        Ok(Shard { index, count })
    }

    /// Whether member `i` (in run order) belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// The shard's table, beside the run folders.
    pub fn file_name(&self) -> String {
        format!("shard_{}_of_{}.csv", self.index, self.count)
    }
}

/// A failed row of a shard's table: its reason, for a member that left no summary. A
/// row that is not `failed` gives none: its run is then missing (its summary, if any,
/// is of another configuration), which an empty reason would hide.
fn reason_in_tables(dirs: &[PathBuf], index: usize, name: &str) -> Option<String> {
    for d in dirs {
        let Ok(entries) = std::fs::read_dir(d) else {
            continue;
        };
        for e in entries.flatten() {
            let file = e.file_name().to_string_lossy().into_owned();
            if !(file.starts_with("shard_") && file.ends_with(".csv")) {
                continue;
            }
            let Ok(mut r) = csv::Reader::from_path(e.path()) else {
                continue;
            };
            let Ok(h) = r.headers().cloned() else {
                continue;
            };
            let col = |n: &str| h.iter().position(|x| x == n);
            let (Some(ci), Some(cd), Some(cr), Some(cs)) =
                (col("index"), col("dir"), col("reason"), col("status"))
            else {
                continue;
            };
            for rec in r.records().flatten() {
                if rec.get(ci) == Some(index.to_string().as_str())
                    && rec.get(cd) == Some(name)
                    && rec.get(cs) == Some(Status::Failed.name())
                {
                    return rec.get(cr).map(str::to_owned);
                }
            }
        }
    }
    None
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else {
            std::fs::copy(e.path(), target)?;
        }
    }
    Ok(())
}

/// Joins the shards of `spec` found in `dirs` into `out`: the run folders (copied unless
/// `out` is where they are), `sweep.csv` in run order and the pictures, exactly as an
/// unsharded sweep writes them. A member found in no folder is a failed row saying so;
/// the report counts them in `missing`.
pub fn merge_sweep(
    spec: &SweepSpec,
    dirs: &[PathBuf],
    out: &Path,
) -> Result<(SweepReport, usize), JobError> {
    let start = Instant::now();
    let members = members(spec)?;
    let n = members.len();
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    std::fs::write(out.join("sweep.toml"), toml::to_string_pretty(spec)?)
        .map_err(|e| format!("{}: {e}", out.join("sweep.toml").display()))?;
    let mut missing = 0;
    let mut rows = Vec::with_capacity(n);
    for (index, (assignments, config)) in members.iter().enumerate() {
        let row = SweepRow::pending(index, dir_name(index, n, assignments), assignments, true);
        let (row, found) = match config {
            Ok(config) => merged_row(row, config, dirs, out)?,
            // As the unsharded sweep: the error, and a note in the run's folder.
            Err(e) => (row.refused(out, e), true),
        };
        missing += usize::from(!found);
        rows.push(row);
    }
    let keys: Vec<String> = spec.parameters.iter().map(|p| p.key.clone()).collect();
    write_csv(&out.join("sweep.csv"), &keys, &rows)?;
    let warnings = write_pictures(out, &keys, &rows);
    Ok((
        SweepReport {
            rows,
            ran: 0,
            wall_s: start.elapsed().as_secs_f64(),
            warnings,
            interrupted: false,
        },
        missing,
    ))
}

/// A member's row from the first merged folder that holds its finished run (copied into
/// `out` unless it is there already), else the reason a shard's table gives; and whether
/// any merged folder knew the member (false: missing).
fn merged_row(
    mut row: SweepRow,
    config: &Config,
    dirs: &[PathBuf],
    out: &Path,
) -> Result<(SweepRow, bool), JobError> {
    let name = row.dir_name.clone();
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    let found = dirs
        .iter()
        .find_map(|d| read_back(&d.join(&name), config).map(|r| (d, r)));
    match found {
        Some((d, (result, wall))) => {
            if !same(&d.join(&name), &out.join(&name)) {
                copy_dir(&d.join(&name), &out.join(&name))
                    .map_err(|e| format!("copying {}: {e}", d.join(&name).display()))?;
            }
            row.wall_s = wall;
            if result.completed {
                row.status = Status::Ok;
            } else {
                row.reason = result.stop_reason.clone();
            }
            row.result = Some(result);
        }
        None => match reason_in_tables(dirs, row.index, &name) {
            Some(reason) => row.reason = reason,
            None => {
                row.reason = "missing: in none of the merged folders".into();
                return Ok((row, false));
            }
        },
    }
    Ok((row, true))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parses_and_splits_every_member_once() {
        assert_eq!(Shard::parse("2/5"), Ok(Shard { index: 2, count: 5 }));
        for bad in ["5/5", "1", "a/2", "0/0", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
        for m in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.contains(m)).count(), 1);
        }
    }
}
