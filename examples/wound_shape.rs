//! Reads the wound area three ways at chosen times, to tell a discretisation error of the
//! mechanics from one of the measurement (docs/MODEL.md §2d, session 10).
//!
//! `cargo run --release --example wound_shape -- "T1,T2,…" [key=value]...` prints, at each
//! listed time after ablation, A/A(t_ab) from the wound polygon (what the run reports under
//! `material.free_side = "chords"`; under the default `"curves"` it counts the arcs too),
//! from its primary vertices alone, and with each free side read as the circular arc
//! through its end points and its middle vertex, and the shortest free side.
//! If two runs differ in the primaries' polygon as much as in the full one, the
//! difference is in the positions, not in how the arcs are measured.

use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::StepRecord;
use epimech::protocol::{self, Observer};
use nalgebra::Vector2;
use std::sync::atomic::AtomicBool;

struct WoundShape {
    times: Vec<f64>,
    area_at_ablation: Option<f64>,
}

fn signed_area(p: &[Vector2<f64>]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].perp(&p[(i + 1) % n])).sum::<f64>() * 0.5
}

/// Area between the chord a–b and the circle through a, m, b, signed as the triangle
/// (a, m, b) is, so that it adds to a polygon's area as the triangle would.
fn circular_segment(a: Vector2<f64>, m: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let triangle = signed_area(&[a, m, b]);
    if triangle.abs() < 1e-14 {
        return 0.0;
    }
    let chord = (b - a).norm();
    let radius = (m - a).norm() * (m - b).norm() * chord / (4.0 * triangle.abs());
    let half_angle = (chord / (2.0 * radius)).min(1.0).asin();
    let segment = radius * radius * (2.0 * half_angle - (2.0 * half_angle).sin()) / 2.0;
    segment * triangle.signum()
}

impl Observer for WoundShape {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        if r.phase == "precondition" {
            return Ok(());
        }
        let a_ab = *self.area_at_ablation.get_or_insert(t.wound_area());
        if !self.times.iter().any(|&x| (x - r.time_s).abs() < 1e-6) {
            return Ok(());
        }
        let Some(l) = t.wound_loop() else {
            return Ok(());
        };
        let at = |id| t.system.x[t.system.node_of[&id]];
        let polygon: Vec<_> = l.polygon().iter().map(|&i| at(i)).collect();
        let primaries: Vec<_> = l.primaries.iter().map(|&i| at(i)).collect();
        let mut arcs_minus_polygon = 0.0;
        let mut shortest_side = f64::MAX;
        for k in 0..l.len() {
            let s: Vec<_> = l.side(k).iter().map(|&i| at(i)).collect();
            let n = s.len();
            arcs_minus_polygon += circular_segment(s[0], s[n / 2], s[n - 1]) - signed_area(&s);
            let length: f64 = s.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            shortest_side = shortest_side.min(length);
        }
        let a_polygon = signed_area(&polygon);
        println!(
            "t = {:6.0} s  polygon {:.5}  primaries {:.5}  arcs {:.5}  shortest free side {:.4}",
            r.time_s,
            a_polygon.abs() / a_ab,
            signed_area(&primaries).abs() / a_ab,
            (a_polygon + arcs_minus_polygon).abs() / a_ab,
            shortest_side
        );
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(times) = args.first() else {
        return Err("usage: wound_shape \"T1,T2,…\" [key=value]...".into());
    };
    let times = times
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<Vec<_>, _>>()?;
    let mut c = Config::default();
    c.output.data_file = None;
    for kv in &args[1..] {
        c = c.with_assignment(kv)?;
    }
    let mut observer = WoundShape {
        times,
        area_at_ablation: None,
    };
    let s = protocol::run(&c, &mut observer, &AtomicBool::new(false))?;
    println!("{}", s.stop_reason);
    Ok(())
}
