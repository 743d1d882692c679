//! Issue 9: a fuzz-style property test over the configuration. Random values for random
//! keys (every key, with extremes, within and beyond their ranges) on a tiny tissue must
//! give either a refusal that names a key it set, or a run with no panic whose every row
//! is finite. An allocation abort would end the test binary, so it is caught too.
//!
//! CI tries `EPIMECH_FUZZ_CASES` cases (default 300, about 5 s); set it higher for the
//! full version, e.g. `EPIMECH_FUZZ_CASES=3000 cargo test --release --test fuzz_config
//! -- --nocapture`. `EPIMECH_FUZZ_SEED` picks another sequence.

use epimech::config::Config;
use epimech::protocol::{run, RecordLog};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A tiny run: 37 cells, short phases, so that a case that runs costs milliseconds.
fn base() -> Config {
    let mut c = Config::default();
    c.tissue.rings = 3;
    c.protocol.precondition_max = 400.0;
    c.protocol.recoil_duration = 20.0;
    c.protocol.t_end = 60.0;
    c.output.data_file = None;
    c.output.pictures = false;
    c.output.vtk = false;
    c
}

fn float(rng: &mut ChaCha8Rng, default: f64) -> toml::Value {
    const EXTREMES: [f64; 14] = [
        0.0,
        -0.0,
        -1.0,
        1.0,
        1e-300,
        -1e-300,
        1e300,
        -1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::MAX,
        f64::MIN_POSITIVE,
        0.5,
    ];
    let v = match rng.gen_range(0..4) {
        0 => EXTREMES[rng.gen_range(0..EXTREMES.len())],
        // Near the default: mostly admissible, the interesting cases.
        1 | 2 => default * rng.gen_range(0.25..4.0),
        _ => rng.gen_range(-10.0..10.0) * 10f64.powi(rng.gen_range(-6..7)),
    };
    toml::Value::Float(v)
}

fn integer(rng: &mut ChaCha8Rng, default: i64) -> toml::Value {
    const EXTREMES: [i64; 10] = [
        0,
        1,
        2,
        -1,
        1_000,
        1_000_000,
        1_000_000_000_000_000_000,
        i64::MAX,
        i64::MIN,
        100_000,
    ];
    let v = match rng.gen_range(0..3) {
        0 => EXTREMES[rng.gen_range(0..EXTREMES.len())],
        _ => (default + rng.gen_range(-3..4)).max(-1),
    };
    toml::Value::Integer(v)
}

/// A random value for `key`, usually of its type, sometimes of another.
fn value(rng: &mut ChaCha8Rng, key: &str, default: &toml::Value) -> toml::Value {
    if rng.gen_bool(0.05) {
        return match rng.gen_range(0..3) {
            0 => toml::Value::String("x".into()),
            1 => toml::Value::Boolean(true),
            _ => toml::Value::Array(vec![1.0.into(), 2.0.into(), 3.0.into()]),
        };
    }
    match default {
        toml::Value::Float(d) => float(rng, *d),
        toml::Value::Integer(d) => integer(rng, *d),
        toml::Value::Boolean(_) => toml::Value::Boolean(rng.gen()),
        toml::Value::Array(a) => {
            let n = if rng.gen_bool(0.8) {
                a.len()
            } else {
                rng.gen_range(0..4)
            };
            toml::Value::Array((0..n).map(|_| float(rng, 0.3)).collect())
        }
        toml::Value::String(_) => {
            let options: &[&str] = match key {
                "tissue.shape" => &["disc", "round", "rectangle", "hexagon"],
                "boundary.outer" => &["clamped", "free", ""],
                "solver.ordering" => &["minimum-degree", "nested-dissection", "amd"],
                _ => &["", " ", "does/not/exist.csv", "Cargo.toml"],
            };
            toml::Value::String(options[rng.gen_range(0..options.len())].into())
        }
        other => other.clone(),
    }
}

fn default_of(root: &toml::Value, key: &str) -> toml::Value {
    let (s, f) = key.split_once('.').unwrap();
    root[s][f].clone()
}

