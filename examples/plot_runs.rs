//! A(t)/A(t_ab) of finished runs in one picture, for the convergence studies of
//! docs/MODEL.md (patch size, boundary, α, Δt).
//!
//! `cargo run --release --example plot_runs -- OUT "TITLE" LABEL=RUN_DIR [LABEL=RUN_DIR…]`
//! writes OUT.svg and OUT.png from each run folder's timeseries.csv (rows after ablation);
//! a label ending in `--` is drawn dashed.

use epimech::output::{plot_lines, read_timeseries, LineSeries, SeriesStyle};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [out, title, runs @ ..] = args.as_slice() else {
        return Err("usage: plot_runs OUT TITLE LABEL=RUN_DIR...".into());
    };
    let mut series = Vec::new();
    for run in runs {
        let (label, dir) = run
            .split_once('=')
            .ok_or_else(|| format!("{run}: expected LABEL=RUN_DIR"))?;
        let rows = read_timeseries(std::path::Path::new(dir).join("timeseries.csv"))?;
        let points = rows
            .iter()
            .filter(|r| r.phase != "precondition")
            .map(|r| (r.time_s / 60.0, r.wound_area_rel))
            .collect();
        let (label, style) = match label.strip_suffix("--") {
            Some(l) => (l, SeriesStyle::DashedLine),
            None => (label, SeriesStyle::Line),
        };
        series.push(LineSeries::new(label, points, style));
    }
    plot_lines(
        out,
        title,
        "time after ablation (min)",
        "A / A(t_ab)",
        &series,
    )?;
    Ok(())
}
