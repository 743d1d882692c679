//! Range checks of every field. The first violation is reported, naming its key and value;
//! nothing is adjusted. The model's sections check themselves (`model::param_check`:
//! `MaterialParams::validate` and the others); what is here is the application's own
//! sections (`[tissue]`, `[output]`), the wound against the generated tissue, and what a
//! TOML file can hold.

use super::{Config, ConfigError, OutputConfig, TissueConfig, TissueShape, WoundConfig};
use crate::config::template::render_float;
use crate::model::param_check::{above, at_least, between, count_at_least, ParamError};

type Check = Result<(), ConfigError>;

impl From<ParamError> for ConfigError {
    fn from(e: ParamError) -> Self {
        ConfigError::Invalid {
            key: e.key,
            value: e.value,
            reason: e.reason,
        }
    }
}

/// The range of `tissue.cell_size` over which the results were measured to be identical
/// (0.01, 0.1, 1, 10 and 1000 give the same A(t) and energies); at 1e-3 and 3e-6 the first
/// preconditioning step stalls on round-off. Lengths are best given in cell sizes.
pub const CELL_SIZE_RANGE: (f64, f64) = (0.01, 1000.0);

fn path(key: &str, p: &Option<String>) -> Check {
    match p {
        Some(s) if s.trim().is_empty() => Err(ConfigError::invalid(
            key,
            format!("{s:?}"),
            "is blank (use \"\" for none)",
        )),
        _ => Ok(()),
    }
}

/// Extent of the generated tissue, centred on the origin, measured to the outermost cell
/// centres so that a wound inside it leaves at least the outer ring of cells intact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TissueExtent {
    /// Inradius of the outermost hexagonal ring (for a round patch, its circle's radius
    /// less a cell, within which every outermost centre lies).
    Disc {
        radius: f64,
    },
    Rectangle {
        half_x: f64,
        half_y: f64,
    },
}

impl TissueExtent {
    /// Errors unless the wound circle lies strictly inside this extent. Public so that a
    /// mesh built from `tissue.centres_file` can be checked once its extent is known.
    pub fn check_wound(&self, wound: &WoundConfig) -> Check {
        let [cx, cy] = wound.centre;
        let r = wound.radius;
        let centre = format!("[{}, {}]", render_float(cx), render_float(cy));
        match *self {
            TissueExtent::Disc { radius } => {
                let d = cx.hypot(cy);
                if d >= radius {
                    return Err(ConfigError::invalid(
                        "wound.centre",
                        centre,
                        format!(
                            "lies outside the tissue (tissue radius {})",
                            render_float(radius)
                        ),
                    ));
                }
                if d + r >= radius {
                    return Err(ConfigError::invalid(
                        "wound.radius",
                        render_float(r),
                        format!(
                            "reaches the tissue edge (tissue radius {})",
                            render_float(radius)
                        ),
                    ));
                }
            }
            TissueExtent::Rectangle { half_x, half_y } => {
                let extent = format!(
                    "tissue half-extents {} × {}",
                    render_float(half_x),
                    render_float(half_y)
                );
                if cx.abs() >= half_x || cy.abs() >= half_y {
                    return Err(ConfigError::invalid(
                        "wound.centre",
                        centre,
                        format!("lies outside the tissue ({extent})"),
                    ));
                }
                if cx.abs() + r >= half_x || cy.abs() + r >= half_y {
                    return Err(ConfigError::invalid(
                        "wound.radius",
                        render_float(r),
                        format!("reaches the tissue edge ({extent})"),
                    ));
                }
            }
        }
        Ok(())
    }
}

impl TissueConfig {
    /// The extent of the generated lattice, or `None` when centres come from a file.
    pub fn extent(&self) -> Option<TissueExtent> {
        if self.centres_file.is_some() {
            return None;
        }
        let h = 3f64.sqrt() / 2.0;
        Some(match self.shape {
            TissueShape::Disc => TissueExtent::Disc {
                radius: self.rings as f64 * self.cell_size * h,
            },
            // The round patch's outermost centres lie between R − cell_size and R.
            TissueShape::Round => TissueExtent::Disc {
                radius: crate::model::mesh::round_disc_radius(self.rings, self.cell_size)
                    - self.cell_size,
            },
            TissueShape::Rectangle => TissueExtent::Rectangle {
                half_x: (self.nx as f64 - 1.0) * self.cell_size / 2.0,
                half_y: (self.ny as f64 - 1.0) * self.cell_size * h / 2.0,
            },
        })
    }

