//! Tests of the measured-data reader and of every output writer.
//!
//! Pictures are written under Cargo's per-target temporary folder
//! (`target/tmp/output-pictures`) so that they can be looked at after a run.

use std::path::{Path, PathBuf};

use epimech::data::{DataError, Series};
use epimech::output::{
    contour_map, draw_tissue, plot_lines, plot_with_residual_labelled, read_timeseries, write_pvd,
    write_vtu, LineSeries, MapCell, OutputError, SeriesStyle, StepRecord, TimeSeriesWriter,
    VtkSeries,
};

#[path = "output/fixture.rs"]
mod fixture;

use fixture::hex_patch;

fn measured_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/wing_disc_wound_area.csv")
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("output-tests")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pictures() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("output-pictures");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_temp(name: &str, text: &str) -> PathBuf {
    let path = scratch("data").join(name);
    std::fs::write(&path, text).unwrap();
    path
}

// ---------------------------------------------------------------- data

#[test]
fn measured_file_reads_in_si_and_relative_units() {
    let path = measured_path();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 22, "header plus 21 rows expected");
    let s = Series::read(&path).unwrap();
    assert_eq!(s.len(), 21);
    assert_eq!(s.values[0], 1.0);
    assert!(s.std.is_none());
    assert!(s.source.ends_with("wing_disc_wound_area.csv"));
    assert!(s.times_s.windows(2).all(|w| w[1] > w[0]));
    // An independent parse of the text: seconds are minutes times 60, relative is
    // percent over 100.
    for (i, line) in lines[1..].iter().enumerate() {
        let mut f = line.split(',');
        let minutes: f64 = f.next().unwrap().trim().parse().unwrap();
        let percent: f64 = f.next().unwrap().trim().parse().unwrap();
        assert_eq!(s.times_s[i], minutes * 60.0, "row {i}");
        assert!(
            (s.values[i] - percent / 100.0).abs() <= 1e-15 * percent,
            "row {i}"
        );
    }
}

fn read_err(name: &str, text: &str) -> DataError {
    let path = write_temp(name, text);
    let err = Series::read(&path).expect_err(text);
    let msg = err.to_string();
    assert!(msg.contains(name), "message `{msg}` should name the file");
    err
}

fn line_of(err: &DataError) -> Option<u64> {
    match err {
        DataError::Csv { line, .. }
        | DataError::NoRows { line, .. }
        | DataError::Header { line, .. }
        | DataError::FieldCount { line, .. }
        | DataError::BadNumber { line, .. }
        | DataError::NotFinite { line, .. }
        | DataError::Negative { line, .. }
        | DataError::NonIncreasing { line, .. } => Some(*line),
        _ => None,
    }
}

