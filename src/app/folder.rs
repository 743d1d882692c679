//! One run owns its output folder: a lock file while it runs, and no mixing with the
//! files of an earlier run.
//!
//! Two runs into one folder at once interleaved `timeseries.csv`; a second run into a used
//! folder kept the first run's pictures and VTK files beside its own. So a run takes a
//! lock (`.epimech.lock`, created exclusively, removed when the run ends), and a folder
//! that holds an earlier run is refused unless the caller asks to replace it, in which
//! case the files a run writes are removed first. Files we did not write are left alone.

use std::path::{Path, PathBuf};

/// What to do with a folder that already holds the outputs of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Existing {
    /// Refuse, naming the folder (the command line's default).
    #[default]
    Refuse,
    /// Remove the earlier run's outputs, then run (`--force`; sweeps redoing a member).
    Replace,
    /// Keep them: the run goes on from its checkpoint (`run --resume`).
    Resume,
}

/// The lock file's name inside the output folder.
pub const LOCK_FILE: &str = ".epimech.lock";

/// Files and folders a run writes, which mark a folder as used and are removed by
/// [`Existing::Replace`].
fn is_run_output(name: &str) -> bool {
    const EXACT: [&str; 8] = [
        "timeseries.csv",
        "summary.toml",
        "config.toml",
        "vtk",
        "closure.gif",
        super::checkpoint::CHECKPOINT_FILE,
        super::checkpoint::CHECKPOINT_TMP,
        crate::output::SNAPSHOT_LOG,
    ];
    const PICTURES: [&str; 3] = ["tissue_", "wound_area.", "energy."];
    EXACT.contains(&name)
        || crate::output::log_generation(name).is_some()
        || PICTURES.iter().any(|p| name.starts_with(p))
            && (name.ends_with(".png") || name.ends_with(".svg"))
}

/// Leaves `dir` as it was before a run that stopped before its first step: removes the
/// outputs such a run has written (its configuration, its series' header) and its lock.
/// For a program that ends at once (Ctrl-C while the tissue is built), where the lock's
/// `Drop` does not run. Only a folder whose lock this process holds is touched, so that an
/// earlier run's outputs are never taken for this one's. Errors are ignored: the folder
/// is then only left used.
pub fn forget_unstarted_run(dir: &Path) {
    let lock = std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap_or_default();
    if lock.trim() != format!("pid {}", std::process::id()) {
        return;
    }
    if let Ok(used) = earlier_outputs(dir) {
        for name in used {
            let _ = std::fs::remove_file(dir.join(name));
        }
    }
    let _ = std::fs::remove_file(dir.join(LOCK_FILE));
}

/// Held while a run writes into its folder; dropping it releases the folder.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Creates `dir`, takes its lock and applies `existing`; errors name the folder.
pub fn claim(dir: &Path, existing: Existing) -> Result<FolderLock, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let path = dir.join(LOCK_FILE);
    if is_stale(&path) {
        let _ = std::fs::remove_file(&path);
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .and_then(|mut f| {
            use std::io::Write;
            writeln!(f, "pid {}", std::process::id())
        })
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                format!(
                    "{} is in use by another run (lock file {}; if no run is using the \
                     folder, delete that file)",
                    dir.display(),
                    path.display()
                )
            } else {
                format!("cannot create {}: {e}", path.display())
            }
        })?;
    let lock = FolderLock { path };
    let used = earlier_outputs(dir)?;
    if !used.is_empty() {
        match existing {
            Existing::Refuse => {
                return Err(format!(
                    "{} holds an earlier run ({}); choose another --out, or pass --force \
                     to replace it",
                    dir.display(),
                    used.join(", ")
                ))
            }
            Existing::Resume => {}
            Existing::Replace => {
                for name in used {
                    let p = dir.join(&name);
                    let r = if p.is_dir() {
                        std::fs::remove_dir_all(&p)
                    } else {
                        std::fs::remove_file(&p)
                    };
                    r.map_err(|e| format!("cannot remove {}: {e}", p.display()))?;
                }
            }
        }
    }
    Ok(lock)
}

/// A lock left by a process that no longer exists (killed, or stopped by a second
/// Ctrl-C). Only decidable where /proc lists processes; elsewhere a lock is never stale.
fn is_stale(lock: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(lock) else {
        return false;
    };
    let pid = text
        .trim()
        .strip_prefix("pid ")
        .and_then(|p| p.parse::<u32>().ok());
    match pid {
        Some(pid) if Path::new("/proc/self").exists() => {
            !Path::new("/proc").join(pid.to_string()).exists()
        }
        _ => false,
    }
}

fn earlier_outputs(dir: &Path) -> Result<Vec<String>, String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut used: Vec<String> = entries
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_run_output(n))
        .collect();
    used.sort();
    Ok(used)
}
