//! Parameter maps: a value per grid point drawn as a cell-centred coloured rectangle.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{
    colour_bar, font, font_at, render, sequential_colour, side_legend, tick_label, Chart,
    DrawError, DrawResult, Glyph, Paint,
};
use crate::output::OutputError;

const SIDE_W: u32 = 200;

/// What a map shows at one grid point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MapCell {
    Value(f64),
    /// The run completed, and the quantity has no value (the wound did not close): white.
    NotClosed,
    /// The run ended in a numerical stop: dark grey, so that it never reads as an outcome.
    Stopped,
    /// No run took place (an invalid configuration, or an interrupted sweep): light grey.
    Missing,
}

impl MapCell {
    fn value(self) -> Option<f64> {
        match self {
            MapCell::Value(v) => Some(v),
            _ => None,
        }
    }

    fn fill(self, colour: impl Fn(f64) -> RGBColor) -> RGBColor {
        match self {
            MapCell::Value(v) => colour(v),
            MapCell::NotClosed => WHITE,
            MapCell::Stopped => STOPPED,
            MapCell::Missing => MISSING,
        }
    }
}

const STOPPED: RGBColor = RGBColor(70, 70, 70);
const MISSING: RGBColor = RGBColor(215, 215, 215);

struct Contour<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    xs: &'a [f64],
    ys: &'a [f64],
    values: &'a [Vec<MapCell>],
    colour_label: &'a str,
    lo: f64,
    hi: f64,
}

/// Tick text at grid index `v`: the grid value where `v` is an index, nothing between.
fn grid_label(grid: &[f64], v: f64) -> String {
    let k = v.round();
    if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < grid.len() {
        tick_label(&grid[k as usize])
    } else {
        String::new()
    }
}

fn increasing(c: &[f64]) -> bool {
    !c.is_empty() && c.iter().all(|v| v.is_finite()) && c.windows(2).all(|w| w[0] < w[1])
}

/// A filled map of `values[i][j]` = value at `(xs[i], ys[j])`, each drawn as an
/// equal-sized rectangle centred on its grid point (grid-index axes labelled with the
/// grid values, so uneven or log-spaced sweeps keep readable cells). A run that did not
/// close, one that stopped and one that did not take place each have their own colour,
/// explained in the legend. Writes `base.svg` and `base.png`.
#[allow(clippy::too_many_arguments)]
pub fn contour_map(
    path_without_ext: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<MapCell>],
    colour_label: &str,
) -> Result<(), OutputError> {
    let base = path_without_ext.as_ref();
    if !increasing(xs) || !increasing(ys) {
        return Err(OutputError::input(
            base,
            "xs and ys must be non-empty, finite and strictly increasing",
        ));
    }
    if values.len() != xs.len() || values.iter().any(|col| col.len() != ys.len()) {
        return Err(OutputError::input(
            base,
            format!(
                "values must be {} columns (one per x) of {} entries (one per y)",
                xs.len(),
                ys.len()
            ),
        ));
    }
    let present = values.iter().flatten().filter_map(|c| c.value());
    if present.clone().any(|v| !v.is_finite()) {
        return Err(OutputError::input(
            base,
            "a value is not finite; use a MapCell kind for a run without one",
        ));
    }
    let lo = present.clone().fold(f64::INFINITY, f64::min);
    let hi = present.fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = match (lo.is_finite(), hi > lo) {
        (false, _) => (0.0, 1.0),
        (true, false) => (lo - 0.5, hi + 0.5),
        (true, true) => (lo, hi),
    };
    render(
        base,
        &Contour {
            title,
            x_label,
            y_label,
            xs,
            ys,
            values,
            colour_label,
            lo,
            hi,
        },
    )
}

/// Three significant digits, which is what a map cell has room for.
fn cell_text(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        let digits = if a == 0.0 {
            0
        } else {
            (2 - a.log10().floor() as i32).max(0) as usize
        };
        format!("{v:.digits$}")
    }
}

impl Paint for Contour<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 760)
    }

    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let root = root.margin(10, 0, 0, 0).titled(self.title, font(24.0))?;
        let (w, h) = root.dim_in_pixel();
        let (main, side) = root.split_horizontally(w - SIDE_W);
        let mut chart = self.grid_chart(&main)?;
        self.draw_cells(&mut chart)?;
        self.label_cells(&mut chart)?;
        let (bar, legend) = side.split_vertically(h * 62 / 100);
        self.paint_key(&bar, &legend)
    }
}

