//! `snapshots.log`: the snapshots a run keeps for its movie and pictures, in one
//! append-only file of its folder, so that neither memory nor a checkpoint holds them.
//!
//! The movie keeps up to twice its number of frames of snapshots (about 190 kB each at
//! the default 331 cells, so 16 MB of a 40-frame movie; gigabytes at 5·10⁴ cells). They are
//! appended to the log as they are kept (thinning only drops their places), and the
//! run holds where each lies ([`LogEntry`]); a checkpoint stores the log's length and
//! those places, and a resumed run cuts the log back to that length (what a run wrote
//! after its last checkpoint is dropped) and goes on appending. Snapshots held in memory
//! for a while (the latest step's, for the pictures) are appended only when a checkpoint
//! needs them ([`Held::log_in`]). Each record is one snapshot as plain numbers
//! (`snapshot_codec`, every float exact).
//!
//! The movie's thinning drops places, not records, so the log keeps dead records. When
//! they outweigh the live ones at a checkpoint, the live records are copied to a log of
//! the next generation ([`SnapshotLog::compacted`], [`log_name`]), which that checkpoint
//! names; the old generation is removed once the checkpoint is written, and a resumed run
//! removes any generation its checkpoint does not name (a kill between the two).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::snapshot::Snapshot;
use super::OutputError;

/// The log's name in a run's folder (its first generation).
pub const SNAPSHOT_LOG: &str = "snapshots.log";

/// The file name of the log's `generation`: [`SNAPSHOT_LOG`], then `snapshots.N.log` for
/// the logs compaction writes.
pub fn log_name(generation: u64) -> String {
    match generation {
        0 => SNAPSHOT_LOG.to_string(),
        n => format!("snapshots.{n}.log"),
    }
}

/// The generation a file name is the log of, if it is one.
pub fn log_generation(name: &str) -> Option<u64> {
    if name == SNAPSHOT_LOG {
        return Some(0);
    }
    let n = name.strip_prefix("snapshots.")?.strip_suffix(".log")?;
    let plain = !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) && !n.starts_with('0');
    n.parse().ok().filter(|_| plain)
}

/// The names of the snapshot logs (of any generation) in `dir`, sorted.
pub fn logs_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| log_generation(n).is_some())
        .collect();
    names.sort();
    names
}

/// Where one snapshot lies in the log: its first byte and its length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct LogEntry {
    offset: u64,
    len: u64,
}

/// An open snapshot log: records are appended at its end, and read back by place.
#[derive(Debug)]
pub struct SnapshotLog {
    path: PathBuf,
    file: File,
    /// Bytes of whole records: the end of the last one appended.
    len: u64,
}

