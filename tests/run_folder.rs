//! Issue 9, output integrity: one run owns its folder, an earlier run is refused or
//! replaced as a whole, preconditioning rows reach the disk as they are computed, and a
//! picture that a run cannot have is named in the summary.

use epimech::app::folder::{Existing, LOCK_FILE};
use epimech::app::run::{run_to_dir, run_to_dir_with};
use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::StepRecord;
use epimech::protocol::{run, Observer};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("run-folder-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Closes at about 8 min on a small disc: before the 10-min picture.
fn quick() -> Config {
    let mut c = Config::default();
    c.tissue.rings = 5;
    c.output.data_file = None;
    c.output.vtk = false;
    c.output.pictures = false;
    c.protocol.t_end = 300.0;
    c
}

#[test]
fn a_locked_folder_is_refused_and_a_stale_lock_is_taken_over() {
    let dir = scratch("lock");
    std::fs::write(dir.join(LOCK_FILE), format!("pid {}\n", std::process::id())).unwrap();
    let e = run_to_dir(&quick(), &dir, &AtomicBool::new(false), None).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("in use by another run"), "{msg}");
    assert!(msg.contains(&dir.display().to_string()), "{msg}");
    assert!(!dir.join("timeseries.csv").exists());
    // A lock whose process is gone (killed, or stopped by a second Ctrl-C).
    if Path::new("/proc/self").exists() {
        std::fs::write(dir.join(LOCK_FILE), "pid 4294967295\n").unwrap();
        run_to_dir(&quick(), &dir, &AtomicBool::new(false), None).unwrap();
        assert!(!dir.join(LOCK_FILE).exists(), "the lock is released");
    }
}

#[test]
fn an_earlier_run_is_refused_or_replaced_as_a_whole() {
    let dir = scratch("earlier");
    let mut c = quick();
    c.output.movie = false;
    run_to_dir(&c, &dir, &AtomicBool::new(false), None).unwrap();
    // Files a different earlier run would have left: a picture this run does not draw
    // and an extra VTK file.
    std::fs::write(dir.join("tissue_10min.png"), b"old").unwrap();
    std::fs::write(dir.join("closure.gif"), b"old").unwrap();
    std::fs::create_dir_all(dir.join("vtk")).unwrap();
    std::fs::write(dir.join("vtk/tissue_0099.vtu"), b"old").unwrap();
    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    let e = run_to_dir(&c, &dir, &AtomicBool::new(false), None).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("earlier run") && msg.contains("--force"),
        "{msg}"
    );
    run_to_dir_with(
        &c,
        &dir,
        &AtomicBool::new(false),
        None,
        Existing::Replace,
        &mut epimech::protocol::RecordLog::default(),
    )
    .unwrap();
    assert!(!dir.join("tissue_10min.png").exists());
    assert!(!dir.join("closure.gif").exists(), "the movie is off here");
    assert!(
        !dir.join("vtk").exists(),
        "vtk is off: the old series is gone"
    );
    assert!(
        dir.join("notes.txt").exists(),
        "files a run does not write stay"
    );
    assert!(dir.join("summary.toml").exists());
}

/// Stops the run at its first row, as a kill after a few seconds would.
struct StopAtFirst<'a> {
    rows: Vec<StepRecord>,
    cancel: &'a AtomicBool,
}

impl Observer for StopAtFirst<'_> {
    fn record(&mut self, r: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.rows.push(r.clone());
        self.cancel.store(true, Ordering::Relaxed);
        Ok(())
    }
}

