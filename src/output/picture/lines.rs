//! Line and point plots with legends, and data-versus-fit plots with a residual panel.

use std::path::Path;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{font, padded, palette, render, tick_label, Chart, DrawResult, Paint};
use crate::output::OutputError;

/// How a [`LineSeries`] is drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum SeriesStyle {
    Line,
    /// For fits and model curves next to a solid measured line.
    DashedLine,
    Points,
    /// Points with symmetric vertical error bars, one half-width per point.
    PointsWithErrorBars(Vec<f64>),
}

/// One labelled series of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct LineSeries {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: SeriesStyle,
}

impl LineSeries {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: SeriesStyle) -> Self {
        LineSeries {
            label: label.into(),
            points,
            style,
        }
    }

    fn errors(&self) -> Option<&[f64]> {
        match &self.style {
            SeriesStyle::PointsWithErrorBars(e) => Some(e),
            _ => None,
        }
    }

    fn check(&self) -> Result<(), String> {
        let finite = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
        if !self.points.iter().all(finite) {
            return Err(format!("series `{}` has a non-finite point", self.label));
        }
        if let Some(e) = self.errors() {
            if e.len() != self.points.len() {
                return Err(format!(
                    "series `{}`: {} points but {} error bars",
                    self.label,
                    self.points.len(),
                    e.len()
                ));
            }
            if !e.iter().all(|v| v.is_finite() && *v >= 0.0) {
                return Err(format!(
                    "series `{}`: error bars must be finite and >= 0",
                    self.label
                ));
            }
        }
        Ok(())
    }

    /// Bounding box including the error bars.
    fn extent(&self) -> Option<(f64, f64, f64, f64)> {
        let e = self.errors();
        let mut ext: Option<(f64, f64, f64, f64)> = None;
        for (i, &(x, y)) in self.points.iter().enumerate() {
            let d = e.map_or(0.0, |e| e[i]);
            let (a, b, c, dd) = ext.unwrap_or((x, x, y - d, y + d));
            ext = Some((a.min(x), b.max(x), c.min(y - d), dd.max(y + d)));
        }
        ext
    }
}

fn union(series: &[&LineSeries]) -> Option<(f64, f64, f64, f64)> {
    series
        .iter()
        .filter_map(|s| s.extent())
        .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1), a.2.min(b.2), a.3.max(b.3)))
}

fn draw_one<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: &LineSeries,
    colour: RGBColor,
) -> DrawResult<DB> {
    let pts = s.points.iter().copied();
    let anno = match &s.style {
        SeriesStyle::Line => chart.draw_series(plotters::series::LineSeries::new(
            pts,
            colour.stroke_width(2),
        ))?,
        SeriesStyle::DashedLine => {
            chart.draw_series(DashedLineSeries::new(pts, 9, 5, colour.stroke_width(2)))?
        }
        SeriesStyle::Points => {
            chart.draw_series(pts.map(|p| Circle::new(p, 4, colour.filled())))?
        }
        SeriesStyle::PointsWithErrorBars(err) => {
            let style = colour.stroke_width(1);
            chart.draw_series(
                s.points
                    .iter()
                    .zip(err)
                    .map(|(&(x, y), &e)| PathElement::new(vec![(x, y - e), (x, y + e)], style)),
            )?;
            // Caps are a fixed pixel width, so they hang off the ends as composed
            // elements in pixel offsets.
            chart.draw_series(s.points.iter().zip(err).flat_map(|(&(x, y), &e)| {
                [y - e, y + e].map(|yy| {
                    EmptyElement::at((x, yy)) + PathElement::new(vec![(-4, 0), (4, 0)], style)
                })
            }))?;
            chart.draw_series(pts.map(|p| Circle::new(p, 4, colour.filled())))?
        }
    };
    if s.label.is_empty() {
        return Ok(());
    }
    // Legend glyphs must not be generic over the backend (plotters boxes them as
    // 'static), so they are single plain elements rather than composed ones.
    let anno = anno.label(s.label.clone());
    let line = colour.stroke_width(2);
    match s.style {
        SeriesStyle::Line => {
            anno.legend(move |(x, y)| PathElement::new(vec![(x - 2, y), (x + 22, y)], line))
        }
        SeriesStyle::DashedLine => anno.legend(move |(x, y)| {
            DashedPathElement::new(vec![(x - 2, y), (x + 22, y)], 7, 4, line)
        }),
        SeriesStyle::Points | SeriesStyle::PointsWithErrorBars(_) => {
            anno.legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()))
        }
    };
    Ok(())
}

/// The plot corner whose neighbourhood holds the fewest plotted points (segments are
/// sampled), so the legend hides as little as possible.
fn legend_corner(
    series: &[&LineSeries],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> SeriesLabelPosition {
    let mut counts = [0usize; 4]; // UR, UL, LR, LL
    let mut visit = |x: f64, y: f64| {
        let fx = (x - x0) / (x1 - x0);
        let fy = (y - y0) / (y1 - y0);
        let right = fx > 0.6;
        let left = fx < 0.4;
        let up = fy > 0.65;
        let down = fy < 0.35;
        for (k, hit) in [right && up, left && up, right && down, left && down]
            .into_iter()
            .enumerate()
        {
            counts[k] += hit as usize;
        }
    };
    for s in series {
        for w in s.points.windows(2) {
            for i in 0..8 {
                let f = i as f64 / 8.0;
                visit(
                    w[0].0 + f * (w[1].0 - w[0].0),
                    w[0].1 + f * (w[1].1 - w[0].1),
                );
            }
        }
        if let Some(&(x, y)) = s.points.last() {
            visit(x, y);
        }
    }
    let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
    [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ][best]
        .clone()
}

struct Panel<'a> {
    caption: Option<&'a str>,
    x_label: &'a str,
    y_label: &'a str,
    series: Vec<&'a LineSeries>,
    /// Shared x range of stacked panels; `None` fits the data.
    x_range: Option<(f64, f64)>,
    zero_line: bool,
}

