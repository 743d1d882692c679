//! The tissue picture: cells, bars coloured by tension, centres and the wound.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::{
    area_colour, colour_bar, font, font_at, render, side_legend, tension_colour, tick_label, Chart,
    DrawError, DrawResult, Glyph, Paint,
};
use crate::output::snapshot::{BarKind, Snapshot};
use crate::output::OutputError;

const SIDE_W: u32 = 230;
const WIDTH: u32 = 1100;
const HEIGHT: u32 = 860;

struct Tissue<'a> {
    s: &'a Snapshot,
    title: String,
    /// Tension magnitude that saturates the colour scale.
    t_max: f64,
    /// Whether any coloured bar is in compression, so the scale shows negatives.
    has_compression: bool,
}

/// The tension colour scale of a picture. Pictures of one run share one, so that their
/// colours can be compared (see [`TensionScale::of`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TensionScale {
    /// Tension magnitude that saturates the scale.
    pub max: f64,
    /// Whether the scale shows compression (blue) below zero.
    pub compression: bool,
}

impl TensionScale {
    /// The scale that covers the coloured (vertex and wound-edge) bars of every snapshot.
    pub fn of<'a>(snapshots: impl IntoIterator<Item = &'a Snapshot>) -> TensionScale {
        let mut max = 0.0f64;
        let mut compression = false;
        for s in snapshots {
            for b in s
                .bars
                .iter()
                .filter(|b| b.kind != BarKind::Nodal && b.tension.is_finite())
            {
                max = max.max(b.tension.abs());
                compression |= b.tension < 0.0;
            }
        }
        TensionScale {
            max: if max > 0.0 { max } else { 1.0 },
            compression,
        }
    }
}

/// Draws `snapshot` to `base.svg` and `base.png`: cells lightly filled by A/A0, vertex
/// and wound-edge bars coloured by tension (wound edge thicker), nodal bars faint, cell
/// centres as dots, wound outlined; equal aspect ratio; `title` plus the time. The tension
/// scale is the snapshot's own; [`draw_tissue_scaled`] takes a shared one.
pub fn draw_tissue(
    snapshot: &Snapshot,
    path_without_ext: impl AsRef<Path>,
    title: &str,
) -> Result<(), OutputError> {
    draw_tissue_scaled(
        snapshot,
        path_without_ext,
        title,
        TensionScale::of([snapshot]),
    )
}

/// [`draw_tissue`] with a given tension scale; `title` should not state the time, which
/// is added from the snapshot.
pub fn draw_tissue_scaled(
    snapshot: &Snapshot,
    path_without_ext: impl AsRef<Path>,
    title: &str,
    scale: TensionScale,
) -> Result<(), OutputError> {
    let base = path_without_ext.as_ref();
    snapshot.check().map_err(|m| OutputError::input(base, m))?;
    if snapshot.bounds().is_none() {
        return Err(OutputError::input(base, "snapshot has nothing to draw"));
    }
    if !(scale.max.is_finite() && scale.max > 0.0) {
        return Err(OutputError::input(
            base,
            format!("tension scale {} is not finite and positive", scale.max),
        ));
    }
    let (t_max, has_compression) = (scale.max, scale.compression);
    let time = format_time(snapshot.time_s);
    let title = match (title.is_empty(), snapshot.phase.is_empty()) {
        (true, true) => time,
        (true, false) => format!("{time} ({})", snapshot.phase),
        (false, true) => format!("{title}, {time}"),
        (false, false) => format!("{title}, {time} ({})", snapshot.phase),
    };
    render(
        base,
        &Tissue {
            s: snapshot,
            title,
            t_max,
            has_compression,
        },
    )
}

/// Seconds up to two minutes, minutes after: wound experiments are read in minutes,
/// the recoil in seconds.
fn format_time(t: f64) -> String {
    if t.abs() < 120.0 {
        format!("t = {t:.1} s")
    } else {
        format!("t = {:.2} min", t / 60.0)
    }
}

impl Paint for Tissue<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let root = root.margin(10, 0, 0, 0).titled(&self.title, font(24.0))?;
        let (w, _) = root.dim_in_pixel();
        let (main, side) = root.split_horizontally(w - SIDE_W);
        self.paint_tissue(&main)?;
        self.paint_side(&side)
    }
}

