//! Pictures of a sweep: maps over two keys (Figs 11, 13, 14), energy curves over one
//! (Figs 7–10, 12).

use super::table::{value_number, value_text, Status, SweepRow};
use crate::model::protocol::Normalisation;
use crate::output::{contour_map, plot_lines, read_timeseries, LineSeries, MapCell, SeriesStyle};
use std::path::Path;

/// The paper's symbol for a key, for axis labels and legends.
pub fn symbol(key: &str) -> &str {
    match key {
        "material.k_d" => "k_D",
        "material.k_v" => "k_V",
        "material.eps_d" => "ε_D",
        "material.eps_v" => "ε_V",
        "purse_string.eps_w" | "material.eps_w" => "ε_w",
        "remodel.delta" | "material.delta" => "δ",
        "material.gamma_d" => "γ_D",
        "material.gamma_v" => "γ_V",
        "material.lambda_a" => "λ_A",
        other => other,
    }
}

/// Draws the pictures that suit the number of swept keys; returns warnings (a picture is
/// never worth failing a sweep for).
pub fn write_pictures(out: &Path, keys: &[String], rows: &[SweepRow]) -> Vec<String> {
    let mut warnings = Vec::new();
    let mut warn = |r: Result<(), String>| {
        if let Err(e) = r {
            warnings.push(e);
        }
    };
    match keys {
        [x, y] => {
            warn(maps(out, x, y, rows));
        }
        [key] => {
            warn(closure_curve(out, key, rows));
            warn(energy_curves(out, key, rows));
        }
        _ => {}
    }
    warnings
}

/// Grid coordinates of a value list, sorted, with each value's position; None unless
/// every value is a number.
fn axis(values: &[f64]) -> Option<Vec<f64>> {
    let mut v = values.to_vec();
    if v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    v.sort_by(f64::total_cmp);
    v.dedup();
    Some(v)
}

fn maps(out: &Path, kx: &str, ky: &str, rows: &[SweepRow]) -> Result<(), String> {
    let coords: Option<Vec<(f64, f64)>> = rows
        .iter()
        .map(|r| {
            Some((
                value_number(&r.assignments[0].1)?,
                value_number(&r.assignments[1].1)?,
            ))
        })
        .collect();
    let coords = coords.ok_or("maps need numeric swept values")?;
    let xs = axis(&coords.iter().map(|c| c.0).collect::<Vec<_>>()).ok_or("non-finite x")?;
    let ys = axis(&coords.iter().map(|c| c.1).collect::<Vec<_>>()).ok_or("non-finite y")?;
    let pos = |v: f64, grid: &[f64]| grid.iter().position(|g| *g == v);
    let grid = |value: &dyn Fn(&SweepRow) -> Option<f64>| {
        let mut g = vec![vec![MapCell::Missing; ys.len()]; xs.len()];
        for (r, &(x, y)) in rows.iter().zip(&coords) {
            if let (Some(i), Some(j)) = (pos(x, &xs), pos(y, &ys)) {
                g[i][j] = r.map_cell(value(r));
            }
        }
        g
    };
    let (sx, sy) = (symbol(kx), symbol(ky));
    let closure = grid(&|r| r.closure_time_s().map(|t| t / 60.0));
    contour_map(
        out.join("closure_time_map"),
        &format!("Closure time over ({sx}, {sy})"),
        sx,
        sy,
        &xs,
        &ys,
        &closure,
        "closure time (min)",
    )
    .map_err(|e| e.to_string())?;
    let remodel = grid(&|r| r.n_remodel().map(|n| n as f64));
    contour_map(
        out.join("n_remodel_map"),
        &format!("N_remodel over ({sx}, {sy})"),
        sx,
        sy,
        &xs,
        &ys,
        &remodel,
        "N_remodel",
    )
    .map_err(|e| e.to_string())
}

fn closure_curve(out: &Path, key: &str, rows: &[SweepRow]) -> Result<(), String> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            Some((
                value_number(&r.assignments[0].1)?,
                r.closure_time_s()? / 60.0,
            ))
        })
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let s = symbol(key);
    plot_lines(
        out.join("closure_time"),
        &format!("Closure time against {s} (runs that closed)"),
        s,
        "closure time (min)",
        &[LineSeries::new("model", pts, SeriesStyle::Points)],
    )
    .map_err(|e| e.to_string())
}

