//! A synthetic hybrid tissue for tests and benches: cell centres on a jittered triangular
//! lattice (hexagonal packing), triangulated combinatorially, with barycentric vertices,
//! nodal bars, vertex bars between adjacent triangles and an area cell around each
//! interior centre. Built in O(N) plus one sort, so that 10⁵ cells take well under a
//! second.

#![allow(dead_code)]

use epimech::assembly::{ElementSet, Group};
use epimech::elements::{polygon_area, AreaCell, Bar, Interpolation, PointRef, Vector2};
use epimech::materials::{MaxwellBar, MaxwellState};
use rand::Rng;

pub struct Lattice {
    pub x: Vec<Vector2<f64>>,
    /// Counter-clockwise triangles of cell centres.
    pub triangles: Vec<[usize; 3]>,
    /// Unique edges of the triangulation.
    pub edges: Vec<[usize; 2]>,
    /// Pairs of triangles sharing an edge: the ends of a vertex bar.
    pub dual: Vec<[usize; 2]>,
    /// Interior centres with their incident triangles, counter-clockwise.
    pub cells: Vec<(usize, Vec<usize>)>,
    /// Centres without a complete fan of triangles.
    pub boundary: Vec<usize>,
}

impl Lattice {
    /// `nx × ny` centres at unit spacing, each moved by up to `jitter` in x and y.
    pub fn hex(nx: usize, ny: usize, jitter: f64, rng: &mut impl Rng) -> Self {
        let h = 3f64.sqrt() / 2.0;
        let id = |i: usize, j: usize| j * nx + i;
        let mut x = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
                x.push(Vector2::new(
                    i as f64 + shift + jitter * rng.gen_range(-1.0..1.0),
                    j as f64 * h + jitter * rng.gen_range(-1.0..1.0),
                ));
            }
        }
        // Between an even row and the odd row above it the upper row is shifted right,
        // so the diagonals lean the other way than between an odd row and an even one.
        let mut triangles = Vec::with_capacity(2 * nx * ny);
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                if j % 2 == 0 {
                    triangles.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                    triangles.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
                } else {
                    triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                    triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
        let mut half: Vec<(usize, usize, usize)> = triangles
            .iter()
            .enumerate()
            .flat_map(|(t, tri)| {
                (0..3).map(move |k| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    (a.min(b), a.max(b), t)
                })
            })
            .collect();
        half.sort_unstable();
        let mut edges = Vec::new();
        let mut dual = Vec::new();
        let mut k = 0;
        while k < half.len() {
            let (a, b, t) = half[k];
            edges.push([a, b]);
            if k + 1 < half.len() && (half[k + 1].0, half[k + 1].1) == (a, b) {
                dual.push([t, half[k + 1].2]);
                k += 2;
            } else {
                k += 1;
            }
        }
        let mut incident = vec![Vec::with_capacity(6); nx * ny];
        for (t, tri) in triangles.iter().enumerate() {
            for &n in tri {
                incident[n].push(t);
            }
        }
        let centroid = |t: usize| triangles[t].iter().map(|&n| x[n]).sum::<Vector2<f64>>() / 3.0;
        let mut cells = Vec::new();
        let mut boundary = Vec::new();
        for (n, tris) in incident.into_iter().enumerate() {
            if tris.len() == 6 {
                let mut keyed: Vec<(f64, usize)> = tris
                    .iter()
                    .map(|&t| {
                        let d = centroid(t) - x[n];
                        (d.y.atan2(d.x), t)
                    })
                    .collect();
                keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
                cells.push((n, keyed.into_iter().map(|(_, t)| t).collect()));
            } else {
                boundary.push(n);
            }
        }
        Self {
            x,
            triangles,
            edges,
            dual,
            cells,
            boundary,
        }
    }

    pub fn n_nodes(&self) -> usize {
        self.x.len()
    }
}

/// Table-1-like parameters of the tests: nodal network, vertex network, area penalty.
pub const NODAL: MaxwellBar = MaxwellBar {
    stiffness: 0.2,
    rate: 0.001,
    contractility: 0.85,
};
pub const VERTEX: MaxwellBar = MaxwellBar {
    stiffness: 2.0,
    rate: 0.004,
    contractility: 1.0,
};
pub const PENALTY: f64 = 200.0;

pub struct Hybrid {
    pub interp: Interpolation,
    pub nodal: Group<Bar<MaxwellBar>>,
    pub vertex: Group<Bar<MaxwellBar>>,
    pub cells: Group<AreaCell>,
}

impl Hybrid {
    /// Elements whose committed states are those of the lattice positions, with rest
    /// lengths shortened by a random fraction of up to `prestrain` (a network in tension,
    /// as the contractile tissue is) and reference areas off by up to ±`prestrain`/2, so
    /// that no element starts stress-free.
    pub fn new(lat: &Lattice, prestrain: f64, rng: &mut impl Rng) -> Self {
        let interp = Interpolation::barycentric(lat.n_nodes(), &lat.triangles).unwrap();
        let y = interp.apply(&lat.x);
        let mut shorten = || 1.0 - prestrain * rng.gen_range(0.0..1.0);
        let bar = |law: MaxwellBar, l: f64, f: f64| {
            Bar::new(law, MaxwellState { rest_length: l * f }).unwrap()
        };
        let mut nodal = Group::new();
        for &[a, b] in &lat.edges {
            let l = (lat.x[b] - lat.x[a]).norm();
            nodal.push(
                bar(NODAL, l, shorten()),
                interp
                    .stencil(&[PointRef::Node(a), PointRef::Node(b)])
                    .unwrap(),
            );
        }
        let mut vertex = Group::new();
        for &[s, t] in &lat.dual {
            let l = (y[t] - y[s]).norm();
            vertex.push(
                bar(VERTEX, l, shorten()),
                interp
                    .stencil(&[PointRef::Vertex(s), PointRef::Vertex(t)])
                    .unwrap(),
            );
        }
        let mut cells = Group::new();
        for (_, tris) in &lat.cells {
            let corners: Vec<_> = tris.iter().map(|&t| y[t]).collect();
            let refs: Vec<_> = tris.iter().map(|&t| PointRef::Vertex(t)).collect();
            let a0 = polygon_area(&corners) * (1.0 + prestrain * rng.gen_range(-0.5..0.5));
            cells.push(
                AreaCell::new(PENALTY, a0, tris.len()).unwrap(),
                interp.stencil(&refs).unwrap(),
            );
        }
        Self {
            interp,
            nodal,
            vertex,
            cells,
        }
    }

    pub fn sets(&self) -> [&dyn ElementSet; 3] {
        [&self.nodal, &self.vertex, &self.cells]
    }

    pub fn n_elements(&self) -> usize {
        self.nodal.elements.len() + self.vertex.elements.len() + self.cells.elements.len()
    }
}

/// Positions after a simple shear of `shear` and a random displacement of up to `noise`.
pub fn deform(x: &[Vector2<f64>], shear: f64, noise: f64, rng: &mut impl Rng) -> Vec<Vector2<f64>> {
    x.iter()
        .map(|p| {
            Vector2::new(
                p.x + shear * p.y + noise * rng.gen_range(-1.0..1.0),
                p.y + noise * rng.gen_range(-1.0..1.0),
            )
        })
        .collect()
}