/// File name, contents, expected line, expected error kind.
type Case = (&'static str, String, u64, fn(&DataError) -> bool);

#[test]
fn every_bad_row_class_is_reported_with_its_line() {
    let h = "time_min,area_percent\n";
    let cases: Vec<Case> = vec![
        ("bad_number.csv", format!("{h}0,100\n3,abc\n"), 3, |e| {
            matches!(e, DataError::BadNumber { .. })
        }),
        ("bad_time.csv", format!("{h}0,100\n3,90\nx,80\n"), 4, |e| {
            matches!(e, DataError::BadNumber { .. })
        }),
        ("too_many.csv", format!("{h}0,100\n3,90,1\n"), 3, |e| {
            matches!(
                e,
                DataError::FieldCount {
                    expected: 2,
                    found: 3,
                    ..
                }
            )
        }),
        ("too_few.csv", format!("{h}0,100\n3,90\n6\n"), 4, |e| {
            matches!(
                e,
                DataError::FieldCount {
                    expected: 2,
                    found: 1,
                    ..
                }
            )
        }),
        ("nan.csv", format!("{h}0,NaN\n"), 2, |e| {
            matches!(e, DataError::NotFinite { .. })
        }),
        ("inf.csv", format!("{h}0,100\ninf,90\n"), 3, |e| {
            matches!(e, DataError::NotFinite { .. })
        }),
        ("neg_area.csv", format!("{h}0,100\n3,90\n6,-1\n"), 4, |e| {
            matches!(e, DataError::Negative { .. })
        }),
        (
            "neg_std.csv",
            "time_s,area_rel,std_rel\n0,1,0.1\n10,0.9,-0.1\n".into(),
            3,
            |e| matches!(e, DataError::Negative { .. }),
        ),
        (
            "repeat_time.csv",
            format!("{h}0,100\n3,90\n3,80\n"),
            4,
            |e| matches!(e, DataError::NonIncreasing { .. }),
        ),
        ("back_time.csv", format!("{h}0,100\n6,90\n3,80\n"), 4, |e| {
            matches!(e, DataError::NonIncreasing { .. })
        }),
        (
            "unknown_header.csv",
            "time_h,area_percent\n0,100\n".into(),
            1,
            |e| matches!(e, DataError::Header { .. }),
        ),
        ("missing_area.csv", "time_min\n0\n".into(), 1, |e| {
            matches!(e, DataError::Header { .. })
        }),
        ("no_header.csv", "0,100\n3,90\n".into(), 1, |e| {
            matches!(e, DataError::Header { .. })
        }),
        ("header_only.csv", h.into(), 1, |e| {
            matches!(e, DataError::NoRows { .. })
        }),
        // Comments and blank lines are skipped but still counted.
        (
            "commented.csv",
            format!("# note\n{h}\n0,100\n3,x\n"),
            5,
            |e| matches!(e, DataError::BadNumber { .. }),
        ),
    ];
    for (name, text, line, is_kind) in cases {
        let err = read_err(name, &text);
        assert!(is_kind(&err), "{name}: wrong kind {err:?}");
        assert_eq!(line_of(&err), Some(line), "{name}: {err}");
        assert!(
            err.to_string().contains(&format!(":{line}:")),
            "{name}: {err}"
        );
    }
    assert!(matches!(read_err("empty.csv", ""), DataError::Empty { .. }));
    assert!(matches!(
        read_err("blank.csv", "\n\n  \n"),
        DataError::Empty { .. }
    ));
    let missing = scratch("data").join("does_not_exist.csv");
    assert!(matches!(Series::read(missing), Err(DataError::Io { .. })));
}

#[test]
fn write_then_read_round_trips() {
    let s = Series {
        times_s: vec![0.0, 90.0, 180.5, 1000.0],
        values: vec![1.0, 1.37, 0.81234567890123, 0.2],
        std: Some(vec![0.0, 0.05, 0.1, 0.02]),
        source: "synthetic".into(),
    };
    let path = scratch("data").join("round_trip.csv");
    s.write(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("time_min,area_percent,std_percent\n"));
    assert!(
        !text.contains("synthetic"),
        "a written file must not say how it was made"
    );
    let back = Series::read(&path).unwrap();
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(1.0))
    };
    assert!(close(&back.times_s, &s.times_s), "{:?}", back.times_s);
    assert!(close(&back.values, &s.values), "{:?}", back.values);
    assert!(close(back.std.as_ref().unwrap(), s.std.as_ref().unwrap()));

    let mut measured = Series::read(measured_path()).unwrap();
    measured.std = None;
    let path = scratch("data").join("measured_copy.csv");
    measured.write(&path).unwrap();
    assert!(std::fs::read_to_string(&path)
        .unwrap()
        .starts_with("time_min,area_percent\n"));
    let back = Series::read(&path).unwrap();
    assert!(close(&back.values, &measured.values));
    assert!(close(&back.times_s, &measured.times_s));

    let bad = Series {
        times_s: vec![0.0, 1.0],
        values: vec![1.0],
        std: None,
        source: "bad".into(),
    };
    assert!(bad.write(scratch("data").join("bad.csv")).is_err());
}

// ---------------------------------------------------------------- time series

fn record(i: usize) -> StepRecord {
    let t = i as f64 * 0.25;
    StepRecord {
        time_s: t,
        phase: if i < 2 {
            "ablation".into()
        } else {
            "closure, early".into()
        },
        wound_area: 10.0 - t,
        wound_area_rel: 1.0 - 0.1 * t,
        energy_total: 1.0 / 3.0 + t,
        energy_elastic: 0.125,
        energy_area: 2.0e-9 * t,
        n_remodel: i % 3,
        newton_iterations: 4 + i,
        residual_norm: 1e-11 / (1.0 + t),
        dt_s: 0.25,
        max_area_change: 0.03125 * t,
    }
}