impl SnapshotLog {
    /// A new, empty log at `path` (a file already there is emptied).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, OutputError> {
        let path = path.as_ref().to_path_buf();
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)
            .map_err(|e| OutputError::io(&path, e))?;
        Ok(Self { path, file, len: 0 })
    }

    /// The log of a stopped run at `path`, cut back to `len` bytes (its length at the
    /// checkpoint); a missing log, or one shorter than that, is refused as damaged.
    pub fn resume(path: impl AsRef<Path>, len: u64) -> Result<Self, OutputError> {
        let path = path.as_ref().to_path_buf();
        let file = super::reopen_cut_back(&path, len)?;
        Ok(Self { path, file, len })
    }

    /// The log's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes of the log: what a checkpoint stores, to cut it back to.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether nothing was appended.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `s`; returns where it lies.
    pub fn append(&mut self, s: &Snapshot) -> Result<LogEntry, OutputError> {
        self.append_record(&super::snapshot_codec::encode(s))
    }

    /// Appends one encoded record.
    fn append_record(&mut self, bytes: &[u8]) -> Result<LogEntry, OutputError> {
        let io = |e| OutputError::io(&self.path, e);
        self.file.seek(SeekFrom::Start(self.len)).map_err(io)?;
        self.file.write_all(bytes).map_err(io)?;
        let entry = LogEntry {
            offset: self.len,
            len: bytes.len() as u64,
        };
        self.len += entry.len;
        Ok(entry)
    }

    /// Whether the records at no place of `live` (the movie's thinned-out snapshots)
    /// take more bytes than those at one.
    pub fn mostly_dead(&self, live: &[LogEntry]) -> bool {
        let mut places = live.to_vec();
        places.sort();
        places.dedup();
        let live_bytes: u64 = places.iter().map(|e| e.len).sum();
        self.len.saturating_sub(live_bytes) > live_bytes
    }

    /// A new log at `path` holding the records at the places `live` only, each once and
    /// in the order it has here, and where each of those places is there. It is synced
    /// to disk before it is returned, since a checkpoint is about to name it.
    pub fn compacted(
        &self,
        path: impl AsRef<Path>,
        live: &[LogEntry],
    ) -> Result<(SnapshotLog, BTreeMap<LogEntry, LogEntry>), OutputError> {
        let mut places = live.to_vec();
        places.sort();
        places.dedup();
        let mut new = SnapshotLog::create(path)?;
        let mut moved = BTreeMap::new();
        for e in places {
            let bytes = self.record(e)?;
            moved.insert(e, new.append_record(&bytes)?);
        }
        new.file
            .sync_all()
            .map_err(|e| OutputError::io(&new.path, e))?;
        Ok((new, moved))
    }

    /// The bytes of the record at `e`; a place past the log's end is an error naming the
    /// log.
    fn record(&self, e: LogEntry) -> Result<Vec<u8>, OutputError> {
        if e.offset.checked_add(e.len).is_none_or(|end| end > self.len) {
            return Err(OutputError::input(
                &self.path,
                format!(
                    "no record at bytes {}..+{} of {}: the log is damaged",
                    e.offset, e.len, self.len
                ),
            ));
        }
        let mut file = &self.file;
        let io = |err| OutputError::io(&self.path, err);
        file.seek(SeekFrom::Start(e.offset)).map_err(io)?;
        let mut bytes = vec![0; e.len as usize];
        file.read_exact(&mut bytes).map_err(io)?;
        Ok(bytes)
    }

    /// The snapshot at `e`; a place past the log's end, or a record that does not decode,
    /// is an error naming the log.
    pub fn read(&self, e: LogEntry) -> Result<Snapshot, OutputError> {
        let bytes = self.record(e)?;
        super::snapshot_codec::decode(&bytes).map_err(|err| {
            OutputError::input(
                &self.path,
                format!(
                    "the record at byte {} does not decode ({err}): the log is damaged",
                    e.offset
                ),
            )
        })
    }

    /// Deletes the log's file (a run that has ended needs it no more).
    pub fn remove(self) -> Result<(), OutputError> {
        let Self { path, file, .. } = self;
        drop(file);
        std::fs::remove_file(&path).map_err(|e| OutputError::io(&path, e))
    }
}

/// A snapshot kept for later: in memory, or in the log once something needed it there.
#[derive(Clone, Debug)]
pub enum Held {
    Memory(Snapshot),
    Logged(LogEntry),
}

impl Held {
    /// Where the snapshot lies in `log`, appending it first if it is only in memory (it
    /// then leaves memory).
    pub fn log_in(&mut self, log: &mut SnapshotLog) -> Result<LogEntry, OutputError> {
        if let Held::Memory(s) = self {
            *self = Held::Logged(log.append(s)?);
        }
        match self {
            Held::Logged(e) => Ok(*e),
            Held::Memory(_) => unreachable!("logged just above"),
        }
    }

