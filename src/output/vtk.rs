//! Snapshots as VTK XML UnstructuredGrid files (`.vtu`, ASCII) and a `.pvd` collection
//! that lets ParaView play them as a time series.
//!
//! One grid holds everything, distinguished by the cell array `role`: ParaView's
//! Threshold filter on `role` separates cell polygons, bars, centres, the centre
//! triangulation and the wound outline. Every cell array needs a value on every cell, so
//! arrays that do not apply to a role are filled with 0 (VTK's ASCII reader does not
//! accept NaN). Points are not shared between cells: the snapshot carries no vertex
//! identities, and duplicating points costs nothing for viewing.
//!
//! Numbers use `{:e}` (shortest round trip), so files are exact and deterministic.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::snapshot::Snapshot;
use super::{ensure_parent, OutputError};

const VTK_VERTEX: u8 = 1;
const VTK_LINE: u8 = 3;
const VTK_POLY_LINE: u8 = 4;
const VTK_TRIANGLE: u8 = 5;
const VTK_POLYGON: u8 = 7;

/// Values of the `role` cell array.
pub mod role {
    pub const CELL: i32 = 0;
    pub const BAR: i32 = 1;
    pub const CENTRE: i32 = 2;
    pub const TRIANGLE: i32 = 3;
    pub const WOUND: i32 = 4;
}

#[derive(Default)]
struct Grid {
    points: Vec<[f64; 2]>,
    connectivity: Vec<usize>,
    offsets: Vec<usize>,
    types: Vec<u8>,
    role: Vec<i32>,
    area_ratio: Vec<f64>,
    tension: Vec<f64>,
    strain: Vec<f64>,
    /// Bar kind code, -1 for cells that are not bars.
    kind: Vec<i32>,
}

impl Grid {
    fn push(&mut self, vtk_type: u8, role: i32, conn: impl IntoIterator<Item = usize>) {
        self.connectivity.extend(conn);
        self.offsets.push(self.connectivity.len());
        self.types.push(vtk_type);
        self.role.push(role);
        self.area_ratio.push(0.0);
        self.tension.push(0.0);
        self.strain.push(0.0);
        self.kind.push(-1);
    }

    fn add_points(&mut self, pts: &[[f64; 2]]) -> std::ops::Range<usize> {
        let start = self.points.len();
        self.points.extend_from_slice(pts);
        start..self.points.len()
    }

    fn from_snapshot(s: &Snapshot) -> Grid {
        let mut g = Grid::default();
        for (cell, &ratio) in s.cells.iter().zip(&s.cell_area_ratio) {
            let ids = g.add_points(cell);
            g.push(VTK_POLYGON, role::CELL, ids);
            *g.area_ratio.last_mut().unwrap() = ratio;
        }
        for bar in &s.bars {
            let ids = g.add_points(&[bar.a, bar.b]);
            g.push(VTK_LINE, role::BAR, ids);
            *g.tension.last_mut().unwrap() = bar.tension;
            *g.strain.last_mut().unwrap() = bar.strain;
            *g.kind.last_mut().unwrap() = bar.kind.code();
        }
        let centres = g.add_points(&s.centres);
        for id in centres.clone() {
            g.push(VTK_VERTEX, role::CENTRE, [id]);
        }
        for t in &s.triangles {
            g.push(VTK_TRIANGLE, role::TRIANGLE, t.map(|k| centres.start + k));
        }
        if let Some(wound) = s.wound.as_ref().filter(|w| !w.is_empty()) {
            let ids = g.add_points(wound);
            // A poly-line closed by repeating its first point shows as an outline,
            // where a polygon would hide the cells under a filled wound.
            let first = ids.start;
            g.push(VTK_POLY_LINE, role::WOUND, ids.chain([first]));
        }
        g
    }
}

