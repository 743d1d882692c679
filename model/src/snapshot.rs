//! The state of the tissue at one instant, as plain geometry the simulation fills in.

/// Which kind of bar a [`BarSample`] is, as in the hybrid model: nodal bars join cell
/// centres, vertex bars are cell boundaries, wound-edge bars line the wound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum BarKind {
    Nodal,
    Vertex,
    WoundEdge,
}

impl BarKind {
    /// Stable integer code, used in the VTK `kind` array.
    pub fn code(self) -> i32 {
        match self {
            BarKind::Nodal => 0,
            BarKind::Vertex => 1,
            BarKind::WoundEdge => 2,
        }
    }
}

/// One bar: its end points, kind, axial force and strain.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BarSample {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub kind: BarKind,
    pub tension: f64,
    pub strain: f64,
}

/// Everything a picture or a VTK file shows of one instant.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    pub time_s: f64,
    pub phase: String,
    /// Cell centres (the nodes of the nodal mesh).
    pub centres: Vec<[f64; 2]>,
    /// Triangulation of the centres, indices into `centres`.
    pub triangles: Vec<[usize; 3]>,
    /// Cell polygons, corners counter-clockwise.
    pub cells: Vec<Vec<[f64; 2]>>,
    /// Area over rest area, one per entry of `cells`.
    pub cell_area_ratio: Vec<f64>,
    pub bars: Vec<BarSample>,
    /// Wound boundary polygon, if there is an open wound.
    pub wound: Option<Vec<[f64; 2]>>,
}

impl Snapshot {
    /// Checks the cross-references the writers rely on, so that a bad snapshot is
    /// reported instead of producing a file ParaView rejects or a panic on an index.
    pub fn check(&self) -> Result<(), String> {
        if self.cell_area_ratio.len() != self.cells.len() {
            return Err(format!(
                "{} cells but {} area ratios",
                self.cells.len(),
                self.cell_area_ratio.len()
            ));
        }
        let n = self.centres.len();
        if let Some((i, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&k| k >= n))
        {
            return Err(format!("triangle {i} {t:?} refers past the {n} centres"));
        }
        if let Some(i) = self.cells.iter().position(|c| c.len() < 3) {
            return Err(format!("cell {i} has fewer than 3 corners"));
        }
        let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
        let all_points_finite = self.centres.iter().all(finite)
            && self.cells.iter().flatten().all(finite)
            && self.bars.iter().all(|b| finite(&b.a) && finite(&b.b))
            && self.wound.iter().flatten().all(finite);
        if !all_points_finite {
            return Err("a coordinate is not finite".into());
        }
        Ok(())
    }

    /// Bounding box `(min, max)` of everything drawn, or `None` when empty.
    pub fn bounds(&self) -> Option<([f64; 2], [f64; 2])> {
        let points = self
            .centres
            .iter()
            .chain(self.cells.iter().flatten())
            .chain(self.bars.iter().flat_map(|b| [&b.a, &b.b]))
            .chain(self.wound.iter().flatten());
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo[0] <= hi[0] && lo[1] <= hi[1]).then_some((lo, hi))
    }
}
