//! The one palette of closure.gif: every colour a frame is drawn with is known in advance
//! (the tension and area colour maps, the wound's shade, black text anti-aliased on
//! white), so the frames are indexed into a fixed palette of samples of those maps instead
//! of being quantised one by one (NeuQuant was most of the movie's cost). It also keeps a
//! colour the same index in every frame.

use super::picture::{area_colour, tension_colour};
use plotters::style::RGBColor;
use std::collections::HashMap;

/// The shade of the wound in a frame.
pub(crate) const WOUND: RGBColor = RGBColor(214, 226, 238);

/// Samples of each colour map in the palette: tension (tension ≥ 0 and compression), area
/// ratio, and the greys of text edges.
const TENSION_SAMPLES: usize = 112;
const COMPRESSION_SAMPLES: usize = 40;
const AREA_SAMPLES: usize = 64;
const GREYS: usize = 32;

/// The palette and the index of a colour in it (the nearest entry).
pub(crate) struct MoviePalette {
    colours: Vec<[u8; 3]>,
}

impl MoviePalette {
    pub(crate) fn new() -> Self {
        let rgb = |c: RGBColor| [c.0, c.1, c.2];
        let at = |k: usize, n: usize| k as f64 / (n - 1) as f64;
        let mut colours = vec![[255, 255, 255], [0, 0, 0], rgb(WOUND)];
        colours
            .extend((0..TENSION_SAMPLES).map(|k| rgb(tension_colour(at(k, TENSION_SAMPLES), 1.0))));
        colours.extend(
            (1..COMPRESSION_SAMPLES).map(|k| rgb(tension_colour(-at(k, COMPRESSION_SAMPLES), 1.0))),
        );
        // Area ratios 1/2 to 2 on a log scale, as `area_colour` maps them.
        colours.extend(
            (0..AREA_SAMPLES)
                .map(|k| rgb(area_colour((2f64).powf(2.0 * at(k, AREA_SAMPLES) - 1.0)))),
        );
        colours.extend((1..GREYS - 1).map(|k| {
            let g = (255.0 * at(k, GREYS)).round() as u8;
            [g, g, g]
        }));
        colours.dedup();
        debug_assert!(colours.len() <= 256);
        Self { colours }
    }

    /// The palette as the GIF encoder takes it: r, g, b per entry.
    pub(crate) fn bytes(&self) -> Vec<u8> {
        self.colours.iter().flatten().copied().collect()
    }

    /// The entry nearest to `c` (squared distance in RGB; the first of equals).
    pub(crate) fn index(&self, c: [u8; 3]) -> u8 {
        let d = |p: &[u8; 3]| -> i32 {
            (0..3)
                .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
                .sum()
        };
        let (best, _) = self
            .colours
            .iter()
            .enumerate()
            .min_by_key(|&(_, p)| d(p))
            .expect("the palette is not empty");
        best as u8
    }

    /// The palette indices of an RGB frame. Frames are flat colours, so runs of one
    /// colour are looked up once, and a frame's few distinct colours (a few hundred:
    /// the maps' samples and the anti-aliased edges between them) once each: the
    /// nearest-entry search over the whole palette was most of the movie's cost.
    pub(crate) fn indices(&self, rgb: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(rgb.len() / 3);
        let mut seen: HashMap<[u8; 3], u8> = HashMap::new();
        let mut last: Option<([u8; 3], u8)> = None;
        for px in rgb.chunks_exact(3) {
            let c = [px[0], px[1], px[2]];
            let i = match last {
                Some((lc, li)) if lc == c => li,
                _ => {
                    let i = *seen.entry(c).or_insert_with(|| self.index(c));
                    last = Some((c, i));
                    i
                }
            };
            out.push(i);
        }
        out
    }

    /// The colour of entry `i`.
    #[cfg(test)]
    fn colour(&self, i: u8) -> [u8; 3] {
        self.colours[usize::from(i)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn worst(p: &MoviePalette, cs: impl Iterator<Item = RGBColor>) -> i32 {
        cs.map(|c| {
            let want = [c.0, c.1, c.2];
            let got = p.colour(p.index(want));
            (0..3)
                .map(|k| (i32::from(got[k]) - i32::from(want[k])).abs())
                .max()
                .unwrap_or(0)
        })
        .max()
        .unwrap_or(0)
    }

    /// The palette fits a GIF, holds its own entries exactly, and every colour the maps
    /// give (tension and compression up to past saturation, area ratios 1/4 to 4) is
    /// within 8 levels of an entry in each channel; greys from text edges within 5.
    #[test]
    fn the_palette_holds_every_colour_a_frame_is_drawn_with() {
        let p = MoviePalette::new();
        assert!(p.colours.len() <= 256, "{} entries", p.colours.len());
        for (i, &c) in p.colours.iter().enumerate() {
            assert_eq!(p.colour(p.index(c)), c, "entry {i}");
        }
        let ts = (0..=2000).map(|k| tension_colour(-1.2 + 2.4 * k as f64 / 2000.0, 1.0));
        assert!(worst(&p, ts) <= 8);
        let areas = (0..=1000).map(|k| area_colour(4f64.powf(2.0 * k as f64 / 1000.0 - 1.0)));
        assert!(worst(&p, areas) <= 8);
        let greys = (0..=255u8).map(|g| RGBColor(g, g, g));
        assert!(worst(&p, greys) <= 5);
        assert_eq!(
            p.colour(p.index([WOUND.0, WOUND.1, WOUND.2])),
            [214, 226, 238]
        );
        let frame = [255, 255, 255, 255, 255, 255, 0, 0, 0, 214, 226, 238];
        let idx = p.indices(&frame);
        let back: Vec<u8> = idx.iter().flat_map(|&i| p.colour(i)).collect();
        assert_eq!(back, frame);
    }
}