/// The area A(t) of the run in `dir` is reported over, as its `config.toml` names it
/// (`protocol.normalisation`; A(t_ab) where the file or the key is missing, the default).
fn normalisation_of(dir: &Path) -> Normalisation {
    std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|s| s.parse::<toml::Table>().ok())
        .and_then(|t| {
            t.get("protocol")?
                .get("normalisation")?
                .clone()
                .try_into()
                .ok()
        })
        .unwrap_or(Normalisation::Opened)
}

/// The wound-area axis over the runs' normalisations: A over the one they share, or over
/// "each run's reference" when they differ (a sweep over `protocol.normalisation`).
fn area_axis(references: &std::collections::BTreeSet<Normalisation>) -> String {
    let symbols: Vec<&str> = references.iter().map(|n| n.symbol()).collect();
    match symbols.as_slice() {
        [one] => format!("A / {one} (%)"),
        [] => format!("A / {} (%)", Normalisation::Opened.symbol()),
        many => format!("A / its run's {} (%)", many.join(" or ")),
    }
}

/// W_E against time after ablation and against A over the area each run's
/// `protocol.normalisation` names, one curve per run that has a time series (a failed
/// run's curve shows how far it got).
fn energy_curves(out: &Path, key: &str, rows: &[SweepRow]) -> Result<(), String> {
    let s = symbol(key);
    let mut in_time = Vec::new();
    let mut in_area = Vec::new();
    let mut references = std::collections::BTreeSet::new();
    for r in rows {
        let Ok(records) = read_timeseries(out.join(&r.dir_name).join("timeseries.csv")) else {
            continue;
        };
        references.insert(normalisation_of(&out.join(&r.dir_name)));
        let post: Vec<_> = records
            .iter()
            .filter(|x| x.phase != "precondition")
            .collect();
        let failed = if r.status == Status::Failed {
            " (failed)"
        } else {
            ""
        };
        let label = format!("{s} = {}{failed}", value_text(&r.assignments[0].1));
        in_time.push(LineSeries::new(
            label.clone(),
            post.iter()
                .map(|x| (x.time_s / 60.0, x.energy_elastic))
                .collect(),
            SeriesStyle::Line,
        ));
        in_area.push(LineSeries::new(
            label,
            post.iter()
                .filter(|x| x.wound_area_rel.is_finite())
                .map(|x| (100.0 * x.wound_area_rel, x.energy_elastic))
                .collect(),
            SeriesStyle::Line,
        ));
    }
    if in_time.is_empty() {
        return Err("no run has a readable timeseries.csv; energy plots not drawn".into());
    }
    plot_lines(
        out.join("energy_vs_time"),
        &format!("Elastic energy in time for a range of {s}"),
        "time after ablation (min)",
        "W_E",
        &in_time,
    )
    .map_err(|e| e.to_string())?;
    plot_lines(
        out.join("energy_vs_area"),
        &format!("Elastic energy against wound area for a range of {s}"),
        &area_axis(&references),
        "W_E",
        &in_area,
    )
    .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn the_area_axis_names_the_runs_normalisation() {
        let dir = std::env::temp_dir().join(format!("epimech-plots-{}", std::process::id()));
        let run = |name: &str, body: &str| {
            let d = dir.join(name);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("config.toml"), body).unwrap();
            normalisation_of(&d)
        };
        let cells = run("cells", "[protocol]\nnormalisation = \"ablated_cells\"\n");
        let opened = run("opened", "[protocol]\nt_end = 60.0\n");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(cells, Normalisation::AblatedCells);
        assert_eq!(opened, Normalisation::Opened);
        let set = |v: &[Normalisation]| v.iter().copied().collect::<BTreeSet<_>>();
        assert_eq!(area_axis(&set(&[cells])), "A / A_cells (%)");
        assert_eq!(area_axis(&set(&[opened])), "A / A(t_ab) (%)");
        let both = area_axis(&set(&[cells, opened]));
        assert!(
            both.contains("A(t_ab)") && both.contains("A_cells"),
            "{both}"
        );
    }
}
