//! Initial cell-centre positions: jittered hexagonal lattices and CSV input.

use super::error::{positive, MeshError};
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

const SQRT3_2: f64 = 0.866_025_403_784_438_6;

fn check_lattice(cell_size: f64, jitter: f64) -> Result<(), MeshError> {
    positive("cell_size", cell_size)?;
    // Below 0.5 two neighbours, each moved by less than half a spacing, can never meet,
    // so a jittered lattice never has duplicate points.
    if !(jitter.is_finite() && (0.0..0.5).contains(&jitter)) {
        return Err(MeshError::InvalidParameter {
            name: "jitter",
            value: jitter.to_string(),
            expect: "0 <= jitter < 0.5 (a fraction of cell_size)",
        });
    }
    Ok(())
}

fn check_disc(rings: usize, cell_size: f64, jitter: f64) -> Result<(), MeshError> {
    if rings == 0 {
        return Err(MeshError::InvalidParameter {
            name: "rings",
            value: "0".into(),
            expect: "at least 1 ring around the centre",
        });
    }
    check_lattice(cell_size, jitter)
}

/// Moves each point by a displacement drawn uniformly from the disc of radius `radius`.
fn jitter_points(points: &mut [Vector2<f64>], radius: f64, seed: u64) {
    if radius == 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in points {
        // sqrt of a uniform radius fraction gives a uniform density over the disc area.
        let r = radius * rng.gen::<f64>().sqrt();
        let theta = rng.gen::<f64>() * std::f64::consts::TAU;
        *p += Vector2::new(r * theta.cos(), r * theta.sin());
    }
}

/// Hexagonal lattice points within `rings` hexagonal rings around the origin,
/// `1 + 3·rings·(rings+1)` points with nearest-neighbour spacing `cell_size`.
///
/// Node 0 is the origin; ring k (k = 1..=rings) follows as 6k points counter-clockwise
/// starting on the positive x axis, so a node's ring is known from its index. Each point
/// is then moved by a displacement drawn uniformly from the disc of radius
/// `jitter·cell_size`, from a ChaCha8 generator seeded with `seed` (same seed, same points).
///
/// Errors: `rings == 0`, `cell_size` not finite and positive, `jitter` outside `[0, 0.5)`.
pub fn hex_disc(
    rings: usize,
    cell_size: f64,
    jitter: f64,
    seed: u64,
) -> Result<Vec<Vector2<f64>>, MeshError> {
    check_disc(rings, cell_size, jitter)?;
    let dirs: [Vector2<f64>; 6] = std::array::from_fn(|k| {
        let a = std::f64::consts::FRAC_PI_3 * k as f64;
        Vector2::new(a.cos(), a.sin())
    });
    let mut points = Vec::with_capacity(1 + 3 * rings * (rings + 1));
    points.push(Vector2::zeros());
    for k in 1..=rings {
        // Walk the hexagon of ring k: start at corner k·e0, then k steps along each side,
        // side s running parallel to direction s+2.
        let mut p = dirs[0] * k as f64;
        for side in 0..6 {
            for _ in 0..k {
                points.push(p * cell_size);
                p += dirs[(side + 2) % 6];
            }
        }
    }
    jitter_points(&mut points, jitter * cell_size, seed);
    Ok(points)
}

/// The points of the hexagonal lattice within the circle of the disc's area: as many cells
/// as `rings` hexagonal rings hold (1 + 3·rings·(rings+1)), to within the lattice's
/// roughness, inside the radius [`round_disc_radius`]. Points keep [`hex_disc`]'s order
/// (node 0 the origin, then ring by ring; the rings up to ⌊R⌋ whole), so the same seed
/// jitters the inner cells of a small and a large patch alike. The far field's rim is a circle
/// (docs/MODEL.md §2b): on a round patch it is the patch's own outline, where a hexagon's
/// corners and flats load the wound with a six-fold error (session 18).
///
/// Errors: those of [`hex_disc`].
pub fn round_disc(
    rings: usize,
    cell_size: f64,
    jitter: f64,
    seed: u64,
) -> Result<Vec<Vector2<f64>>, MeshError> {
    check_disc(rings, cell_size, jitter)?;
    let radius = round_disc_radius(rings, cell_size);
    // The circle passes ring `rings` at its flats (R > rings·h·a) and never reaches beyond
    // ring rings + 1 + rings/6 there.
    let outer = rings + 2 + rings / 6;
    let mut points = hex_disc(outer, cell_size, 0.0, seed)?;
    points.retain(|p| p.norm() <= radius * (1.0 + 1e-12));
    jitter_points(&mut points, jitter * cell_size, seed);
    Ok(points)
}