    /// The snapshot, read from `log` if it is there.
    pub fn load<'a>(&'a self, log: &SnapshotLog) -> Result<Cow<'a, Snapshot>, OutputError> {
        match self {
            Held::Memory(s) => Ok(Cow::Borrowed(s)),
            Held::Logged(e) => log.read(*e).map(Cow::Owned),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::{BarKind, BarSample};

    fn snap(t: f64) -> Snapshot {
        Snapshot {
            time_s: t,
            phase: "closure".into(),
            centres: vec![[t, -0.0], [f64::MIN_POSITIVE, 1.0 / 3.0]],
            triangles: vec![[0, 1, 0]],
            cells: vec![vec![[0.1, 0.2], [t.sqrt(), 1e300]]],
            cell_area_ratio: vec![f64::NAN],
            bars: vec![BarSample {
                a: [0.0, 1.0],
                b: [2.0, t],
                kind: BarKind::WoundEdge,
                tension: -1e-300,
                strain: 0.25,
            }],
            wound: Some(vec![[t, t]]),
        }
    }

    /// `{:?}` compares exactly, NaN included.
    fn same(a: &Snapshot, b: &Snapshot) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    #[test]
    fn a_log_cut_back_to_a_length_reads_what_was_before_and_appends_after_it() {
        let path = std::env::temp_dir().join(format!("epimech-log-{}", std::process::id()));
        let mut log = SnapshotLog::create(&path).unwrap();
        let entries: Vec<LogEntry> = (0..3)
            .map(|k| log.append(&snap(k as f64 + 0.5)).unwrap())
            .collect();
        let checkpoint = log.len();
        let late = log.append(&snap(9.0)).unwrap();
        assert!(same(&log.read(late).unwrap(), &snap(9.0)));
        drop(log);
        let mut log = SnapshotLog::resume(&path, checkpoint).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len(), checkpoint);
        for (k, e) in entries.iter().enumerate() {
            assert!(same(&log.read(*e).unwrap(), &snap(k as f64 + 0.5)));
        }
        let err = log.read(late).unwrap_err().to_string();
        assert!(
            err.contains("damaged") && err.contains(&path.display().to_string()),
            "{err}"
        );
        let after = log.append(&snap(7.0)).unwrap();
        assert_eq!(after.offset, checkpoint);
        assert!(same(&log.read(after).unwrap(), &snap(7.0)));
        assert!(same(&log.read(entries[1]).unwrap(), &snap(1.5)));
        drop(log);
        let err = SnapshotLog::resume(&path, 10 * checkpoint)
            .unwrap_err()
            .to_string();
        assert!(err.contains("damaged"), "{err}");
        SnapshotLog::resume(&path, 0).unwrap().remove().unwrap();
        assert!(!path.exists());
    }

    #[test]
    fn a_held_snapshot_logged_once_stays_at_its_place() {
        let path = std::env::temp_dir().join(format!("epimech-held-{}", std::process::id()));
        let mut log = SnapshotLog::create(&path).unwrap();
        let mut h = Held::Memory(snap(2.0));
        let e = h.log_in(&mut log).unwrap();
        assert_eq!((h.log_in(&mut log).unwrap(), log.len()), (e, e.len));
        assert!(same(&h.load(&log).unwrap(), &snap(2.0)));
        log.remove().unwrap();
    }

    #[test]
    fn a_compacted_log_holds_the_live_records_at_new_places_and_only_those() {
        let dir = std::env::temp_dir().join(format!("epimech-compact-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut log = SnapshotLog::create(dir.join(log_name(0))).unwrap();
        let all: Vec<LogEntry> = (0..6)
            .map(|k| log.append(&snap(k as f64)).unwrap())
            .collect();
        // Records 1 and 4 live (4 named twice, as a picture and a frame may share one).
        let live = [all[4], all[1], all[4]];
        assert!(log.mostly_dead(&live) && !log.mostly_dead(&all[..3]));
        let (new, moved) = log.compacted(dir.join(log_name(1)), &live).unwrap();
        assert_eq!(moved.len(), 2);
        assert_eq!(new.len(), all[1].len + all[4].len);
        for k in [1, 4] {
            assert!(same(&new.read(moved[&all[k]]).unwrap(), &snap(k as f64)));
        }
        assert!(
            moved[&all[1]].offset < moved[&all[4]].offset,
            "the order is kept"
        );
        assert_eq!(logs_in(&dir), [log_name(1), log_name(0)]); // sorted by name
        log.remove().unwrap();
        new.remove().unwrap();
        std::fs::remove_dir(&dir).unwrap();
    }

    #[test]
    fn log_names_and_generations_agree_and_nothing_else_is_a_log() {
        for g in [0, 1, 9, 10, 12345] {
            assert_eq!(log_generation(&log_name(g)), Some(g));
        }
        for name in [
            "snapshots.0.log",
            "snapshots.01.log",
            "snapshots..log",
            "snapshots.x.log",
            "snapshots.log.tmp",
            "snapshots.-1.log",
            "snapshots.1.log.bak",
            "timeseries.csv",
        ] {
            assert_eq!(log_generation(name), None, "{name}");
        }
    }
}
