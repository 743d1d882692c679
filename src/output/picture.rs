//! Pictures: tissue snapshots, line plots, data-with-residual plots and parameter maps,
//! each written as both `name.svg` (for papers) and `name.png` (for quick looks).
//!
//! Text is rendered with DejaVu Sans embedded in the binary (`assets/`), registered with
//! plotters' ab_glyph backend as `sans-serif`, so pictures do not depend on the fonts of
//! the machine that draws them.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{ensure_parent, OutputError};

mod contour;
mod lines;
mod tissue;

pub use contour::{contour_map, MapCell};
pub use lines::{
    plot_lines, plot_with_residual, plot_with_residual_labelled, LineSeries, SeriesStyle,
};
pub use tissue::{draw_tissue, draw_tissue_scaled, TensionScale};

const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

/// Registers the embedded font once per process; later calls reuse the outcome.
pub(crate) fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok())
}

pub(crate) fn font(size: f64) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

pub(crate) fn font_at(size: f64, h: HPos, v: VPos) -> TextStyle<'static> {
    font(size).pos(Pos::new(h, v))
}

/// What drawing on backend `DB` can fail with.
pub(crate) type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;

pub(crate) type DrawResult<DB> = Result<(), DrawError<DB>>;

/// A chart with `f64` axes, which every picture draws on.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A picture that can be drawn on any plotters backend, so SVG and PNG come from the
/// same code (closures cannot be generic over the backend type).
pub(crate) trait Paint {
    fn size(&self) -> (u32, u32);
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// `base` plus `.ext`; `Path::with_extension` would eat a dot inside a name such as
/// `tissue_t1.5`.
pub(crate) fn with_suffix(base: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(base.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Draws `picture` to `base.svg` and `base.png`.
pub(crate) fn render(base: &Path, picture: &impl Paint) -> Result<(), OutputError> {
    if !font_ready() {
        return Err(OutputError::Draw {
            path: base.to_path_buf(),
            message: "the embedded font could not be registered".into(),
        });
    }
    ensure_parent(base)?;
    let draw_err = |path: &Path, e: &dyn std::fmt::Display| OutputError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let svg = with_suffix(base, "svg");
    {
        let root = SVGBackend::new(&svg, picture.size()).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&svg, &e))?;
        picture.paint(&root).map_err(|e| draw_err(&svg, &e))?;
        root.present().map_err(|e| draw_err(&svg, &e))?;
    }
    let png = with_suffix(base, "png");
    {
        let root = BitMapBackend::new(&png, picture.size()).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&png, &e))?;
        picture.paint(&root).map_err(|e| draw_err(&png, &e))?;
        root.present().map_err(|e| draw_err(&png, &e))?;
    }
    Ok(())
}

fn lerp_rgb(a: (u8, u8, u8), b: (u8, u8, u8), f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let m = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// Piecewise-linear colour map through evenly spaced anchors, `f` in [0, 1].
fn ramp(anchors: &[(u8, u8, u8)], f: f64) -> RGBColor {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let n = anchors.len() - 1;
    let x = f * n as f64;
    let i = (x.floor() as usize).min(n - 1);
    lerp_rgb(anchors[i], anchors[i + 1], x - i as f64)
}

/// White to red to dark red for tension (as the paper's Fig 6: red level = tension);
/// compression, if any, goes white to blue so it is never mistaken for low tension.
/// `t_max` > 0 is the magnitude that saturates.
pub(crate) fn tension_colour(t: f64, t_max: f64) -> RGBColor {
    const REDS: [(u8, u8, u8); 3] = [(255, 255, 255), (230, 50, 40), (110, 0, 10)];
    const BLUES: [(u8, u8, u8); 3] = [(255, 255, 255), (60, 110, 220), (10, 30, 110)];
    let f = t / t_max;
    if f >= 0.0 {
        ramp(&REDS, f)
    } else {
        ramp(&BLUES, -f)
    }
}

/// Pale, low-contrast colours for cell area ratio A/A0 on a log2 scale from 1/2 to 2,
/// so cell fills stay in the background of the tension colours.
pub(crate) fn area_colour(ratio: f64) -> RGBColor {
    const PALE: [(u8, u8, u8); 3] = [(190, 212, 240), (242, 242, 242), (245, 220, 160)];
    let l = if ratio > 0.0 { ratio.log2() } else { -1.0 };
    ramp(&PALE, 0.5 * (l + 1.0))
}

/// Sequential map (dark blue, teal, green, yellow) for parameter maps: perceptually
/// ordered and readable in grey-scale print.
pub(crate) fn sequential_colour(f: f64) -> RGBColor {
    const SEQ: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    ramp(&SEQ, f)
}

/// Distinct line colours, safe for common colour blindness.
pub(crate) fn palette(i: usize) -> RGBColor {
    const P: [(u8, u8, u8); 8] = [
        (0, 90, 181),
        (220, 50, 32),
        (0, 140, 70),
        (230, 140, 0),
        (120, 60, 160),
        (90, 90, 90),
        (0, 170, 200),
        (190, 80, 140),
    ];
    let c = P[i % P.len()];
    RGBColor(c.0, c.1, c.2)
}

/// `(lo, hi)` widened by `pad` of its span, and made non-degenerate.
pub(crate) fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// Short tick labels: plain decimals for moderate magnitudes, scientific otherwise.
pub(crate) fn tick_label(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

/// A vertical colour bar with ticks, `caption` above it; `colour(v)` for v in lo..hi.
/// `label` maps axis values to tick text (e.g. log2 axis → ratio).
pub(crate) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    lo: f64,
    hi: f64,
    colour: &dyn Fn(f64) -> RGBColor,
    label: &dyn Fn(&f64) -> String,
) -> DrawResult<DB> {
    // Ticks on the left of the bar: plotters' right-hand label area draws its text
    // over the bar edge.
    let (w, _) = area.dim_in_pixel();
    // Wide enough for a label such as "-1.25e-3" at 14 px.
    let (bar_w, label_w) = (26, 84);
    let left = ((w as i32 - label_w - bar_w) / 2).max(0);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(16.0))
        .margin_top(6)
        .margin_bottom(12)
        .margin_left(left)
        .margin_right((w as i32 - left - label_w - bar_w).max(0))
        .y_label_area_size(label_w)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    let n = 120;
    let step = (hi - lo) / n as f64;
    chart.draw_series((0..n).map(|i| {
        let a = lo + step * i as f64;
        Rectangle::new([(0.0, a), (1.0, a + step)], colour(a + 0.5 * step).filled())
    }))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        BLACK.mix(0.6).stroke_width(1),
    )))?;
    // Tick labels drawn by hand, right-aligned to the bar's left edge: plotters' own
    // labels were cut off where its estimate of their width fell short.
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(0)
        .draw()?;
    let (bx, by) = area.get_base_pixel();
    for v in nice_ticks(lo, hi, 5) {
        let (px, py) = chart.backend_coord(&(0.0, v));
        area.draw(&PathElement::new(
            vec![(px - bx - 5, py - by), (px - bx, py - by)],
            BLACK.stroke_width(1),
        ))?;
        area.draw(&Text::new(
            label(&v),
            (px - bx - 8, py - by),
            font_at(14.0, HPos::Right, VPos::Center),
        ))?;
    }
    Ok(())
}