/// The radius of [`round_disc`]: the circle whose area is that of 1 + 3·rings·(rings+1)
/// cells of area (√3/2)·cell_size².
pub fn round_disc_radius(rings: usize, cell_size: f64) -> f64 {
    let r = rings as f64;
    let cells = 1.0 + 3.0 * r * (r + 1.0);
    cell_size * (cells * SQRT3_2 / std::f64::consts::PI).sqrt()
}

/// `nx × ny` hexagonal lattice: `ny` rows of `nx` points, row spacing `cell_size·√3/2`,
/// odd rows shifted right by half a spacing. Node `r·nx + c` is column c of row r. The
/// unjittered lattice is centred on the origin (its centroid is 0), then jittered as in
/// [`hex_disc`].
///
/// Errors: `nx < 2` or `ny < 2`, and the `cell_size`/`jitter` errors of [`hex_disc`].
pub fn hex_rectangle(
    nx: usize,
    ny: usize,
    cell_size: f64,
    jitter: f64,
    seed: u64,
) -> Result<Vec<Vector2<f64>>, MeshError> {
    for (name, n) in [("nx", nx), ("ny", ny)] {
        if n < 2 {
            return Err(MeshError::InvalidParameter {
                name,
                value: n.to_string(),
                expect: "at least 2 points per direction",
            });
        }
    }
    check_lattice(cell_size, jitter)?;
    let mut points = Vec::with_capacity(nx * ny);
    for r in 0..ny {
        let shift = if r % 2 == 1 { 0.5 } else { 0.0 };
        for c in 0..nx {
            points.push(Vector2::new(c as f64 + shift, r as f64 * SQRT3_2) * cell_size);
        }
    }
    let centroid = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    for p in &mut points {
        *p -= centroid;
    }
    jitter_points(&mut points, jitter * cell_size, seed);
    Ok(points)
}

/// Reads cell centres from a CSV file with header `x,y` (one centre per row).
///
/// Errors name the file and the line (the header is line 1): a wrong header, a row that
/// does not have exactly two numeric fields, a non-finite coordinate, a centre that
/// duplicates an earlier one (both lines are named), or no rows at all.
pub fn read_centres_csv(path: impl AsRef<Path>) -> Result<Vec<Vector2<f64>>, MeshError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_centres_csv(file, path)
}