#[test]
fn timeseries_is_flushed_and_byte_identical() {
    let dir = scratch("series");
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    let mut wa = TimeSeriesWriter::create(&a).unwrap();
    let mut wb = TimeSeriesWriter::create(&b).unwrap();
    for i in 0..5 {
        wa.write(&record(i)).unwrap();
        wb.write(&record(i)).unwrap();
        // Readable while the writer is alive: every row is already on disk.
        let rows = read_timeseries(&a).unwrap();
        assert_eq!(rows.len(), i + 1);
        assert_eq!(rows[i].phase, record(i).phase);
        assert_eq!(rows[i].newton_iterations, record(i).newton_iterations);
        let rel = (rows[i].energy_total - record(i).energy_total).abs() / record(i).energy_total;
        assert!(rel < 1e-9);
    }
    let bytes_a = std::fs::read(&a).unwrap();
    assert_eq!(bytes_a, std::fs::read(&b).unwrap());
    let text = String::from_utf8(bytes_a).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "time_s,phase,wound_area,wound_area_rel,energy_total,energy_elastic,energy_area,\
         n_remodel,newton_iterations,residual_norm,dt_s,max_area_change"
    );
    assert_eq!(text.lines().count(), 6);
    assert!(text.contains("\"closure, early\""));
    drop(wa);
    drop(wb);

    let c = TimeSeriesWriter::in_dir(&dir).unwrap();
    assert_eq!(c.path(), dir.join("timeseries.csv"));
    assert!(matches!(
        TimeSeriesWriter::create(dir.join("a.csv/not_a_dir.csv")),
        Err(OutputError::Io { .. })
    ));
}

// ---------------------------------------------------------------- VTK

/// Checks that tags nest properly; enough XML for a file written by hand.
fn assert_tags_balanced(text: &str) {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find('<') {
        rest = &rest[start..];
        if rest.starts_with("<?") {
            rest = &rest[rest.find("?>").expect("unclosed <?") + 2..];
            continue;
        }
        if rest.starts_with("<!--") {
            let end = rest.find("-->").expect("unclosed comment");
            assert!(!rest[4..end].contains("--"), "`--` inside a comment");
            rest = &rest[end + 3..];
            continue;
        }
        let end = rest.find('>').expect("unclosed tag");
        let tag = &rest[1..end];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') {
            stack.push(tag.split_whitespace().next().unwrap().to_string());
        }
        rest = &rest[end + 1..];
    }
    assert!(stack.is_empty(), "unclosed tags {stack:?}");
}

fn attr(text: &str, name: &str) -> usize {
    let pat = format!("{name}=\"");
    let i = text.find(&pat).unwrap() + pat.len();
    text[i..i + text[i..].find('"').unwrap()].parse().unwrap()
}

/// The whitespace-separated values of the DataArray named `name`.
fn array<'a>(text: &'a str, name: &str) -> Vec<&'a str> {
    let i = text.find(&format!("Name=\"{name}\"")).unwrap();
    let open = i + text[i..].find('>').unwrap() + 1;
    let close = open + text[open..].find("</DataArray>").unwrap();
    text[open..close].split_whitespace().collect()
}

