//! A run names the area its A(t) is divided by (`protocol.normalisation`, docs/MODEL.md
//! §8): the progress line and the pictures' wound-area axis say A/A(t_ab) under
//! "opened" and A/A_cells under "ablated_cells", and the progress line's figure is the
//! time series' `wound_area_rel`.

use epimech::app::run::wound_area_axis;
use epimech::config::Config;
use epimech::model::protocol::Normalisation;
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("epimech-labels-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short run of a 5-ring disc under `normalisation`: its progress lines (stderr is not a
/// terminal here, so they are printed) and its time series' (time, wound_area_rel) after
/// ablation.
fn short_run(normalisation: &str) -> (String, Vec<(f64, f64)>) {
    let dir = scratch(normalisation);
    let file = dir.join("config.toml");
    let toml = format!(
        "[tissue]\nrings = 5\n[protocol]\nrecoil_duration = 20.0\nt_end = 40.0\n\
         normalisation = \"{normalisation}\"\n[output]\npictures = false\nvtk = false\n"
    );
    std::fs::write(&file, toml).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_epimech"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "run failed: {err}");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (phase, time, rel) = (col("phase"), col("time_s"), col("wound_area_rel"));
    let rows = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[phase] != "precondition")
        .map(|f| (f[time].parse().unwrap(), f[rel].parse().unwrap()))
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    (err, rows)
}

/// The (time, figure) of every progress line after ablation that gives A over `symbol`.
fn progress_figures(stderr: &str, symbol: &str) -> Vec<(f64, f64)> {
    let key = format!("A/{symbol} = ");
    stderr
        .lines()
        .filter_map(|l| {
            let t = l.split("t = ").nth(1)?.split(' ').next()?.parse().ok()?;
            let v = l.split(&key).nth(1)?.split(',').next()?.parse().ok()?;
            Some((t, v))
        })
        .collect()
}

#[test]
fn the_progress_line_names_the_normalisation_and_gives_the_series_figure() {
    for (value, symbol, other) in [
        ("opened", "A(t_ab)", "A_cells"),
        ("ablated_cells", "A_cells", "A(t_ab)"),
    ] {
        let (err, rows) = short_run(value);
        let shown = progress_figures(&err, symbol);
        assert!(
            !shown.is_empty(),
            "{value}: no line gives A/{symbol}: {err}"
        );
        assert!(
            !err.contains(&format!("A/{other}")) && !err.contains("A/A_ab"),
            "{value}: a line names another area: {err}"
        );
        // A(t_ab) is the hole at t = 0 after ablation; the ablated cells' area is smaller
        // (the hole opens in the instantaneous response).
        let first = rows[0].1;
        match value {
            "opened" => assert_eq!(first, 1.0, "{value}: A(0)/A(t_ab)"),
            _ => assert!(first > 1.01, "{value}: A(0)/A_cells = {first}"),
        }
        for (t, v) in shown {
            let (_, rel) = rows
                .iter()
                .find(|r| (r.0 - t).abs() < 0.5)
                .unwrap_or_else(|| panic!("{value}: no row at t = {t}"));
            assert!(
                (rel - v).abs() <= 5e-5,
                "{value} at {t} s: {v} against {rel}"
            );
        }
    }
}

#[test]
fn the_wound_area_axis_names_the_normalisation() {
    let mut c = Config::default();
    assert_eq!(wound_area_axis(&c), "A / A(t_ab) (%)");
    c.protocol.normalisation = Normalisation::AblatedCells;
    assert_eq!(wound_area_axis(&c), "A / A_cells (%)");
}
