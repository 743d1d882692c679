//! Draws the initial tissue of a hexagonal disc, optionally ablated, to SVG and PNG.
//!
//! `cargo run --release --example draw_tissue -- RINGS WOUND_RADIUS OUT`, e.g.
//! `-- 6 1.5 /tmp/tissue` writes /tmp/tissue.svg and /tmp/tissue.png. A radius of 0
//! draws the tissue unwounded. The bars are drawn at the instant of ablation, so the
//! wound edge shows the tension the new edge bars start with.

use epimech::config::Config;
use epimech::elements::Vector2;
use epimech::output::draw_tissue;
use epimech::protocol::build_tissue;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rings: usize = args.first().map_or(Ok(6), |s| s.parse())?;
    let radius: f64 = args.get(1).map_or(Ok(1.5), |s| s.parse())?;
    let out = args.get(2).map_or("tissue", String::as_str);
    let mut c = Config::default();
    c.tissue.rings = rings;
    let mut tissue = build_tissue(&c)?;
    let title = if radius > 0.0 {
        let n = tissue.ablate(Vector2::new(0.0, 0.0), radius)?;
        format!("{rings} rings, {n} cells ablated (radius {radius})")
    } else {
        format!("{rings} rings")
    };
    draw_tissue(&tissue.snapshot(0.0, ""), out, &title)?;
    println!(
        "{} cells; wrote {out}.svg and {out}.png",
        tissue.centres.len()
    );
    Ok(())
}