    fn validate(&self) -> Check {
        count_at_least("tissue.rings", self.rings, 2)?;
        count_at_least("tissue.nx", self.nx, 2)?;
        count_at_least("tissue.ny", self.ny, 2)?;
        above("tissue.cell_size", self.cell_size, 0.0)?;
        let (lo, hi) = CELL_SIZE_RANGE;
        if !(lo..=hi).contains(&self.cell_size) {
            return Err(ConfigError::invalid(
                "tissue.cell_size",
                render_float(self.cell_size),
                format!(
                    "must lie in [{}, {}], where the model was checked to be independent of \
                     the unit of length (below it Newton stalls on round-off); give lengths \
                     in cell sizes (cell_size = 1)",
                    render_float(lo),
                    render_float(hi)
                ),
            ));
        }
        between("tissue.jitter", self.jitter, 0.0, 0.5, true)?;
        path("tissue.centres_file", &self.centres_file)?;
        at_least(
            "tissue.boundary_arc_vertices",
            self.boundary_arc_vertices,
            0.0,
        )?;
        Ok(count_at_least("tissue.max_cells", self.max_cells, 1)?)
    }
}

impl OutputConfig {
    fn validate(&self) -> Check {
        path("output.data_file", &self.data_file)?;
        at_least("output.checkpoint_every_s", self.checkpoint_every_s, 0.0)?;
        // Bounds keep a typo from asking for gigabytes of frame buffers.
        let within = |key: &str, v: u64, lo: u64, hi: u64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(ConfigError::invalid(
                    key,
                    v.to_string(),
                    format!("must be from {lo} to {hi}"),
                ))
            }
        };
        within("output.movie_frames", self.movie_frames as u64, 2, 1000)?;
        within("output.movie_width", self.movie_width.into(), 64, 4096)?;
        within("output.movie_height", self.movie_height.into(), 64, 4096)
    }
}

impl Config {
    /// Checks every field, and that the wound lies strictly inside a generated tissue
    /// (with `tissue.centres_file` the mesh builder must call
    /// [`TissueExtent::check_wound`] once the centres are read).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.tissue.validate()?;
        // Before anything is generated: a size typo must be refused, not allocated.
        if let Some(size) = super::SizeEstimate::of_config(self) {
            size.check(self)?;
        }
        self.material.validate()?;
        self.remodel.validate()?;
        self.purse_string.validate()?;
        self.wound.validate()?;
        if let Some(extent) = self.tissue.extent() {
            extent.check_wound(&self.wound)?;
        }
        self.protocol.validate()?;
        self.solver.validate()?;
        self.output.validate()?;
        self.effects.validate()?;
        self.validate_representable()
    }

    /// TOML integers are i64: a larger value could be neither written nor read back.
    pub(crate) fn validate_representable(&self) -> Check {
        let max = i64::MAX as u64;
        let counts = [
            ("tissue.seed", self.tissue.seed),
            ("tissue.rings", self.tissue.rings as u64),
            ("tissue.nx", self.tissue.nx as u64),
            ("tissue.ny", self.tissue.ny as u64),
            ("tissue.max_cells", self.tissue.max_cells as u64),
            ("protocol.max_dt_cuts", self.protocol.max_dt_cuts as u64),
            (
                "protocol.ablation_steps",
                self.protocol.ablation_steps as u64,
            ),
            (
                "protocol.topology_rounds",
                self.protocol.topology_rounds as u64,
            ),
            ("solver.max_iterations", self.solver.max_iterations as u64),
            (
                "solver.final_attempt_iterations",
                self.solver.final_attempt_iterations as u64,
            ),
            ("solver.remeshes_along", self.solver.remeshes_along as u64),
            (
                "solver.line_search_steps",
                self.solver.line_search_steps as u64,
            ),
            ("output.snapshot_every", self.output.snapshot_every as u64),
        ];
        for (key, v) in counts {
            if v > max {
                return Err(ConfigError::invalid(
                    key,
                    v.to_string(),
                    "does not fit in a TOML integer (≤ 2^63 − 1)",
                ));
            }
        }
        Ok(())
    }
}
