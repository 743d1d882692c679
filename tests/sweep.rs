//! Tests of `epimech sweep`: run order and table, resume, failed members, and one trend
//! of the paper on a small tissue.
//!
//! Tissues are tiny (rings = 4) and runs short so the file stays well under a minute in
//! release on two cores. Outputs go to Cargo's per-target temporary folder.

use epimech::app::sweep::{run_sweep, run_sweep_spec, Status, SweepOptions};
use epimech::config::SweepSpec;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

#[path = "common/run_files.rs"]
mod run_files;
use run_files::assert_same_files;

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sweep-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small base: 61 cells, a recoil of 60 s, and closure only if `t_end` > 60 s.
fn spec(name: &str, t_end: f64, parameters: &str) -> String {
    format!(
        r#"
name = "{name}"
[base.tissue]
rings = 4
[base.protocol]
recoil_duration = 60.0
t_end = {t_end}
[base.output]
data_file = ""
{parameters}
"#
    )
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn grid_of_two_by_two_writes_four_rows_in_run_order() {
    let out = scratch("grid");
    let text = spec(
        "grid",
        60.0,
        r#"
[[parameter]]
key = "material.k_d"
values = [0.2, 0.1]
[[parameter]]
key = "material.k_v"
values = [2.0, 3]
"#,
    );
    let path = out.join("grid.toml");
    std::fs::write(&path, text).unwrap();
    run_sweep(&path, &out.join("result"), Some(2)).unwrap();
    let (header, rows) = read_csv(&out.join("result/sweep.csv"));
    assert_eq!(&header[..3], ["index", "material.k_d", "material.k_v"]);
    let swept: Vec<(&str, &str, &str)> = rows
        .iter()
        .map(|r| (r[0].as_str(), r[1].as_str(), r[2].as_str()))
        .collect();
    // First key slowest, values in the order given (not sorted), integers kept as written.
    assert_eq!(
        swept,
        [
            ("0", "0.2", "2"),
            ("1", "0.2", "3"),
            ("2", "0.1", "2"),
            ("3", "0.1", "3")
        ]
    );
    let status = column(&header, "status");
    let dir = column(&header, "dir");
    for r in &rows {
        assert_eq!(r[status], "ok", "{r:?}");
        // Each run has its own folder, with its time series and the swept values applied.
        let folder = out.join("result").join(&r[dir]);
        assert!(folder.join("timeseries.csv").is_file());
        let summary = std::fs::read_to_string(folder.join("summary.toml")).unwrap();
        let root: toml::Table = toml::from_str(&summary).unwrap();
        let material = root["config"]["material"].as_table().unwrap();
        assert_eq!(material["k_d"].as_float().unwrap().to_string(), r[1]);
        assert_eq!(material["k_v"].as_float().unwrap().to_string(), r[2]);
        // Sweep members skip pictures and VTK.
        assert!(!folder.join("vtk").exists() && !folder.join("energy.png").exists());
    }
    assert!(out.join("result/sweep.toml").is_file());
    assert!(out.join("result/closure_time_map.png").is_file());
    assert!(out.join("result/n_remodel_map.svg").is_file());
}

fn mtimes(out: &Path) -> Vec<(PathBuf, SystemTime)> {
    let mut v: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path().join("summary.toml");
            let t = std::fs::metadata(&p).ok()?.modified().ok()?;
            Some((p, t))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_resumed_sweep_reruns_nothing() {
    let out = scratch("resume");
    let s = SweepSpec::from_toml_str(&spec(
        "resume",
        60.0,
        "[[parameter]]\nkey = \"material.eps_w\"\nvalues = [1.8, 2.4]\n",
    ))
    .unwrap();
    let opts = SweepOptions {
        jobs: Some(2),
        ..SweepOptions::default()
    };
    let first = run_sweep_spec(&s, &out, &opts).unwrap();
    assert_eq!(first.ran, 2);
    let before = mtimes(&out);
    assert_eq!(before.len(), 2);
    let csv_before = std::fs::read(out.join("sweep.csv")).unwrap();
    // Coarse file-system clocks would hide a rewrite done within the same tick.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let second = run_sweep_spec(&s, &out, &opts).unwrap();
    assert_eq!(second.ran, 0);
    assert!(second.rows.iter().all(|r| r.reused));
    assert_eq!(mtimes(&out), before);
    // Read-back rows give the same table, wall times included.
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), csv_before);

    // A changed base is a different run: the folder is not trusted and the run redone.
    let changed = SweepSpec::from_toml_str(
        &spec(
            "resume",
            60.0,
            "[[parameter]]\nkey = \"material.eps_w\"\nvalues = [1.8, 2.4]\n",
        )
        .replace("rings = 4", "rings = 4\nseed = 7"),
    )
    .unwrap();
    let third = run_sweep_spec(&changed, &out, &opts).unwrap();
    assert_eq!(third.ran, 2);
}

