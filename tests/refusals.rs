//! Issue 9: every input found on a fresh clone to panic, abort, run for nothing or give a
//! wrong answer is refused before the run starts, naming the key and the value; the
//! project's data are its own.

use epimech::config::{Config, ConfigError, SweepSpec, DEFAULT_DATA_FILE};
use epimech::data::Series;
use epimech::fit::selection::{check_data, max_parameters, LoopOptions};
use epimech::protocol::{run, RecordLog, RunError};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The measured series as a file of the project (the program has it built in).
const DATA_FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/wing_disc_wound_area.csv");

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("refusals-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The error of setting `assignments` on the default, which must name `key` and `value`.
fn refused(assignments: &[(&str, toml::Value)], key: &str, value: &str) -> String {
    let a: Vec<(String, toml::Value)> = assignments
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    let msg = Config::default()
        .with_values(&a)
        .expect_err("must be refused")
        .to_string();
    assert!(
        msg.contains(key) && msg.contains(value),
        "`{msg}` should name {key} and {value}"
    );
    msg
}

/// The run of `c` must fail before its first row, with a message naming `what`.
fn refused_before_running(c: &Config, what: &[&str]) -> String {
    let mut obs = RecordLog::default();
    let e = run(c, &mut obs, &AtomicBool::new(false)).expect_err("must be refused");
    assert!(obs.0.is_empty(), "{} rows were computed first", obs.0.len());
    let msg = e.to_string();
    for w in what {
        assert!(msg.contains(w), "`{msg}` should name {w}");
    }
    msg
}

#[test]
fn the_measured_data_are_in_the_project() {
    let default = Config::default().output.data_file.unwrap();
    assert_eq!(default, DEFAULT_DATA_FILE);
    // The default names the series compiled into the program, not a path of the build.
    assert!(!default.contains(env!("CARGO_MANIFEST_DIR")), "{default}");
    let s = Series::from_setting(&default).unwrap();
    assert_eq!(s.len(), 21);
    assert_eq!(Series::read(DATA_FILE).unwrap().values, s.values);
    let readme = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/README.md");
    let text = std::fs::read_to_string(readme).unwrap();
    assert!(text.contains("wing_disc_wound_area.csv") && text.contains("MIT"));
}

#[test]
fn paths_are_relative_to_the_file_that_names_them() {
    let dir = scratch("paths");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(
        dir.join("sub/base.toml"),
        "[output]\ndata_file = \"d.csv\"\n[tissue]\ncentres_file = \"../c.csv\"\n",
    )
    .unwrap();
    let c = Config::from_file(dir.join("sub/base.toml")).unwrap();
    let abs = |p: &Path| std::path::absolute(p).unwrap();
    assert_eq!(
        Path::new(c.output.data_file.as_deref().unwrap()),
        abs(&dir.join("sub/d.csv"))
    );
    assert_eq!(
        Path::new(c.tissue.centres_file.as_deref().unwrap()),
        abs(&dir.join("sub/../c.csv"))
    );
    // An absent data_file keeps the embedded series, whatever the file's folder.
    std::fs::write(dir.join("sub/empty.toml"), "").unwrap();
    let c = Config::from_file(dir.join("sub/empty.toml")).unwrap();
    assert_eq!(c.output.data_file.as_deref(), Some(DEFAULT_DATA_FILE));
    // A sweep's base file, its inline base and its swept paths: relative to the sweep.
    std::fs::write(
        dir.join("sub/s.toml"),
        "name = \"s\"\n[base.output]\ndata_file = \"e.csv\"\n[[parameter]]\n\
         key = \"tissue.centres_file\"\nvalues = [\"a.csv\", \"\"]\n",
    )
    .unwrap();
    let s = SweepSpec::from_file(dir.join("sub/s.toml")).unwrap();
    let base = s.base_inline.as_ref().unwrap();
    assert_eq!(
        Path::new(base.output.data_file.as_deref().unwrap()),
        abs(&dir.join("sub/e.csv"))
    );
    assert_eq!(
        s.parameters[0].values[0].as_str().map(PathBuf::from),
        Some(abs(&dir.join("sub/a.csv")))
    );
    assert_eq!(s.parameters[0].values[1].as_str(), Some(""));
}

#[test]
fn sizes_that_panicked_or_aborted_are_refused_with_key_and_value() {
    let big = toml::Value::Integer(1_000_000_000_000_000_000);
    refused(
        &[("tissue.rings", big.clone())],
        "tissue.rings",
        "1000000000000000000",
    );
    refused(
        &[
            ("tissue.shape", "rectangle".into()),
            ("tissue.nx", big.clone()),
        ],
        "tissue.nx",
        "1000000000000000000",
    );
    let msg = refused(
        &[("tissue.boundary_arc_vertices", 1e300.into())],
        "tissue.boundary_arc_vertices",
        "1e300",
    );
    assert!(msg.contains("hard limit"), "{msg}");
    let msg = refused(
        &[("tissue.rings", 100_000.into())],
        "tissue.rings",
        "100000",
    );
    assert!(msg.contains("hard limit"), "{msg}");
    // Above the soft limit: refused with the estimate, accepted once asked for.
    let msg = refused(&[("tissue.rings", 200.into())], "tissue.rings", "200");
    assert!(
        msg.contains("tissue.max_cells") && msg.contains("GB"),
        "{msg}"
    );
    let c = Config::default()
        .with_values(&[
            ("tissue.rings".into(), 200.into()),
            ("tissue.max_cells".into(), 200_000.into()),
        ])
        .unwrap();
    assert_eq!(c.tissue.rings, 200);
}

/// A file of a small hexagonal patch of centres, plus `extra` lines.
fn centres_file(dir: &Path, extra: &str) -> String {
    let mut text = String::from("x,y\n");
    for p in epimech::mesh::hex_disc(4, 1.0, 0.0, 1).unwrap() {
        text.push_str(&format!("{},{}\n", p.x, p.y));
    }
    text.push_str(extra);
    let path = dir.join("centres.csv");
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn quick() -> Config {
    let mut c = Config::default();
    c.tissue.rings = 4;
    c.output.data_file = None;
    c.protocol.precondition_max = 1000.0;
    c.protocol.t_end = 300.0;
    c
}

#[test]
fn a_centres_point_far_away_is_refused_before_allocating() {
    let dir = scratch("far");
    let mut c = quick();
    c.tissue.centres_file = Some(centres_file(&dir, "1e12,0\n"));
    refused_before_running(&c, &["tissue.centres_file", "boundary vertices"]);
}

#[test]
fn wounds_the_tissue_cannot_take_are_refused_before_preconditioning() {
    let mut c = Config::default();
    c.output.data_file = None;
    c.wound.radius = 8.6;
    refused_before_running(&c, &["wound", "8.6"]);
    let mut c = quick();
    c.tissue.rings = 2;
    refused_before_running(&c, &["wound", "1.5"]);
    let mut c = quick();
    c.wound.centre = [0.5, 0.0];
    c.wound.radius = 0.3;
    refused_before_running(&c, &["wound", "0.3", "no cell"]);
    let dir = scratch("wound-file");
    let mut c = quick();
    c.tissue.centres_file = Some(centres_file(&dir, ""));
    c.wound.centre = [50.0, 0.0];
    refused_before_running(&c, &["wound", "50"]);
    c.wound.centre = [0.0, 0.0];
    c.wound.radius = 50.0;
    refused_before_running(&c, &["wound", "50"]);
}

#[test]
fn a_third_wound_coordinate_is_refused() {
    let e = Config::from_toml_str("[wound]\ncentre = [0.0, 0.0, 1.0]\n").unwrap_err();
    assert!(e.to_string().contains("expected 2 values"), "{e}");
    refused(
        &[(
            "wound.centre",
            toml::Value::Array(vec![0.0.into(), 0.0.into(), 1.0.into()]),
        )],
        "wound.centre",
        "[0.0, 0.0, 1.0]",
    );
}

#[test]
fn the_final_configuration_is_validated_whatever_the_order() {
    let a = ("wound.radius".to_owned(), toml::Value::from(10.0));
    let b = ("tissue.rings".to_owned(), toml::Value::from(20));
    let one = Config::default().with_values(&[a.clone(), b.clone()]);
    let other = Config::default().with_values(&[b, a]);
    assert_eq!(one.unwrap(), other.unwrap());
}

#[test]
fn a_normalisation_that_is_not_a_reading_is_refused() {
    for bad in ["A0", "cut", ""] {
        let msg = refused(
            &[("protocol.normalisation", bad.into())],
            "protocol.normalisation",
            bad,
        );
        assert!(
            msg.contains("ablated_cells"),
            "the choices are listed: {msg}"
        );
    }
    let c = Config::default()
        .with_values(&[("protocol.normalisation".into(), "ablated_cells".into())])
        .unwrap();
    let want = epimech::model::protocol::Normalisation::AblatedCells;
    assert_eq!(c.protocol.normalisation, want);
}

#[test]
fn tolerances_and_steps_that_give_wrong_answers_are_refused() {
    refused(&[("solver.abs_tol", 10.0.into())], "solver.abs_tol", "10.0");
    refused(
        &[("solver.abs_tol", 1e300.into())],
        "solver.abs_tol",
        "1e300",
    );
    refused(&[("solver.rel_tol", 0.5.into())], "solver.rel_tol", "0.5");
    refused(
        &[("solver.increment_tol", 1.0.into())],
        "solver.increment_tol",
        "1.0",
    );
    refused(
        &[("protocol.recoil_dt", 1000.0.into())],
        "protocol.recoil_dt",
        "1000.0",
    );
    refused(
        &[("protocol.precondition_dt", 50000.0.into())],
        "protocol.precondition_dt",
        "50000.0",
    );
    // Disordered tissues run (tests/robustness.rs); only jitters that could let two
    // neighbours meet are out of range.
    for j in [0.5, -0.1] {
        refused(
            &[("tissue.jitter", j.into())],
            "tissue.jitter",
            &j.to_string(),
        );
    }
}

#[test]
fn a_non_finite_energy_stops_the_run_at_its_step() {
    // Material values this large are refused up front, naming the key (their products
    // would overflow the energies and the far field's moduli).
    // The old spelling of a moved key is refused under the key where the value lives now.
    for (key, named) in [
        ("material.eps_v", "material.eps_v"),
        ("purse_string.eps_w", "purse_string.eps_w"),
        ("material.eps_w", "purse_string.eps_w"),
    ] {
        match quick().with_value(key, 1e300.into()) {
            Err(ConfigError::Invalid { key: k, .. }) => assert_eq!(k, named),
            other => panic!("{key} = 1e300 was not refused: {other:?}"),
        }
    }
    // An effect that drives the energy to infinity only as time goes on stops the run at
    // the step where it does.
    for key in ["effects.area_rate"] {
        let c = quick().with_value(key, 1e300.into()).unwrap();
        let mut obs = RecordLog::default();
        let s = run(&c, &mut obs, &AtomicBool::new(false)).unwrap();
        println!("{key} = 1e300: {} rows, {}", obs.0.len(), s.stop_reason);
        assert!(!s.completed, "{key}: {}", s.stop_reason);
        assert!(s.stop_reason.contains("not finite") || s.stop_reason.contains("stopped"));
        for r in &obs.0 {
            for v in [
                r.energy_total,
                r.energy_elastic,
                r.energy_area,
                r.residual_norm,
            ] {
                assert!(v.is_finite(), "{key}: a row with {v} was written: {r:?}");
            }
        }
    }
}

#[test]
fn the_fit_refuses_data_it_cannot_use() {
    let opts = LoopOptions::shipped();
    let k = opts.base.len();
    let series = |times_min: &[f64]| Series {
        times_s: times_min.iter().map(|t| t * 60.0).collect(),
        values: times_min.iter().map(|_| 1.0).collect(),
        std: None,
        source: "test".into(),
    };
    let one = check_data(&series(&[0.0]), k).unwrap_err();
    assert!(one.contains("n = 0"), "{one}");
    let before = check_data(&series(&[-5.0, 0.0]), k).unwrap_err();
    assert!(before.contains("-5 min"), "{before}");
    let times: Vec<f64> = (0..=k).map(|i| 3.0 * i as f64).collect();
    let equal = check_data(&series(&times), k).unwrap_err();
    assert!(equal.contains(&format!("n = {k}")), "{equal}");
    let times: Vec<f64> = (0..=k + 1).map(|i| 3.0 * i as f64).collect();
    check_data(&series(&times), k).unwrap();
    assert!(max_parameters(&opts) > k);
    let measured = Series::read(DATA_FILE).unwrap();
    check_data(&measured, max_parameters(&opts)).unwrap();
}

#[test]
fn errors_stay_run_errors_of_the_configuration() {
    let mut c = quick();
    c.tissue.rings = 100_000;
    let mut obs = RecordLog::default();
    match run(&c, &mut obs, &AtomicBool::new(false)) {
        Err(RunError::Config(e)) => assert!(e.to_string().contains("tissue.rings")),
        other => panic!("{:?}", other.map(|s| s.stop_reason)),
    }
}

fn epimech(args: &[&str]) -> (bool, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn the_program_prints_each_cause_once_and_names_paths() {
    let dir = scratch("messages");
    let missing = dir.join("missing.toml");
    let (ok, err) = epimech(&["run", missing.to_str().unwrap()]);
    assert!(!ok);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    assert_eq!(err.matches(missing.to_str().unwrap()).count(), 1, "{err}");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[material]\nk_v = = 2\n").unwrap();
    let (ok, err) = epimech(&["run", bad.to_str().unwrap()]);
    assert!(!ok);
    assert_eq!(err.matches("TOML parse error").count(), 1, "{err}");
    // fit: a file where the output folder should be, and a single row of data.
    let afile = dir.join("afile");
    std::fs::write(&afile, "").unwrap();
    let (ok, err) = epimech(&["fit", "--data", DATA_FILE, "--out", afile.to_str().unwrap()]);
    assert!(!ok && err.contains(afile.to_str().unwrap()), "{err}");
    let one = dir.join("one.csv");
    std::fs::write(&one, "time_min,area_percent\n0,100\n").unwrap();
    let (ok, err) = epimech(&["fit", "--data", one.to_str().unwrap()]);
    assert!(
        !ok && !err.contains("panicked") && err.contains("n = 0"),
        "{err}"
    );
    let (ok, _) = epimech(&["fit", "--help"]);
    assert!(ok);
}

#[test]
fn the_help_describes_every_option() {
    for cmd in ["fit", "diagnose", "sweep", "run"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_epimech"))
            .args([cmd, "--help"])
            .output()
            .unwrap();
        let help = String::from_utf8_lossy(&o.stdout);
        // Every option line carries a description after the flag.
        for line in help.lines().filter(|l| l.trim_start().starts_with("--")) {
            let described = line
                .trim_start()
                .split("  ")
                .filter(|s| !s.is_empty())
                .count()
                > 1;
            assert!(described, "{cmd}: `{line}` has no description");
        }
        if cmd != "sweep" && cmd != "run" {
            assert!(help.contains("time_min") && help.contains("TOML"), "{help}");
        }
    }
}

/// A wound that fits the initial tissue but not the preconditioned one is refused as a
/// configuration error naming `wound` when the run comes to it, not reported as a model
/// failure: a tiny circle around a cell centre displaced from the lattice, which
/// preconditioning pulls back out of the circle.
/// A tissue with the cell at (1, 0) displaced to (1.3, 0) and a tiny wound around it:
/// the wound fits the initial tissue, and preconditioning pulls the cell back out of it.
fn wound_only_the_initial_tissue_takes(dir: &Path) -> Config {
    let mut centres = epimech::mesh::hex_disc(5, 1.0, 0.0, 1).unwrap();
    let moved = centres
        .iter()
        .position(|p| (p.x - 1.0).abs() < 1e-9 && p.y.abs() < 1e-9)
        .expect("the lattice has a cell at (1, 0)");
    centres[moved].x = 1.3;
    let mut csv = String::from("x,y\n");
    for p in &centres {
        csv.push_str(&format!("{:?},{:?}\n", p.x, p.y));
    }
    let file = dir.join("centres.csv");
    std::fs::write(&file, csv).unwrap();
    let mut c = quick();
    c.tissue.centres_file = Some(file.to_string_lossy().into_owned());
    c.wound.centre = [1.3, 0.0];
    c.wound.radius = 0.05;
    c
}

#[test]
fn a_wound_that_the_preconditioned_tissue_cannot_take_is_refused() {
    let c = wound_only_the_initial_tissue_takes(&scratch("preconditioned-wound"));
    let (initial, tri) = epimech::protocol::initial_mesh(&c).unwrap();
    epimech::protocol::check_wound(&c, &initial, &tri).expect("fits the initial tissue");
    let mut obs = RecordLog::default();
    match run(&c, &mut obs, &AtomicBool::new(false)) {
        Err(RunError::Config(e)) => {
            let msg = e.to_string();
            assert!(
                msg.contains("wound") && msg.contains("preconditioned"),
                "{msg}"
            );
        }
        other => panic!("{:?}", other.map(|s| s.stop_reason)),
    }
    assert!(!obs.0.is_empty() && obs.0.iter().all(|r| r.phase == "precondition"));
}

/// `run --check` tries the wound on the tissue the run ablates: it refuses the wound that
/// only the initial tissue takes, as the run does, and accepts the same tissue's wound at
/// a cell that stays put, writing nothing. Ctrl-C ends it as a failed check.
#[test]
fn the_check_tries_the_wound_on_the_preconditioned_tissue() {
    use epimech::app::check::{check_run, CheckError};
    let dir = scratch("check-preconditioned");
    let mut c = wound_only_the_initial_tissue_takes(&dir);
    match check_run(&c, &AtomicBool::new(false), None) {
        Err(CheckError::Run(RunError::Config(e))) => {
            assert!(e.to_string().contains("preconditioned"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let file = dir.join("config.toml");
    std::fs::write(&file, toml::to_string(&c).unwrap()).unwrap();
    let (ok, err) = epimech(&["run", file.to_str().unwrap(), "--check"]);
    assert!(
        !ok && err.contains("wound") && err.contains("preconditioned"),
        "{err}"
    );
    // The same tissue, wounded at the centre cell, which preconditioning leaves inside.
    c.wound.centre = [0.0, 0.0];
    c.wound.radius = 1.2;
    let found = check_run(&c, &AtomicBool::new(false), None).unwrap();
    let cells = found.cells.expect("preconditioned");
    assert!(
        found.preconditioning_s > 0.0 && found.wound_area > 0.0,
        "{found:?}"
    );
    assert!(found.cells_after_ablation < cells, "{found:?}");
    let interrupted = check_run(&c, &AtomicBool::new(true), None);
    assert!(
        matches!(interrupted, Err(CheckError::Interrupted)),
        "{interrupted:?}"
    );
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        2,
        "centres and config only"
    );
}

/// Ctrl-C while the tissue is built stops the run before the next stage of building it:
/// with the flag already set, a run whose wound would be refused by the stage after the
/// mesh (the trial ablation) ends as interrupted instead of going on to it.
#[test]
fn an_interrupt_during_the_build_stops_before_the_next_stage() {
    let mut c = quick();
    c.wound.centre = [0.3, 0.0];
    c.wound.radius = 0.05; // contains no cell centre: check_wound would refuse it
    let refused = run(&c, &mut RecordLog::default(), &AtomicBool::new(false));
    assert!(matches!(refused, Err(RunError::Config(_))));
    let mut obs = RecordLog::default();
    let s = run(&c, &mut obs, &AtomicBool::new(true)).expect("interrupted, not refused");
    assert_eq!((s.stop_reason.as_str(), s.steps), ("interrupted", 0));
    assert!(!s.completed && obs.0.is_empty());
}

#[test]
fn an_interrupt_while_the_tissue_is_dressed_stops_it_at_the_next_cell() {
    // The stage a large tissue spends minutes in asks once per cell: told to stop at the
    // tenth question, it stops there instead of finishing the stage (61 cells here).
    let c = quick();
    let (centres, tri) = epimech::protocol::initial_mesh(&c).unwrap();
    let asked = std::cell::Cell::new(0);
    let stop_at_ten = || {
        asked.set(asked.get() + 1);
        asked.get() >= 10
    };
    let p = epimech::protocol::params(&c);
    let e = epimech::model::Tissue::new_interruptible(p, centres, tri, &stop_at_ten).err();
    assert!(
        matches!(e, Some(epimech::model::ModelError::Interrupted)),
        "{e:?}"
    );
    assert_eq!(asked.get(), 10);
    // The library's builds stop with it: from the start, no stage runs to its end.
    let e = epimech::protocol::build_tissue_interruptible(&c, &AtomicBool::new(true)).err();
    assert!(
        matches!(
            e,
            Some(RunError::Model(epimech::model::ModelError::Interrupted))
        ),
        "{e:?}"
    );
}

#[test]
fn an_interrupt_during_an_ablation_stops_it_at_the_next_question() {
    // The trial ablation of a build asks while the wound edge is dressed and the groups
    // are rebuilt: at least once per remaining cell. Told to stop at any of its questions,
    // it stops there with `Interrupted`.
    let c = quick();
    let (centres, tri) = epimech::protocol::initial_mesh(&c).unwrap();
    let fresh = || {
        let p = epimech::protocol::params(&c);
        epimech::model::Tissue::new(p, centres.clone(), tri.clone()).unwrap()
    };
    let centre = epimech::elements::Vector2::new(c.wound.centre[0], c.wound.centre[1]);
    let asked = std::cell::Cell::new(0);
    let count = || {
        asked.set(asked.get() + 1);
        false
    };
    let mut tissue = fresh();
    let removed = tissue
        .ablate_interruptible(centre, c.wound.radius, &count)
        .unwrap();
    let questions = asked.get();
    let cells = tissue.centres.len();
    assert!(removed > 0 && cells > 0);
    assert!(
        questions >= cells,
        "{questions} questions for {cells} cells"
    );
    for stop in [1, questions / 2, questions] {
        asked.set(0);
        let stop_there = || {
            asked.set(asked.get() + 1);
            asked.get() >= stop
        };
        let e = fresh()
            .ablate_interruptible(centre, c.wound.radius, &stop_there)
            .err();
        assert!(
            matches!(e, Some(epimech::model::ModelError::Interrupted)),
            "stop at {stop}: {e:?}"
        );
        assert_eq!(asked.get(), stop);
    }
}