#[derive(Default, Debug)]
struct Tally {
    refused: usize,
    ran: usize,
    completed: usize,
    stopped: usize,
    rows: usize,
}

#[test]
fn random_configurations_are_refused_or_run_finitely() {
    let cases: usize = std::env::var("EPIMECH_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let seed: u64 = std::env::var("EPIMECH_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let base = base();
    let root = toml::Value::try_from(&base).unwrap();
    let keys = Config::keys();
    let start = Instant::now();
    let mut tally = Tally::default();
    let mut problems = Vec::new();
    for case in 0..cases {
        let n = rng.gen_range(1..=3);
        let assignments: Vec<(String, toml::Value)> = (0..n)
            .map(|_| {
                let key = keys[rng.gen_range(0..keys.len())].clone();
                let v = value(&mut rng, &key, &default_of(&root, &key));
                (key, v)
            })
            .collect();
        let what = format!(
            "case {case}: {}",
            epimech::config::describe_assignments(&assignments)
        );
        let named = |msg: &str| {
            assignments.iter().any(|(k, _)| {
                msg.contains(k.as_str())
                    || msg.contains(k.split_once('.').unwrap().0)
                    // A path is named by its value (the file that could not be read).
                    || assignments.iter().any(|(_, v)| {
                        v.as_str().is_some_and(|s| !s.trim().is_empty() && msg.contains(s))
                    })
            })
        };
        let config = match base.with_values(&assignments) {
            Err(e) => {
                tally.refused += 1;
                let msg = e.to_string();
                if !named(&msg) {
                    problems.push(format!("{what}: refusal names no key it set: {msg}"));
                }
                continue;
            }
            Ok(c) => c,
        };
        // Bounded in time: a long run is stopped between steps, as Ctrl-C would.
        let cancel = Arc::new(AtomicBool::new(false));
        let timer = {
            let cancel = cancel.clone();
            std::thread::spawn(move || {
                let t = Instant::now();
                while !cancel.load(Ordering::Relaxed) && t.elapsed() < Duration::from_secs(2) {
                    std::thread::sleep(Duration::from_millis(5));
                }
                cancel.store(true, Ordering::Relaxed);
            })
        };
        let mut obs = RecordLog::default();
        let t0 = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run(&config, &mut obs, &cancel)
        }));
        let took = t0.elapsed().as_secs_f64();
        cancel.store(true, Ordering::Relaxed);
        let _ = timer.join();
        if took > 0.5 {
            println!("{what}: {took:.1} s");
        }
        match outcome {
            Err(_) => problems.push(format!("{what}: panicked")),
            Ok(Err(e)) => {
                tally.refused += 1;
                let msg = e.to_string();
                if !named(&msg) {
                    problems.push(format!("{what}: run refused without naming a key: {msg}"));
                }
            }
            Ok(Ok(s)) => {
                tally.ran += 1;
                if s.completed {
                    tally.completed += 1;
                } else {
                    tally.stopped += 1;
                }
                tally.rows += obs.0.len();
                for r in &obs.0 {
                    let mut values = vec![
                        r.time_s,
                        r.wound_area,
                        r.energy_total,
                        r.energy_elastic,
                        r.energy_area,
                        r.residual_norm,
                        r.dt_s,
                        r.max_area_change,
                    ];
                    if r.phase != "precondition" {
                        values.push(r.wound_area_rel);
                    }
                    if values.iter().any(|v| !v.is_finite()) {
                        problems.push(format!("{what}: non-finite row {r:?}"));
                        break;
                    }
                }
            }
        }
    }
    println!(
        "fuzz: {cases} cases (seed {seed}) in {:.1} s: {tally:?}",
        start.elapsed().as_secs_f64()
    );
    for p in &problems {
        println!("{p}");
    }
    assert!(
        problems.is_empty(),
        "{} problems, first: {}",
        problems.len(),
        problems[0]
    );
    // The sample must exercise both outcomes, or it tests nothing.
    assert!(tally.refused > 0 && tally.ran > 0, "{tally:?}");
}