#[test]
fn preconditioning_rows_are_passed_on_as_they_are_computed() {
    let cancel = AtomicBool::new(false);
    let mut obs = StopAtFirst {
        rows: Vec::new(),
        cancel: &cancel,
    };
    let s = run(&quick(), &mut obs, &cancel).unwrap();
    assert_eq!(s.stop_reason, "interrupted");
    // Buffered rows would all arrive at once, after preconditioning.
    assert_eq!(obs.rows.len(), 1, "{:?}", obs.rows);
    assert_eq!(obs.rows[0].phase, "precondition");
    assert_eq!(obs.rows[0].time_s, quick().protocol.precondition_dt);

    // On disk: the row is in timeseries.csv when the run stops.
    let dir = scratch("flush");
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let progress = Box::new(move |_: &StepRecord| f.store(true, Ordering::Relaxed));
    run_to_dir(&quick(), &dir, &flag, Some(progress)).unwrap();
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(csv.lines().nth(1).unwrap().contains("precondition"));
}

#[test]
fn a_picture_the_run_cannot_have_is_named_in_the_summary() {
    let dir = scratch("pictures");
    let mut c = quick();
    c.output.pictures = true;
    run_to_dir(&c, &dir, &AtomicBool::new(false), None).unwrap();
    let summary: toml::Table = std::fs::read_to_string(dir.join("summary.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let notes = summary["pictures_not_drawn"].as_table().unwrap();
    let why = notes["tissue_10min"].as_str().unwrap();
    println!("tissue_10min: {why}");
    assert!(why.contains("10 min"), "{why}");
    assert!(!dir.join("tissue_10min.png").exists());
    assert!(dir.join("tissue_after_ablation.png").exists());
}

#[test]
fn the_program_refuses_a_used_folder_and_replaces_it_with_force() {
    let dir = scratch("cli");
    let out = dir.join("out");
    let cli = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "tissue.rings=5",
            "--set",
            "protocol.t_end=250",
            "--set",
            "output.pictures=false",
            "--set",
            "output.vtk=false",
        ];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_epimech"))
            .args(&args)
            .output()
            .unwrap()
    };
    assert!(cli(&[]).status.success());
    let second = cli(&[]);
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(
        err.contains("earlier run") && err.contains("--force"),
        "{err}"
    );
    assert!(cli(&["--force"]).status.success());
    // --check validates without running or writing.
    let check = Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args([
            "run",
            "--check",
            "--out",
            dir.join("none").to_str().unwrap(),
        ])
        .args(["--set", "wound.radius=10", "--set", "tissue.rings=20"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{stdout}");
    assert!(stdout.contains("1261 cells"), "{stdout}");
    assert!(!dir.join("none").exists());
}

/// Timesteps of a `.pvd` collection, in file order.
fn pvd_times(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    text.split("timestep=\"")
        .skip(1)
        .map(|s| s[..s.find('"').unwrap()].parse().unwrap())
        .collect()
}

/// Preconditioning snapshots hold the state of their own time (they used to be written
/// after preconditioning, all with the final state) and form their own series, because
/// their clock (time from the start of preconditioning) would sort them after the recoil
/// in one collection. Both collections list increasing times.
#[test]
fn preconditioning_snapshots_are_their_own_series_with_their_own_states() {
    let dir = scratch("vtk-series");
    let mut c = quick();
    c.output.vtk = true;
    c.output.snapshot_every = 1;
    c.output.movie = false;
    run_to_dir(&c, &dir, &AtomicBool::new(false), None).unwrap();
    let vtk = dir.join("vtk");
    let pre = pvd_times(&vtk.join("precondition.pvd"));
    let post = pvd_times(&vtk.join("snapshots.pvd"));
    println!(
        "{} preconditioning and {} later snapshots",
        pre.len(),
        post.len()
    );
    assert!(pre.len() >= 3 && post.len() >= 3);
    assert!(pre.windows(2).all(|w| w[0] < w[1]), "{pre:?}");
    assert!(post.windows(2).all(|w| w[0] < w[1]), "{post:?}");
    // On the clamped regular lattice the geometry stays put while the rest lengths relax,
    // so the states differ in their bar tensions and strains.
    let read = |k: usize| std::fs::read_to_string(vtk.join(format!("precondition_{k:05}.vtu")));
    assert_ne!(
        read(0).unwrap(),
        read(pre.len() - 1).unwrap(),
        "every preconditioning snapshot holds the same state"
    );
}