#[test]
fn a_failing_member_is_a_failed_row_and_the_sweep_goes_on() {
    let out = scratch("failing");
    // The tissue of 4 rings has radius ≈ 3.5: a wound of radius 50 cannot be validated.
    let s = SweepSpec::from_toml_str(&spec(
        "failing",
        60.0,
        "[[parameter]]\nkey = \"wound.radius\"\nvalues = [50.0, 1.5, 2.5]\n",
    ))
    .unwrap();
    let report = run_sweep_spec(&s, &out, &SweepOptions::default()).unwrap();
    let status: Vec<Status> = report.rows.iter().map(|r| r.status).collect();
    assert_eq!(status, [Status::Failed, Status::Ok, Status::Ok]);
    assert!(
        report.rows[0].reason.contains("wound.radius"),
        "{}",
        report.rows[0].reason
    );
    assert!(report.rows[0].result.is_none());
    let (header, rows) = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 3);
    let (st, ct) = (column(&header, "status"), column(&header, "closure_time_s"));
    assert_eq!(
        (rows[0][st].as_str(), rows[0][ct].as_str()),
        ("failed", "not_closed")
    );
    assert_eq!(rows[1][st], "ok");
    assert!(report.rows[1].result.as_ref().unwrap().peak_recoil >= 1.0);
}

/// Paper (Results, Figs 7 and 9): a stronger purse string closes the wound sooner. On
/// tissues of 4–6 rings the closure phase does not converge in the current model (see
/// docs/REPRODUCTION.md), so this one test uses the default tissue of 10 rings, with the
/// δ of Fig 6 (e)–(h), with ε_w = 3 and 4: at ε_w = 2.1 and this δ the wound is still open
/// at 2 h under the far field (docs/MODEL.md §2b).
#[test]
fn a_stronger_purse_string_closes_sooner() {
    let out = scratch("eps_w_trend");
    let text = r#"
name = "eps_w_trend"
[base.output]
data_file = ""
[base.material]
delta = 0.2
[[parameter]]
key = "material.eps_w"
values = [3.0, 4.0]
"#;
    let s = SweepSpec::from_toml_str(text).unwrap();
    let opts = SweepOptions {
        jobs: Some(2),
        ..SweepOptions::default()
    };
    let report = run_sweep_spec(&s, &out, &opts).unwrap();
    let times: Vec<Option<f64>> = report.rows.iter().map(|r| r.closure_time_s()).collect();
    let (Some(weak), Some(strong)) = (times[0], times[1]) else {
        panic!("both runs must close: {:?}", report.rows);
    };
    assert!(
        strong < weak,
        "ε_w = 4.0 closed at {strong} s, ε_w = 3.0 at {weak} s"
    );
}

/// Issue 9: an interrupted sweep counts only what it ran, and a sweep whose every run
/// failed is a failure of the program.
#[test]
fn counts_after_an_interrupt_and_the_exit_code_of_an_all_failed_sweep() {
    let out = scratch("interrupted");
    let s = SweepSpec::from_toml_str(&spec(
        "interrupted",
        60.0,
        "[[parameter]]\nkey = \"material.eps_w\"\nvalues = [1.8, 2.4, 3.0]\n",
    ))
    .unwrap();
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let opts = SweepOptions {
        jobs: Some(1),
        cancel: Some(cancel),
        ..SweepOptions::default()
    };
    let report = run_sweep_spec(&s, &out, &opts).unwrap();
    assert!(report.interrupted);
    assert_eq!(report.ran, 0, "no run started");
    assert!(report.rows.iter().all(|r| !r.started && !r.reused));

    let dir = scratch("all-failed");
    let file = dir.join("sweep.toml");
    std::fs::write(
        &file,
        spec(
            "all_failed",
            60.0,
            "[[parameter]]\nkey = \"wound.radius\"\nvalues = [50.0, 60.0]\n",
        ),
    )
    .unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args(["sweep", file.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("every run of the sweep failed"), "{err}");
}

#[test]
fn the_same_number_written_twice_is_a_repeated_value() {
    let e = SweepSpec::from_toml_str(&spec(
        "dup",
        60.0,
        "[[parameter]]\nkey = \"material.k_v\"\nvalues = [1.0, 1]\n",
    ))
    .unwrap_err();
    assert!(e.to_string().contains("repeats the value"), "{e}");
}

/// The shipped studies (the paper's, issue 9, the closure-time law's and the reading
/// search's, issue 20) stay admissible as the validation tightens.
#[test]
fn every_shipped_study_expands_into_valid_runs() {
    for (folder, at_least) in [
        ("examples/studies", 6),
        ("examples/closure_law", 6 * 11),
        ("examples/studies/issue20", 60),
    ] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(folder);
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let spec = SweepSpec::from_file(&path).unwrap();
                let runs = spec
                    .runs()
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                n += runs.len();
            }
        }
        assert!(n >= at_least, "{folder}: {n} runs");
    }
}