fn array<T: std::fmt::Display>(
    out: &mut String,
    vtk_type: &str,
    name: &str,
    comps: usize,
    values: &[T],
) {
    let comps_attr = if comps > 1 {
        format!(" NumberOfComponents=\"{comps}\"")
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "        <DataArray type=\"{vtk_type}\" Name=\"{name}\"{comps_attr} format=\"ascii\">"
    );
    // Short lines keep the files diffable and friendly to line-based tools.
    for chunk in values.chunks(12) {
        out.push_str("          ");
        for (i, v) in chunk.iter().enumerate() {
            if i > 0 {
                out.push(' ');
            }
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    out.push_str("        </DataArray>\n");
}

/// Shortest round-trip scientific notation, which VTK's ASCII parser reads.
struct Scientific(f64);
impl std::fmt::Display for Scientific {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:e}", self.0)
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Renders the `.vtu` text of a snapshot.
pub fn vtu_string(s: &Snapshot) -> Result<String, String> {
    s.check()?;
    if !s.time_s.is_finite() {
        return Err("time is not finite".into());
    }
    let g = Grid::from_snapshot(s);
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    // Comments must not contain "--"; the phase name is user text, so it is sanitised.
    let _ = writeln!(
        out,
        "  <!-- epimech snapshot: time_s={} phase={}; role: 0 cell polygon, 1 bar, 2 centre, 3 triangle, 4 wound outline; kind: 0 nodal, 1 vertex, 2 wound edge, -1 not a bar -->",
        Scientific(s.time_s),
        xml_escape(&s.phase).replace("--", "- -")
    );
    out.push_str("  <UnstructuredGrid>\n");
    out.push_str("    <FieldData>\n");
    let _ = writeln!(
        out,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        Scientific(s.time_s)
    );
    out.push_str("    </FieldData>\n");
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        g.points.len(),
        g.types.len()
    );
    out.push_str("      <Points>\n");
    let xyz: Vec<Scientific> = g
        .points
        .iter()
        .flat_map(|p| [Scientific(p[0]), Scientific(p[1]), Scientific(0.0)])
        .collect();
    array(&mut out, "Float64", "Points", 3, &xyz);
    out.push_str("      </Points>\n");
    out.push_str("      <Cells>\n");
    array(&mut out, "Int64", "connectivity", 1, &g.connectivity);
    array(&mut out, "Int64", "offsets", 1, &g.offsets);
    array(&mut out, "UInt8", "types", 1, &g.types);
    out.push_str("      </Cells>\n");
    out.push_str("      <CellData Scalars=\"role\">\n");
    array(&mut out, "Int32", "role", 1, &g.role);
    let area: Vec<Scientific> = g.area_ratio.iter().map(|&v| Scientific(v)).collect();
    array(&mut out, "Float64", "area_ratio", 1, &area);
    let tension: Vec<Scientific> = g.tension.iter().map(|&v| Scientific(v)).collect();
    array(&mut out, "Float64", "tension", 1, &tension);
    let strain: Vec<Scientific> = g.strain.iter().map(|&v| Scientific(v)).collect();
    array(&mut out, "Float64", "strain", 1, &strain);
    array(&mut out, "Int32", "kind", 1, &g.kind);
    out.push_str("      </CellData>\n");
    out.push_str("    </Piece>\n");
    out.push_str("  </UnstructuredGrid>\n");
    out.push_str("</VTKFile>\n");
    Ok(out)
}

/// Writes one snapshot as a `.vtu` file.
pub fn write_vtu(path: impl AsRef<Path>, snapshot: &Snapshot) -> Result<(), OutputError> {
    let path = path.as_ref();
    let text = vtu_string(snapshot).map_err(|m| OutputError::input(path, m))?;
    ensure_parent(path)?;
    std::fs::write(path, text).map_err(|e| OutputError::io(path, e))
}

/// Writes `dir/snapshots.pvd` listing `(time, file name relative to dir)` and returns its
/// path. The file is written whole each time, so it can be refreshed after every
/// snapshot and stays valid if the run stops.
pub fn write_pvd(dir: impl AsRef<Path>, entries: &[(f64, String)]) -> Result<PathBuf, OutputError> {
    write_collection(dir.as_ref().join("snapshots.pvd"), entries)
}

/// Writes the `.pvd` collection `path` listing `(time, file name relative to its folder)`.
pub fn write_collection(
    path: impl AsRef<Path>,
    entries: &[(f64, String)],
) -> Result<PathBuf, OutputError> {
    let path = path.as_ref().to_path_buf();
    if let Some((t, name)) = entries.iter().find(|(t, _)| !t.is_finite()) {
        return Err(OutputError::input(
            &path,
            format!("time {t} of {name} is not finite"),
        ));
    }
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    out.push_str("  <Collection>\n");
    for (t, name) in entries {
        let _ = writeln!(
            out,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>",
            Scientific(*t),
            xml_escape(name)
        );
    }
    out.push_str("  </Collection>\n");
    out.push_str("</VTKFile>\n");
    ensure_parent(&path)?;
    std::fs::write(&path, out).map_err(|e| OutputError::io(&path, e))?;
    Ok(path)
}

/// Numbered `.vtu` files in one folder plus their `.pvd`, refreshed on every write.
pub struct VtkSeries {
    dir: PathBuf,
    stem: String,
    collection: String,
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// Files will be `dir/{stem}_00000.vtu`, `dir/{stem}_00001.vtu`, ….
    /// The collection is `dir/snapshots.pvd`.
    pub fn new(dir: impl AsRef<Path>, stem: &str) -> Self {
        Self::with_collection(dir, stem, "snapshots.pvd")
    }

    /// A series with its own collection file, e.g. for snapshots on another clock, which a
    /// single `.pvd` would sort into the wrong order.
    pub fn with_collection(dir: impl AsRef<Path>, stem: &str, collection: &str) -> Self {
        VtkSeries {
            dir: dir.as_ref().to_path_buf(),
            stem: stem.to_string(),
            collection: collection.to_string(),
            entries: Vec::new(),
        }
    }

    /// The series of a stopped run, which had written `entries`: files it wrote after
    /// them (past its checkpoint) are removed, so that the series goes on from there.
    pub fn resume(mut self, entries: Vec<(f64, String)>) -> Result<Self, OutputError> {
        self.entries = entries;
        for k in self.entries.len().. {
            let later = self.dir.join(format!("{}_{k:05}.vtu", self.stem));
            match std::fs::remove_file(&later) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
                Err(e) => return Err(OutputError::io(&later, e)),
            }
        }
        Ok(self)
    }

    /// Rewrites the `.pvd` of what has been written so far.
    pub fn write_collection(&self) -> Result<PathBuf, OutputError> {
        write_collection(self.dir.join(&self.collection), &self.entries)
    }

    /// Writes the snapshot and the updated `.pvd`; returns the `.vtu` path.
    pub fn write(&mut self, snapshot: &Snapshot) -> Result<PathBuf, OutputError> {
        let name = format!("{}_{:05}.vtu", self.stem, self.entries.len());
        let path = self.dir.join(&name);
        write_vtu(&path, snapshot)?;
        self.entries.push((snapshot.time_s, name));
        self.write_collection()?;
        Ok(path)
    }

    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }
}
