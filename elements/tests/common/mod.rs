//! Helpers shared by the element tests (each test file uses its own part of them).
#![allow(dead_code)]

use epimech_elements::Vector2;

/// Worst relative error, entries judged against max(own size, 1e-3 · largest entry).
pub fn worst(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs())) * 1e-3;
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(scale).max(1e-300))
        .fold(0.0, f64::max)
}

/// A jittered regular polygon with `n` corners, counter-clockwise.
pub fn polygon(n: usize, jitter: &[f64]) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            Vector2::new(t.cos() + jitter[2 * k], t.sin() + jitter[2 * k + 1])
        })
        .collect()
}