/// `summary.toml`'s configuration as a binary from before issue 22's move stored it: the
/// moved keys under their old sections.
fn with_old_layout(summary: &Path) {
    let mut root: toml::Table = toml::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    let config = root["config"].as_table_mut().unwrap();
    for (old, new) in epimech::config::MOVED_KEYS {
        let (os, of) = old.split_once('.').unwrap();
        let (ns, nf) = new.split_once('.').unwrap();
        let v = config[ns].as_table_mut().unwrap().remove(nf).unwrap();
        config[os].as_table_mut().unwrap().insert(of.to_owned(), v);
    }
    config.remove("purse_string");
    std::fs::write(summary, toml::to_string(&root).unwrap()).unwrap();
}

/// Issue 22: a run's identity does not depend on how its configuration spells a moved key,
/// nor on how the stored run spelt it: a sweep written with the old keys reads its runs
/// back under the new ones and the other way round, and a changed value is still a new run.
#[test]
fn a_run_reads_back_whichever_spelling_either_side_used() {
    use epimech::app::sweep::{dir_name, read_back};
    let out = scratch("moved-keys");
    let sweep = |base: &str| {
        let parameters = format!("{base}[[parameter]]\nkey = \"material.eps_w\"\nvalues = [2.4]\n");
        SweepSpec::from_toml_str(&spec("moved", 60.0, &parameters)).unwrap()
    };
    let old = sweep("[base.material]\ndelta = 0.3\n[base.effects]\npurse_relax_rate = 1e-3\n");
    let new = sweep("[base.remodel]\ndelta = 0.3\n[base.purse_string]\nrelax_rate = 1e-3\n");
    let other = sweep("[base.remodel]\ndelta = 0.4\n[base.purse_string]\nrelax_rate = 1e-3\n");
    let opts = SweepOptions::default();
    assert_eq!(run_sweep_spec(&old, &out, &opts).unwrap().ran, 1);
    let (assignments, config_new) = new.runs().unwrap().remove(0);
    let dir = out.join(dir_name(0, 1, &assignments));
    for stored_layout in ["new", "old"] {
        if stored_layout == "old" {
            with_old_layout(&dir.join("summary.toml"));
        }
        let config_old = old.runs().unwrap().remove(0).1;
        assert!(
            read_back(&dir, &config_old).is_some(),
            "{stored_layout} layout, old keys"
        );
        assert!(
            read_back(&dir, &config_new).is_some(),
            "{stored_layout} layout, new keys"
        );
        let changed = other.runs().unwrap().remove(0).1;
        assert!(
            read_back(&dir, &changed).is_none(),
            "{stored_layout} layout, δ changed"
        );
        assert_eq!(run_sweep_spec(&new, &out, &opts).unwrap().ran, 0);
        assert_eq!(run_sweep_spec(&old, &out, &opts).unwrap().ran, 0);
    }
}

/// Issue 21: a sweep interrupted during a member goes on with that member from its
/// checkpoint (not from its start), and every member ends with the files of the
/// uninterrupted sweep's.
#[test]
fn a_member_interrupted_mid_run_resumes_from_its_checkpoint() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    // Members write no pictures, VTK or movie: the time series and summary are compared.
    let s = SweepSpec::from_toml_str(&spec(
        "mid-member",
        150.0,
        "[[parameter]]\nkey = \"material.eps_w\"\nvalues = [1.8, 2.4]\n",
    ))
    .unwrap();
    let one = |cancel| SweepOptions {
        jobs: Some(1),
        cancel,
        ..SweepOptions::default()
    };
    let whole = scratch("mid-member-whole");
    let want = run_sweep_spec(&s, &whole, &one(None)).unwrap();
    let member = |out: &Path, i: usize| out.join(&want.rows[i].dir_name);
    let lines = |p: PathBuf| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    let rows_of_second = lines(member(&whole, 1).join("timeseries.csv"));
    // Ctrl-C once the second member is two thirds through its rows.
    let out = scratch("mid-member");
    let cancel = Arc::new(AtomicBool::new(false));
    let watch = {
        let (cancel, dir) = (cancel.clone(), member(&out, 1));
        std::thread::spawn(move || {
            // (Or once it has ended, should it outrun this loop: the assertions say so.)
            while lines(dir.join("timeseries.csv")) < 2 * rows_of_second / 3
                && !dir.join("summary.toml").exists()
            {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            cancel.store(true, Ordering::Relaxed);
        })
    };
    let first = run_sweep_spec(&s, &out, &one(Some(cancel))).unwrap();
    watch.join().unwrap();
    assert!(first.interrupted);
    assert!(member(&out, 1).join("checkpoint.cbor").is_file());
    let second = run_sweep_spec(&s, &out, &one(None)).unwrap();
    assert!(
        second.rows[0].reused && second.rows[1].resumed,
        "{second:?}"
    );
    for (row, got) in want.rows.iter().zip(&second.rows) {
        assert_eq!(got.status, Status::Ok, "{}", got.reason);
        let (a, b) = (member(&out, row.index), member(&whole, row.index));
        assert_same_files(&a, &b, &row.dir_name);
    }
}