impl Tissue<'_> {
    fn paint_tissue<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let mut chart = self.equal_aspect_chart(area)?;
        self.draw_wound_and_cells(&mut chart)?;
        self.draw_nodal_mesh(&mut chart)?;
        self.draw_tension_bars(&mut chart)?;
        self.draw_centres_and_wound_outline(&mut chart)
    }

    /// Axes around the snapshot on which one unit is the same number of pixels in x
    /// and y: the data range is widened along the short side.
    fn equal_aspect_chart<'a, DB: DrawingBackend>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
    ) -> Result<Chart<'a, DB>, DrawError<DB>> {
        let (lo, hi) = self.s.bounds().expect("checked in draw_tissue");
        let (margin, x_lab, y_lab) = (12, 40, 60);
        let (w, h) = area.dim_in_pixel();
        let pw = (w as f64 - 2.0 * margin as f64 - y_lab as f64).max(10.0);
        let ph = (h as f64 - 2.0 * margin as f64 - x_lab as f64).max(10.0);
        let (cx, cy) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
        let dx = (hi[0] - lo[0]).max(1e-12) * 1.06;
        let dy = (hi[1] - lo[1]).max(1e-12) * 1.06;
        let scale = (dx / pw).max(dy / ph);
        let (hx, hy) = (0.5 * pw * scale, 0.5 * ph * scale);
        let mut chart = ChartBuilder::on(area)
            .margin(margin)
            .x_label_area_size(x_lab)
            .y_label_area_size(y_lab)
            .build_cartesian_2d(cx - hx..cx + hx, cy - hy..cy + hy)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .label_style(font(14.0))
            .draw()?;
        Ok(chart)
    }

    /// The wound filled, under the cells filled by A/A0.
    fn draw_wound_and_cells<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
    ) -> DrawResult<DB> {
        let s = self.s;
        if let Some(wound) = s.wound.as_ref().filter(|w| w.len() >= 3) {
            chart.draw_series(std::iter::once(Polygon::new(
                wound.iter().map(xy).collect::<Vec<_>>(),
                RGBColor(214, 226, 238).filled(),
            )))?;
        }
        chart.draw_series(s.cells.iter().zip(&s.cell_area_ratio).map(|(c, &r)| {
            Polygon::new(
                c.iter().map(xy).collect::<Vec<_>>(),
                area_colour(r).filled(),
            )
        }))?;
        Ok(())
    }

    /// The nodal bars, faint; without them, the triangulation, which is then the only
    /// view of the nodal mesh.
    fn draw_nodal_mesh<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
    ) -> DrawResult<DB> {
        let s = self.s;
        let nodal: Vec<_> = s.bars.iter().filter(|b| b.kind == BarKind::Nodal).collect();
        let faint = RGBColor(150, 150, 150).mix(0.7).stroke_width(1);
        if nodal.is_empty() {
            chart.draw_series(s.triangles.iter().map(|t| {
                let mut p: Vec<_> = t.iter().map(|&k| xy(&s.centres[k])).collect();
                p.push(p[0]);
                PathElement::new(p, faint)
            }))?;
        } else {
            chart.draw_series(
                nodal
                    .iter()
                    .map(|b| PathElement::new(vec![xy(&b.a), xy(&b.b)], faint)),
            )?;
        }
        Ok(())
    }

    /// The vertex and wound-edge bars coloured by tension, the wound edge thicker.
    fn draw_tension_bars<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
    ) -> DrawResult<DB> {
        // A grey casing under each coloured bar keeps low-tension (white) bars visible.
        for (kind, width) in [(BarKind::Vertex, 3), (BarKind::WoundEdge, 6)] {
            let bars: Vec<_> = self.s.bars.iter().filter(|b| b.kind == kind).collect();
            let casing = RGBColor(120, 120, 120).stroke_width(width + 2);
            chart.draw_series(
                bars.iter()
                    .map(|b| PathElement::new(vec![xy(&b.a), xy(&b.b)], casing)),
            )?;
            chart.draw_series(bars.iter().map(|b| {
                let c = tension_colour(b.tension, self.t_max);
                PathElement::new(vec![xy(&b.a), xy(&b.b)], c.stroke_width(width))
            }))?;
        }
        Ok(())
    }

    /// The cell centres as dots, on top, and the wound's outline.
    fn draw_centres_and_wound_outline<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
    ) -> DrawResult<DB> {
        let s = self.s;
        chart.draw_series(
            s.centres
                .iter()
                .map(|p| Circle::new(xy(p), 2, RGBColor(40, 40, 40).filled())),
        )?;
        if let Some(wound) = s.wound.as_ref().filter(|w| w.len() >= 2) {
            let mut p: Vec<_> = wound.iter().map(xy).collect();
            p.push(p[0]);
            chart.draw_series(std::iter::once(PathElement::new(p, BLACK.stroke_width(1))))?;
        }
        Ok(())
    }

    fn paint_side<DB: DrawingBackend>(&self, side: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (_, h) = side.dim_in_pixel();
        let (tension_area, rest) = side.split_vertically(h * 40 / 100);
        let (area_area, legend_area) = rest.split_vertically(h * 28 / 100);
        let t_max = self.t_max;
        let t_lo = if self.has_compression { -t_max } else { 0.0 };
        colour_bar(
            &tension_area,
            "bar tension",
            t_lo,
            t_max,
            &|t| tension_colour(t, t_max),
            &tick_label,
        )?;
        colour_bar(
            &area_area,
            "cell area A/A0",
            -1.0,
            1.0,
            &area_colour_log2,
            &|l: &f64| tick_label(&l.exp2()),
        )?;
        let entries = [
            (Glyph::Line(RGBColor(230, 50, 40), 3), "vertex bar"),
            (Glyph::Line(RGBColor(230, 50, 40), 6), "wound-edge bar"),
            (Glyph::Line(RGBColor(150, 150, 150), 1), "nodal bar"),
            (Glyph::Dot(RGBColor(40, 40, 40), 3), "cell centre"),
            (Glyph::Swatch(RGBColor(214, 226, 238)), "wound"),
        ];
        let y = side_legend(&legend_area, (10, 20), &entries)?;
        legend_area.draw(&Text::new(
            "colour scale saturates",
            (10, y + 4),
            font_at(12.0, HPos::Left, VPos::Center),
        ))?;
        legend_area.draw(&Text::new(
            format!("at |tension| = {}", tick_label(&t_max)),
            (10, y + 20),
            font_at(12.0, HPos::Left, VPos::Center),
        ))?;
        Ok(())
    }
}

/// A point of the snapshot in chart coordinates.
fn xy(p: &[f64; 2]) -> (f64, f64) {
    (p[0], p[1])
}

fn area_colour_log2(l: f64) -> RGBColor {
    area_colour(l.exp2())
}