impl Contour<'_> {
    /// The map's axes in grid-index space, one equal cell per grid point, so ticks sit
    /// on the sampled values and log-spaced sweeps are not squashed.
    fn grid_chart<'a, DB: DrawingBackend>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
    ) -> Result<Chart<'a, DB>, DrawError<DB>> {
        let (nx, ny) = (self.xs.len(), self.ys.len());
        let mut chart = ChartBuilder::on(area)
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)?;
        let x_fmt = |v: &f64| grid_label(self.xs, *v);
        let y_fmt = |v: &f64| grid_label(self.ys, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_labels(nx.min(12))
            .y_labels(ny.min(12))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(font(15.0))
            .axis_desc_style(font(17.0))
            .draw()?;
        Ok(chart)
    }

    /// Every grid point `(i, j)` with what the map shows there.
    fn cells(&self) -> impl Iterator<Item = (usize, usize, MapCell)> + '_ {
        self.values
            .iter()
            .enumerate()
            .flat_map(|(i, col)| col.iter().enumerate().map(move |(j, v)| (i, j, *v)))
    }

    /// Where `v` lies on the colour scale, 0 at the lowest value and 1 at the highest.
    fn scale_fraction(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }

    fn colour(&self, v: f64) -> RGBColor {
        sequential_colour(self.scale_fraction(v))
    }

    /// The cells filled, then framed: thin white lines separate equal neighbours, and
    /// cells without a value get a grey frame so that white reads as "did not close",
    /// not as a colour.
    fn draw_cells<'a, DB: DrawingBackend + 'a>(&self, chart: &mut Chart<'a, DB>) -> DrawResult<DB> {
        chart.draw_series(self.cells().map(|(i, j, c)| {
            Rectangle::new(cell_rect(i, j), c.fill(|v| self.colour(v)).filled())
        }))?;
        chart.draw_series(self.cells().map(|(i, j, c)| {
            let style = if c.value().is_some() {
                WHITE.stroke_width(1)
            } else {
                RGBColor(170, 170, 170).stroke_width(1)
            };
            Rectangle::new(cell_rect(i, j), style)
        }))?;
        Ok(())
    }

    /// Each value written in its cell, where the cells are large enough for the text.
    fn label_cells<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
    ) -> DrawResult<DB> {
        let (nx, ny) = (self.xs.len(), self.ys.len());
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        if pw as usize / nx < 44 || ph as usize / ny < 22 {
            return Ok(());
        }
        for (i, j, c) in self.cells() {
            let Some(v) = c.value() else { continue };
            let centre = (i as f64, j as f64);
            // The colour map is dark below about 0.6, light above.
            let ink = if self.scale_fraction(v) < 0.6 {
                WHITE
            } else {
                BLACK
            };
            let style = font_at(13.0, HPos::Center, VPos::Center).color(&ink);
            chart.draw_series(std::iter::once(Text::new(cell_text(v), centre, style)))?;
        }
        Ok(())
    }

    /// The colour bar, and a legend of the kinds of cell without a value that the map
    /// holds.
    fn paint_key<DB: DrawingBackend>(
        &self,
        bar: &DrawingArea<DB, Shift>,
        legend: &DrawingArea<DB, Shift>,
    ) -> DrawResult<DB> {
        colour_bar(
            bar,
            self.colour_label,
            self.lo,
            self.hi,
            &|v| self.colour(v),
            &tick_label,
        )?;
        let kinds = [
            (MapCell::NotClosed, "did not close"),
            (MapCell::Stopped, "numerical stop"),
            (MapCell::Missing, "not run"),
        ];
        let shown: Vec<(Glyph, &str)> = kinds
            .iter()
            .filter(|(k, _)| self.values.iter().flatten().any(|c| c == k))
            .map(|&(k, name)| (Glyph::Swatch(k.fill(|v| self.colour(v))), name))
            .collect();
        side_legend(legend, (8, 24), &shown)?;
        Ok(())
    }
}

/// The rectangle of grid point `(i, j)` in grid-index space.
fn cell_rect(i: usize, j: usize) -> [(f64, f64); 2] {
    let (x, y) = (i as f64, j as f64);
    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_name_grid_values_only() {
        let g = [0.2, 0.45, 0.7];
        assert_eq!(grid_label(&g, 1.0), "0.45");
        assert_eq!(grid_label(&g, 0.5), "");
        assert_eq!(grid_label(&g, 3.0), "");
        assert_eq!(grid_label(&g, -1.0), "");
    }

    #[test]
    fn cell_text_is_short() {
        assert_eq!(cell_text(12.345), "12.3");
        assert_eq!(cell_text(0.5), "0.500");
        assert_eq!(cell_text(123456.0), "1.23e5");
    }
}
