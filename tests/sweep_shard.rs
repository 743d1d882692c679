//! `epimech sweep --shard I/N` and `--merge`: the shards of a sweep, merged, give the
//! unsharded sweep row for row (wall time aside), on a small tissue.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("shard-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 2 × 2 members, one of them an inadmissible combination (a failed row that has no run
/// folder), on 61 cells with 60 s of recoil and 1 min of closure.
const SPEC: &str = r#"
name = "shards"
[base.tissue]
rings = 4
[base.protocol]
recoil_duration = 60.0
t_end = 120.0
[base.output]
data_file = ""
[[parameter]]
key = "material.eps_w"
values = [1.8, 3.0]
[[parameter]]
key = "material.k_v"
values = [2.0, -1.0]
"#;

fn epimech(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args(args)
        .output()
        .expect("the binary runs");
    // A shard whose members are all inadmissible (k_v = -1 here) fails as a whole, like
    // any sweep whose every run failed (exit 1); its rows are still written for the merge.
    let all_failed = out.status.code() == Some(1)
        && String::from_utf8_lossy(&out.stderr).contains("every run of the sweep failed");
    assert!(
        out.status.success() || args.contains(&"--merge") || all_failed,
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// sweep.csv without the wall-time column.
fn rows(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let wall = h.iter().position(|c| c == "wall_s").unwrap();
    let mut out = vec![h.iter().map(str::to_owned).collect::<Vec<_>>()];
    for rec in r.records() {
        let rec = rec.unwrap();
        out.push(
            rec.iter()
                .enumerate()
                .map(|(i, v)| {
                    if i == wall {
                        String::new()
                    } else {
                        v.to_owned()
                    }
                })
                .collect(),
        );
    }
    out
}

#[test]
fn sharded_and_merged_equals_unsharded_row_for_row() {
    let d = scratch("equal");
    let spec = d.join("spec.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let s = spec.to_str().unwrap();
    let whole = d.join("whole");
    epimech(&["sweep", s, "--out", whole.to_str().unwrap(), "--jobs", "1"]);
    // Shards in separate folders (as on nodes without a shared disk), one in the merge
    // target itself (as on a shared disk).
    let merged = d.join("merged");
    let parts = [d.join("p0"), d.join("p1"), merged.clone()];
    for (i, p) in parts.iter().enumerate() {
        let shard = format!("{i}/3");
        epimech(&[
            "sweep",
            s,
            "--out",
            p.to_str().unwrap(),
            "--shard",
            &shard,
            "--jobs",
            "1",
        ]);
        assert!(p.join(format!("shard_{i}_of_3.csv")).is_file());
        assert!(!p.join("sweep.csv").exists(), "a shard wrote sweep.csv");
    }
    let mut args = vec!["sweep", s, "--out", merged.to_str().unwrap(), "--merge"];
    args.extend(parts.iter().map(|p| p.to_str().unwrap()));
    let out = epimech(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let (a, b) = (
        rows(&whole.join("sweep.csv")),
        rows(&merged.join("sweep.csv")),
    );
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
    let statuses: Vec<&str> = a[1..].iter().map(|r| r[3].as_str()).collect();
    assert_eq!(statuses, ["ok", "failed", "ok", "failed"]);
    // The merged folder is a whole sweep: every run folder and the pictures.
    for r in &a[1..] {
        let dir = &r[r.len() - 2];
        assert!(merged.join(dir).is_dir(), "{dir}");
    }
    assert_eq!(pictures(&whole), pictures(&merged));
}

fn pictures(dir: &Path) -> Vec<String> {
    let mut p: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
        .collect();
    p.sort();
    p
}

#[test]
fn merge_reports_missing_members_and_fails() {
    let d = scratch("missing");
    let spec = d.join("spec.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let s = spec.to_str().unwrap();
    let p0 = d.join("p0");
    // Members 1 and 3 are inadmissible, so the merge rebuilds their rows without a
    // folder; the runs 0 and 2 are missing.
    epimech(&["sweep", s, "--out", p0.to_str().unwrap(), "--shard", "1/2"]);
    let merged = d.join("merged");
    let out = epimech(&[
        "sweep",
        s,
        "--out",
        merged.to_str().unwrap(),
        "--merge",
        p0.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("2 members are in none"), "{err}");
    let text = std::fs::read_to_string(merged.join("sweep.csv")).unwrap();
    assert!(
        text.contains("missing: in none of the merged folders"),
        "{text}"
    );
}

#[test]
fn bad_shards_are_rejected_by_the_command_line() {
    for bad in ["3/3", "x/2", "1"] {
        let out = Command::new(env!("CARGO_BIN_EXE_epimech"))
            .args(["sweep", "none.toml", "--shard", bad])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains(bad));
    }
}