#[test]
fn vtu_counts_match_the_snapshot() {
    let s = hex_patch(2);
    let path = scratch("vtk").join("hex.vtu");
    write_vtu(&path, &s).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("<?xml"));
    assert_tags_balanced(&text);

    let corners: usize = s.cells.iter().map(Vec::len).sum();
    let wound = s.wound.as_ref().unwrap().len();
    let n_points = corners + 2 * s.bars.len() + s.centres.len() + wound;
    let n_cells = s.cells.len() + s.bars.len() + s.centres.len() + s.triangles.len() + 1;
    assert_eq!(attr(&text, "NumberOfPoints"), n_points);
    assert_eq!(attr(&text, "NumberOfCells"), n_cells);
    assert_eq!(array(&text, "Points").len(), 3 * n_points);
    let offsets = array(&text, "offsets");
    assert_eq!(offsets.len(), n_cells);
    let conn = array(&text, "connectivity");
    assert_eq!(
        offsets.last().unwrap().parse::<usize>().unwrap(),
        conn.len()
    );
    assert!(conn.iter().all(|c| c.parse::<usize>().unwrap() < n_points));
    let types = array(&text, "types");
    assert_eq!(types.len(), n_cells);
    assert_eq!(types.iter().filter(|t| **t == "7").count(), s.cells.len());
    assert_eq!(types.iter().filter(|t| **t == "3").count(), s.bars.len());
    for name in ["role", "area_ratio", "tension", "strain", "kind"] {
        assert_eq!(array(&text, name).len(), n_cells, "{name}");
    }
    // Every number parses, i.e. no NaN/inf placeholders that VTK would reject.
    for name in ["Points", "area_ratio", "tension", "strain"] {
        assert!(array(&text, name)
            .iter()
            .all(|v| v.parse::<f64>().unwrap().is_finite()));
    }
    let kinds = array(&text, "kind");
    assert_eq!(
        kinds.iter().filter(|k| **k == "2").count(),
        6,
        "six wound-edge bars"
    );
    assert_eq!(array(&text, "TimeValue"), vec!["3.72e2"]);

    let mut bad = s.clone();
    bad.triangles.push([0, 1, 10_000]);
    let err = write_vtu(scratch("vtk").join("bad.vtu"), &bad).unwrap_err();
    assert!(matches!(err, OutputError::Input { .. }));
    assert!(err.path().ends_with("bad.vtu"));
}

#[test]
fn pvd_lists_the_snapshots() {
    let dir = scratch("vtk_series");
    let mut series = VtkSeries::new(&dir, "tissue");
    let mut s = hex_patch(1);
    for k in 0..3 {
        s.time_s = 60.0 * k as f64;
        series.write(&s).unwrap();
    }
    let text = std::fs::read_to_string(dir.join("snapshots.pvd")).unwrap();
    assert_tags_balanced(&text);
    assert_eq!(text.matches("<DataSet").count(), 3);
    for (t, name) in series.entries() {
        assert!(dir.join(name).exists());
        assert!(text.contains(&format!(
            "timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{name}\""
        )));
    }
    let pvd = write_pvd(&dir, &[(0.0, "a&b.vtu".into())]).unwrap();
    assert!(std::fs::read_to_string(pvd)
        .unwrap()
        .contains("a&amp;b.vtu"));
    assert!(write_pvd(&dir, &[(f64::NAN, "x.vtu".into())]).is_err());
}

// ---------------------------------------------------------------- pictures

fn assert_pictures(base: &Path) {
    let name = base.file_name().unwrap().to_str().unwrap();
    let png = base.with_file_name(format!("{name}.png"));
    let svg = base.with_file_name(format!("{name}.svg"));
    let png_bytes = std::fs::read(&png).unwrap();
    assert!(
        png_bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{png:?} is not a PNG"
    );
    assert!(png_bytes.len() > 5_000, "{png:?} is suspiciously small");
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.contains("<svg") && svg_text.trim_end().ends_with("</svg>"));
    assert!(svg_text.contains("<text"), "{svg:?} has no text");
}

#[test]
fn tissue_picture_is_drawn() {
    let s = hex_patch(4);
    let base = pictures().join("tissue_hex");
    draw_tissue(&s, &base, "hexagonal patch").unwrap();
    assert_pictures(&base);
    let svg = std::fs::read_to_string(pictures().join("tissue_hex.svg")).unwrap();
    assert!(
        svg.contains("t = 6.20 min (closure)"),
        "title carries the time"
    );

    let mut compressed = hex_patch(2);
    for b in &mut compressed.bars {
        b.tension -= 0.8;
    }
    compressed.time_s = 4.0;
    compressed.phase = String::new();
    let base = pictures().join("tissue_compressed.t4");
    draw_tissue(&compressed, &base, "").unwrap();
    assert_pictures(&base);

    let mut bad = hex_patch(1);
    bad.cell_area_ratio.pop();
    assert!(matches!(
        draw_tissue(&bad, pictures().join("bad"), "x"),
        Err(OutputError::Input { .. })
    ));
}

