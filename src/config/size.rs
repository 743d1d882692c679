//! Size and memory of a run, estimated before anything is allocated.
//!
//! A typo in `tissue.rings` (or a centres file in the wrong unit) must not cost hours,
//! gigabytes or an allocation abort: every count is estimated in floating point, where it
//! cannot overflow, and checked against two limits: `tissue.max_cells`, a soft limit the
//! user raises on purpose (`--allow-large`), and [`HARD_MAX_NODES`] with the machine's
//! memory, which nothing lifts.

use super::{Config, ConfigError, TissueShape};
use crate::config::template::render_float;

/// Default of `tissue.max_cells`: about 140 rings, about 1.9 GB by the estimate below; a
/// whole wing-disc pouch (5·10⁴ cells, issue 21) fits under it.
pub const DEFAULT_MAX_CELLS: usize = 60_000;

/// No run may have more cells plus boundary vertices than this, whatever it asks for: the
/// memory estimate is then tens of gigabytes.
pub const HARD_MAX_NODES: f64 = 2.0e6;

/// Peak resident memory per cell or boundary vertex, and of the program itself, fitted
/// to the measured peak of a 5·10⁴-cell wound run with the large-tissue keys
/// (`solver.ordering = "nested-dissection"`, `solver.mixed_precision = true`, whose
/// single-precision factor is held beside the double one): 1.67 GB at 50 311 cells and
/// 1 549 boundary vertices (`/usr/bin/time -v`, preconditioning, ablation and closure to
/// t = 250 s), which this meets; 641 MB at 19 927 cells and 973 boundary vertices
/// (through preconditioning and ablation), which it overestimates by 7 %
/// (docs/PERFORMANCE.md, session 16). Earlier fits: 49 MB at 1261 cells, 151 MB at 4921,
/// 2.4 GB at 120 601 (issue 9), fitted by 25 kB a node; the memory grows faster than the
/// node count (the factor's fill, as N log N), so an estimate fitted here overestimates
/// smaller tissues.
pub const BYTES_PER_NODE: f64 = 31.8e3;
pub const BYTES_BASE: f64 = 20.0e6;

/// What a run will hold, from the configuration (generated tissue) or from the centres
/// read from a file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeEstimate {
    pub cells: f64,
    /// Boundary vertices: the primary one per boundary edge plus the secondary ones of
    /// Appendix A, `round(α · edge length)` per edge, here over the outline's length.
    pub boundary_vertices: f64,
}

impl SizeEstimate {
    /// The estimate for a generated lattice; `None` with `tissue.centres_file`.
    pub fn of_config(c: &Config) -> Option<SizeEstimate> {
        let t = &c.tissue;
        if t.centres_file.is_some() {
            return None;
        }
        let (cells, outline) = match t.shape {
            TissueShape::Disc => {
                let r = t.rings as f64;
                (1.0 + 3.0 * r * (r + 1.0), 6.0 * r * t.cell_size)
            }
            TissueShape::Round => {
                let r = t.rings as f64;
                let radius = crate::model::mesh::round_disc_radius(t.rings, t.cell_size);
                (1.0 + 3.0 * r * (r + 1.0), std::f64::consts::TAU * radius)
            }
            TissueShape::Rectangle => {
                let (nx, ny) = (t.nx as f64, t.ny as f64);
                let h = 3f64.sqrt() / 2.0;
                (nx * ny, 2.0 * ((nx - 1.0) + (ny - 1.0) * h) * t.cell_size)
            }
        };
        Some(SizeEstimate::new(
            cells,
            outline,
            t.boundary_arc_vertices / t.cell_size,
        ))
    }

    /// From a count of cells, the length of the tissue's outline and α per length.
    pub fn new(cells: f64, outline: f64, arc_density: f64) -> SizeEstimate {
        // One primary vertex per boundary cell is at most one per cell.
        let primaries = cells.min(outline.max(0.0) + 1.0);
        SizeEstimate {
            cells,
            boundary_vertices: primaries + arc_density * outline.max(0.0),
        }
    }

    pub fn nodes(&self) -> f64 {
        self.cells + self.boundary_vertices
    }

    pub fn bytes(&self) -> f64 {
        BYTES_BASE + self.nodes() * BYTES_PER_NODE
    }

    /// Errors when the run exceeds `max_cells` (the key is named so the user can raise
    /// it), the hard limit, or the machine's memory.
    pub fn check(&self, c: &Config) -> Result<(), ConfigError> {
        let t = &c.tissue;
        let key = self.culprit(c);
        let value = self.culprit_value(c, key);
        let reason = |what: String| {
            ConfigError::invalid(key, value.clone(), format!("{what} (estimate: {self})"))
        };
        if self.nodes() > HARD_MAX_NODES || !self.nodes().is_finite() {
            return Err(reason(format!(
                "makes a tissue above the hard limit of {} cells and boundary vertices",
                HARD_MAX_NODES
            )));
        }
        if let Some(total) = physical_memory() {
            if self.bytes() > total {
                return Err(reason(format!(
                    "needs more memory than this machine has ({})",
                    gigabytes(total)
                )));
            }
        }
        let max = t.max_cells as f64;
        if self.cells > max || self.boundary_vertices > max {
            return Err(reason(format!(
                "exceeds tissue.max_cells = {} cells or boundary vertices; raise it \
                 (or pass --allow-large) to run it anyway",
                t.max_cells
            )));
        }
        Ok(())
    }

    /// The key most likely responsible for the size, so the message names what to fix.
    fn culprit(&self, c: &Config) -> &'static str {
        if self.boundary_vertices > self.cells && c.tissue.boundary_arc_vertices > 1.0 {
            return "tissue.boundary_arc_vertices";
        }
        match (&c.tissue.centres_file, c.tissue.shape) {
            (Some(_), _) => "tissue.centres_file",
            (None, TissueShape::Disc | TissueShape::Round) => "tissue.rings",
            (None, TissueShape::Rectangle) if c.tissue.nx >= c.tissue.ny => "tissue.nx",
            (None, TissueShape::Rectangle) => "tissue.ny",
        }
    }

    fn culprit_value(&self, c: &Config, key: &str) -> String {
        let t = &c.tissue;
        match key {
            "tissue.boundary_arc_vertices" => render_float(t.boundary_arc_vertices),
            "tissue.centres_file" => format!("{:?}", t.centres_file.as_deref().unwrap_or("")),
            "tissue.rings" => t.rings.to_string(),
            "tissue.nx" => t.nx.to_string(),
            _ => t.ny.to_string(),
        }
    }
}

impl std::fmt::Display for SizeEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.3e} cells, {:.3e} boundary vertices, about {} of memory",
            self.cells,
            self.boundary_vertices,
            gigabytes(self.bytes())
        )
    }
}

fn gigabytes(bytes: f64) -> String {
    if bytes < 1e9 {
        format!("{:.0} MB", bytes / 1e6)
    } else if bytes < 1e15 {
        format!("{:.1} GB", bytes / 1e9)
    } else {
        format!("{:.1e} GB", bytes / 1e9)
    }
}

/// Total memory from /proc/meminfo (Linux); elsewhere only the hard limit applies.
fn physical_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}
