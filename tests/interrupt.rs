//! Ctrl-C sent to the program (SIGINT, as a terminal sends it) in the middle of a job
//! stops the job soon and says so, with nothing half-written left behind.

#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("interrupt-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Starts `args`, sends SIGINT after `after`, and returns (success, stderr, seconds from
/// the signal to the exit); success is false also for an exit by the signal itself.
fn interrupt(args: &[&str], after: Duration) -> (bool, String, f64) {
    let child = Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let sent = Instant::now();
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        sent.elapsed().as_secs_f64(),
    )
}

/// `diagnose` runs minutes of simulations; Ctrl-C ends it within a step or two of the
/// simulation under way, as an error, with no report written.
#[test]
fn ctrl_c_stops_diagnose_mid_fit() {
    let dir = scratch("diagnose");
    let config = dir.join("small.toml");
    std::fs::write(&config, "[tissue]\nrings = 6\n").unwrap();
    let out = dir.join("d");
    let args = [
        "diagnose",
        "--data",
        "embedded",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let (ok, err, seconds) = interrupt(&args, Duration::from_millis(1500));
    assert!(!ok, "{err}");
    assert!(err.contains("interrupted: no report written"), "{err}");
    assert!(seconds < 10.0, "{seconds} s from Ctrl-C to the exit");
    assert!(!out.join("report.md").exists());
}

/// While a large tissue is built (tens of seconds in one stage here: 68 000 cells,
/// dressed twice, for the wound's trial ablation and for the run) there is nothing to
/// keep: the first Ctrl-C ends the program at once, with the exit status of SIGINT, and
/// leaves the output folder unused, so that the same command runs again without --force.
#[test]
fn ctrl_c_while_a_large_tissue_is_built_stops_at_once() {
    let out = scratch("build").join("run");
    let args = [
        "run",
        "--allow-large",
        "--set",
        "tissue.rings=150",
        "--out",
        out.to_str().unwrap(),
    ];
    let (ok, err, seconds) = interrupt(&args, Duration::from_millis(1000));
    assert!(!ok, "{err}");
    assert!(err.contains("while the tissue is built"), "{err}");
    assert!(seconds < 3.0, "{seconds} s from Ctrl-C to the exit");
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