impl Panel<'_> {
    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let ext = union(&self.series).unwrap_or((0.0, 1.0, 0.0, 1.0));
        let (xa, xb) = self.x_range.unwrap_or_else(|| padded(ext.0, ext.1, 0.03));
        let (ya, yb) = if self.zero_line {
            let m = ext.2.abs().max(ext.3.abs());
            padded(-m, m, 0.08)
        } else {
            padded(ext.2, ext.3, 0.06)
        };
        let mut builder = ChartBuilder::on(area);
        builder
            .margin(14)
            .margin_right(24)
            .x_label_area_size(48)
            .y_label_area_size(78);
        if let Some(c) = self.caption {
            builder.caption(c, font(24.0));
        }
        let mut chart = builder.build_cartesian_2d(xa..xb, ya..yb)?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .label_style(font(15.0))
            .axis_desc_style(font(17.0))
            .draw()?;
        if self.zero_line {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(xa, 0.0), (xb, 0.0)],
                BLACK.mix(0.6).stroke_width(1),
            )))?;
        }
        for (i, s) in self.series.iter().enumerate() {
            draw_one(&mut chart, s, palette(i))?;
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .position(legend_corner(&self.series, (xa, xb, ya, yb)))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .label_font(font(15.0))
                .margin(10)
                .draw()?;
        }
        Ok(())
    }
}

struct Lines<'a> {
    panel: Panel<'a>,
}

impl Paint for Lines<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 640)
    }
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        self.panel.paint(root)
    }
}

fn check_all(base: &Path, series: &[&LineSeries]) -> Result<(), OutputError> {
    for s in series {
        s.check().map_err(|m| OutputError::input(base, m))?;
    }
    if union(series).is_none() {
        return Err(OutputError::input(base, "no points to plot"));
    }
    Ok(())
}

/// Plots labelled series (lines, points, points with error bars) with a legend, to
/// `base.svg` and `base.png`. Used for A(t)/A(t_ab) against data, energies, phase
/// diagrams.
pub fn plot_lines(
    path_without_ext: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[LineSeries],
) -> Result<(), OutputError> {
    let base = path_without_ext.as_ref();
    let series: Vec<&LineSeries> = series.iter().collect();
    check_all(base, &series)?;
    let panel = Panel {
        caption: Some(title),
        x_label,
        y_label,
        series,
        x_range: None,
        zero_line: false,
    };
    render(base, &Lines { panel })
}

/// [`plot_with_residual_labelled`] with generic axis labels.
pub fn plot_with_residual(
    path_without_ext: impl AsRef<Path>,
    title: &str,
    data: (&[f64], &[f64], &[f64]),
    fit: Vec<(f64, f64)>,
    residual: Vec<(f64, f64)>,
) -> Result<(), OutputError> {
    plot_with_residual_labelled(path_without_ext, title, "t", "value", data, fit, residual)
}

struct Residual<'a> {
    top: Panel<'a>,
    bottom: Panel<'a>,
}

impl Paint for Residual<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 820)
    }
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h * 66 / 100);
        self.top.paint(&top)?;
        self.bottom.paint(&bottom)
    }
}

/// Two panels on a shared time axis: data `(t, y, err)` with the fit on top (an empty
/// `err` draws plain points) and the residual below, around a zero line. The residual
/// gets the data error bars when it has one point per datum.
pub fn plot_with_residual_labelled(
    path_without_ext: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    y_label: &str,
    data: (&[f64], &[f64], &[f64]),
    fit: Vec<(f64, f64)>,
    residual: Vec<(f64, f64)>,
) -> Result<(), OutputError> {
    let base = path_without_ext.as_ref();
    let (t, y, err) = data;
    if t.len() != y.len() {
        return Err(OutputError::input(
            base,
            format!("{} times but {} values", t.len(), y.len()),
        ));
    }
    let points: Vec<(f64, f64)> = t.iter().copied().zip(y.iter().copied()).collect();
    let with_err = |p: Vec<(f64, f64)>, label: &str| {
        let style = if err.is_empty() {
            SeriesStyle::Points
        } else {
            SeriesStyle::PointsWithErrorBars(err.to_vec())
        };
        LineSeries::new(label, p, style)
    };
    let data_s = with_err(points, "data");
    let fit_s = LineSeries::new("fit", fit, SeriesStyle::Line);
    let res_s = if residual.len() == t.len() {
        with_err(residual, "data − fit")
    } else {
        LineSeries::new("data − fit", residual, SeriesStyle::Points)
    };
    check_all(base, &[&data_s, &fit_s])?;
    res_s.check().map_err(|m| OutputError::input(base, m))?;
    let ext = union(&[&data_s, &fit_s, &res_s]).expect("checked above");
    let x_range = Some(padded(ext.0, ext.1, 0.03));
    let picture = Residual {
        top: Panel {
            caption: Some(title),
            x_label,
            y_label,
            series: vec![&data_s, &fit_s],
            x_range,
            zero_line: false,
        },
        bottom: Panel {
            caption: None,
            x_label,
            y_label: "residual",
            series: vec![&res_s],
            x_range,
            zero_line: true,
        },
    };
    render(base, &picture)
}