/// [`read_centres_csv`] from any reader; `source` names it in error messages.
pub fn parse_centres_csv(
    reader: impl Read,
    source: impl AsRef<Path>,
) -> Result<Vec<Vector2<f64>>, MeshError> {
    let path: PathBuf = source.as_ref().to_path_buf();
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(reader);
    let header = rdr.headers().map_err(|e| MeshError::CsvRow {
        path: path.clone(),
        line: 1,
        message: e.to_string(),
    })?;
    if header.len() != 2 || &header[0] != "x" || &header[1] != "y" {
        return Err(MeshError::CsvHeader {
            path,
            found: header.iter().collect::<Vec<_>>().join(","),
        });
    }
    let mut points = Vec::new();
    // Keyed by bit pattern: exact duplicates are what break the triangulation.
    let mut seen: HashMap<(u64, u64), u64> = HashMap::new();
    for record in rdr.records() {
        let record = record.map_err(|e| MeshError::CsvRow {
            path: path.clone(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let row_err = |message: String| MeshError::CsvRow {
            path: path.clone(),
            line,
            message,
        };
        if record.len() != 2 {
            return Err(row_err(format!(
                "expected 2 fields (x,y), found {}",
                record.len()
            )));
        }
        let mut xy = [0.0; 2];
        for (k, v) in xy.iter_mut().enumerate() {
            let field = &record[k];
            *v = field
                .parse::<f64>()
                .map_err(|_| row_err(format!("{} = `{field}` is not a number", ["x", "y"][k])))?;
            if !v.is_finite() {
                return Err(row_err(format!(
                    "{} = {field} is not finite",
                    ["x", "y"][k]
                )));
            }
        }
        // +0.0 and -0.0 are the same position.
        let key = ((xy[0] + 0.0).to_bits(), (xy[1] + 0.0).to_bits());
        if let Some(&first_line) = seen.get(&key) {
            return Err(MeshError::CsvDuplicate {
                path,
                line,
                first_line,
                x: xy[0],
                y: xy[1],
            });
        }
        seen.insert(key, line);
        points.push(Vector2::new(xy[0], xy[1]));
    }
    if points.is_empty() {
        return Err(MeshError::CsvEmpty { path });
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_disc_ring_order_and_spacing() {
        let p = hex_disc(2, 1.0, 0.0, 0).unwrap();
        assert_eq!(p.len(), 19);
        for (i, q) in p.iter().enumerate().skip(1) {
            let ring = if i <= 6 { 1.0 } else { 2.0 };
            // Hex distance k lies between k·√3/2 and k from the centre.
            assert!(q.norm() <= ring + 1e-12 && q.norm() >= ring * SQRT3_2 - 1e-12);
        }
        let mut dmin = f64::INFINITY;
        for i in 0..p.len() {
            for j in 0..i {
                dmin = dmin.min((p[i] - p[j]).norm());
            }
        }
        assert!((dmin - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rectangle_is_centred() {
        let p = hex_rectangle(4, 3, 2.0, 0.0, 0).unwrap();
        assert_eq!(p.len(), 12);
        let c = p.iter().sum::<Vector2<f64>>() / 12.0;
        assert!(c.norm() < 1e-12);
        assert!(hex_rectangle(1, 3, 1.0, 0.0, 0).is_err());
    }

    /// The round patch holds about the disc's number of cells inside its circle, keeps
    /// the lattice's six-fold symmetry, starts with the disc's inner rings in the disc's
    /// order, and jitters those alike at every size (one seed, one tissue near the wound).
    #[test]
    fn a_round_patch_is_the_disc_area_circle_of_the_same_lattice() {
        for rings in [2, 5, 10, 20] {
            let p = round_disc(rings, 1.0, 0.0, 0).unwrap();
            let cells = 1 + 3 * rings * (rings + 1);
            let radius = round_disc_radius(rings, 1.0);
            assert!(p.iter().all(|q| q.norm() <= radius + 1e-9));
            let excess = p.len() as f64 / cells as f64 - 1.0;
            assert!(
                excess.abs() < 0.1,
                "{rings} rings: {} against {cells}",
                p.len()
            );
            let turn = nalgebra::Rotation2::new(std::f64::consts::FRAC_PI_3);
            for q in &p {
                let r = turn * q;
                assert!(p.iter().any(|s| (s - r).norm() < 1e-9), "{q} has no image");
            }
            // Ring k lies within k of the centre, so the rings up to ⌊R⌋ are whole.
            let inner = hex_disc(radius.floor() as usize, 1.0, 0.0, 0).unwrap();
            assert!(
                p[..inner.len()] == inner[..],
                "{rings} rings: inner rings differ"
            );
        }
        let small = round_disc(6, 1.0, 0.3, 4).unwrap();
        let large = round_disc(12, 1.0, 0.3, 4).unwrap();
        let inner = 1 + 3 * 5 * 6;
        assert!(
            small[..inner] == large[..inner],
            "jittered inner rings differ"
        );
        assert!(round_disc(0, 1.0, 0.0, 0).is_err());
        assert!(round_disc(3, 1.0, 0.5, 0).is_err());
    }

    #[test]
    fn jitter_is_bounded() {
        let a = hex_disc(3, 1.0, 0.0, 0).unwrap();
        let b = hex_disc(3, 1.0, 0.3, 9).unwrap();
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).norm() <= 0.3 + 1e-12);
        }
    }
}