/// About `n` round tick values (steps of 1, 2 or 5 × 10^k) within [lo, hi].
pub(crate) fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Vec::new();
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // A tick at -0 would print as "-0".
    (first..=last).map(|k| k as f64 * step + 0.0).collect()
}

/// A legend entry drawn by hand in a side panel: a sample glyph and its text.
pub(crate) enum Glyph {
    Line(RGBColor, u32),
    Dot(RGBColor, i32),
    Swatch(RGBColor),
}

/// Draws legend entries top-down from pixel `(x, y)` of `area`; returns the next `y`.
pub(crate) fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, mut y): (i32, i32),
    entries: &[(Glyph, &str)],
) -> Result<i32, DrawingAreaErrorKind<DB::ErrorType>> {
    for (glyph, text) in entries {
        match glyph {
            Glyph::Line(c, w) => area.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                c.stroke_width(*w),
            ))?,
            Glyph::Dot(c, r) => area.draw(&Circle::new((x + 14, y), *r, c.filled()))?,
            Glyph::Swatch(c) => {
                area.draw(&Rectangle::new(
                    [(x + 4, y - 8), (x + 24, y + 8)],
                    c.filled(),
                ))?;
                area.draw(&Rectangle::new(
                    [(x + 4, y - 8), (x + 24, y + 8)],
                    BLACK.mix(0.6).stroke_width(1),
                ))?;
            }
        }
        area.draw(&Text::new(
            text.to_string(),
            (x + 36, y),
            font_at(15.0, HPos::Left, VPos::Center),
        ))?;
        y += 24;
    }
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffix_keeps_dots_in_names() {
        assert_eq!(
            with_suffix(Path::new("out/t1.5"), "png"),
            PathBuf::from("out/t1.5.png")
        );
    }

    #[test]
    fn colour_scales_hit_their_ends() {
        assert_eq!(tension_colour(0.0, 1.0), RGBColor(255, 255, 255));
        assert_eq!(tension_colour(2.0, 1.0), RGBColor(110, 0, 10));
        assert_eq!(tension_colour(-1.0, 1.0), RGBColor(10, 30, 110));
        assert_eq!(area_colour(1.0), RGBColor(242, 242, 242));
        assert_eq!(sequential_colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(sequential_colour(f64::NAN), RGBColor(68, 1, 84));
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick_label(&0.30000000000000004), "0.3");
        assert_eq!(tick_label(&120.0), "120");
        assert_eq!(tick_label(&2.5e-6), "2.5e-6");
        assert_eq!(tick_label(&0.0), "0");
    }

    #[test]
    fn padded_is_never_empty() {
        let (a, b) = padded(1.0, 1.0, 0.05);
        assert!(a < 1.0 && b > 1.0);
        let (a, b) = padded(0.0, 10.0, 0.1);
        assert_eq!((a, b), (-1.0, 11.0));
    }
}