/// A smooth made-up curve with the measured shape (recoil then closure), used as a
/// stand-in fit; its numbers come from this formula, not from the data.
fn made_up_fit(t_min: f64) -> f64 {
    1.0 + 1.6 * (t_min / 6.0) * (-t_min / 6.0).exp() * 2.0 - 0.8 * (1.0 - (-t_min / 40.0).exp())
}

#[test]
fn line_and_residual_plots_are_drawn() {
    let data = Series::read(measured_path()).unwrap();
    let t = data.times_min();
    let err: Vec<f64> = data.values.iter().map(|v| 0.1 * v).collect();
    let points: Vec<(f64, f64)> = t.iter().copied().zip(data.values.iter().copied()).collect();
    let fit: Vec<(f64, f64)> = (0..=120)
        .map(|i| 0.5 * i as f64)
        .map(|x| (x, made_up_fit(x)))
        .collect();
    let series = [
        LineSeries::new(
            "measured",
            points.clone(),
            SeriesStyle::PointsWithErrorBars(err.clone()),
        ),
        LineSeries::new("model", fit.clone(), SeriesStyle::Line),
        LineSeries::new(
            "model, shifted",
            fit.iter().map(|&(x, y)| (x + 3.0, y)).collect(),
            SeriesStyle::DashedLine,
        ),
        LineSeries::new(
            "samples",
            points.iter().map(|&(x, y)| (x, 0.5 * y)).collect(),
            SeriesStyle::Points,
        ),
    ];
    let base = pictures().join("lines");
    plot_lines(
        &base,
        "wound area",
        "time after ablation (min)",
        "A(t) / A(t_ab)",
        &series,
    )
    .unwrap();
    assert_pictures(&base);

    let residual: Vec<(f64, f64)> = points
        .iter()
        .map(|&(x, y)| (x, y - made_up_fit(x)))
        .collect();
    let base = pictures().join("residual");
    plot_with_residual_labelled(
        &base,
        "fit and residual",
        "time after ablation (min)",
        "A(t) / A(t_ab)",
        (&t, &data.values, &err),
        fit,
        residual,
    )
    .unwrap();
    assert_pictures(&base);

    let bad = [LineSeries::new(
        "x",
        vec![(0.0, 1.0)],
        SeriesStyle::PointsWithErrorBars(vec![]),
    )];
    assert!(matches!(
        plot_lines(pictures().join("bad_lines"), "", "", "", &bad),
        Err(OutputError::Input { .. })
    ));
    assert!(plot_lines(pictures().join("empty_lines"), "", "", "", &[]).is_err());
}

#[test]
fn contour_map_tells_open_stopped_and_missing_runs_apart() {
    let xs: Vec<f64> = (0..8).map(|i| 0.2 + 0.25 * i as f64).collect();
    let ys: Vec<f64> = (0..6).map(|j| 0.5 + 0.3 * j as f64).collect();
    let values: Vec<Vec<MapCell>> = xs
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            ys.iter()
                .enumerate()
                .map(|(j, &y)| match (i + j) % 7 {
                    0 => MapCell::Stopped,
                    _ if x * y <= 0.3 => MapCell::NotClosed,
                    _ => MapCell::Value(30.0 / (x * y)),
                })
                .collect()
        })
        .collect();
    let base = pictures().join("contour");
    contour_map(
        &base,
        "closure time",
        "k_D",
        "k_V",
        &xs,
        &ys,
        &values,
        "closure time (min)",
    )
    .unwrap();
    assert_pictures(&base);
    let svg = std::fs::read_to_string(pictures().join("contour.svg")).unwrap();
    // Each kind present has its legend entry, and only those: no run is missing here.
    assert!(svg.contains("did not close") && svg.contains("numerical stop"));
    assert!(!svg.contains("not run"));
    // The stop's fill is its own colour, distinct from the white of "did not close".
    assert!(svg.contains("#464646"), "no dark-grey stop cell");

    let transposed: Vec<Vec<MapCell>> = (0..ys.len())
        .map(|j| values.iter().map(|c| c[j]).collect())
        .collect();
    let err = contour_map(
        pictures().join("bad_map"),
        "",
        "",
        "",
        &xs,
        &ys,
        &transposed,
        "",
    )
    .unwrap_err();
    assert!(matches!(err, OutputError::Input { .. }));
}
