//! Range checks of every field. The first violation is reported, naming its key and value;
//! nothing is adjusted.

use super::{
    Config, ConfigError, EffectsConfig, MaterialConfig, OutputConfig, ProtocolConfig,
    PurseStringConfig, RemodelConfig, SolverConfig, TissueConfig, TissueShape, WoundConfig,
};
use crate::config::template::render_float;

type Check = Result<(), ConfigError>;

/// The range of `tissue.cell_size` over which the results were measured to be identical
/// (0.01, 0.1, 1, 10 and 1000 give the same A(t) and energies); at 1e-3 and 3e-6 the first
/// preconditioning step stalls on round-off. Lengths are best given in cell sizes.
pub const CELL_SIZE_RANGE: (f64, f64) = (0.01, 1000.0);

/// Upper bounds of the Newton tolerances: above them a "converged" step can be far from
/// equilibrium (`solver.abs_tol = 10` leaves the wound where it was).
pub const MAX_REL_TOL: f64 = 1e-3;
pub const MAX_ABS_TOL: f64 = 1e-4;
pub const MAX_INCREMENT_TOL: f64 = 1e-3;
/// Beyond these the counts buy nothing but time (2⁻⁶⁰ of a step, 2⁻³⁰ of Δt).
pub const MAX_ITERATIONS: usize = 1000;
pub const MAX_LINE_SEARCH_STEPS: usize = 60;
pub const MAX_DT_CUTS: usize = 30;
/// More release steps than this only repeat the same branch at a higher cost.
pub const MAX_ABLATION_STEPS: usize = 1000;
/// Upper bound of `protocol.topology_rounds`: each round is a Δt = 0 solve.
pub const MAX_TOPOLOGY_ROUNDS: usize = 100;
/// Most steps a phase may take (the default run takes about 1000 in all): a tiny Δt
/// typed by mistake would otherwise run for days.
pub const MAX_STEPS_PER_PHASE: f64 = 1e6;

fn finite(key: &str, v: f64) -> Check {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, render_float(v), "must be finite"))
    }
}

fn above(key: &str, v: f64, lo: f64) -> Check {
    finite(key, v)?;
    if v > lo {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            render_float(v),
            format!("must be > {}", render_float(lo)),
        ))
    }
}

fn at_least(key: &str, v: f64, lo: f64) -> Check {
    finite(key, v)?;
    if v >= lo {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            render_float(v),
            format!("must be ≥ {}", render_float(lo)),
        ))
    }
}

/// lo < v < hi, or lo ≤ v < hi with `closed_low`.
fn between(key: &str, v: f64, lo: f64, hi: f64, closed_low: bool) -> Check {
    finite(key, v)?;
    let low_ok = if closed_low { v >= lo } else { v > lo };
    if low_ok && v < hi {
        Ok(())
    } else {
        let bracket = if closed_low { "[" } else { "(" };
        Err(ConfigError::invalid(
            key,
            render_float(v),
            format!(
                "must lie in {bracket}{}, {})",
                render_float(lo),
                render_float(hi)
            ),
        ))
    }
}

fn count_at_least(key: &str, v: usize, lo: usize) -> Check {
    if v >= lo {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            v.to_string(),
            format!("must be ≥ {lo}"),
        ))
    }
}

/// lo ≤ v ≤ hi.
fn at_most(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    at_least(key, v, lo)?;
    if v <= hi {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            render_float(v),
            format!("must be ≤ {}", render_float(hi)),
        ))
    }
}

fn count_at_most(key: &str, v: usize, hi: usize) -> Check {
    if v <= hi {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            v.to_string(),
            format!("must be ≤ {hi}"),
        ))
    }
}

/// A step may not be longer than the phase it steps through: one recoil step of 240 s
/// takes A/A(t_ab) from 1.0 to 0.19, and the step is otherwise silently cut.
fn step_fits(key: &str, dt: f64, phase_key: &str, phase: f64) -> Check {
    if phase > 0.0 && dt > phase {
        Err(ConfigError::invalid(
            key,
            render_float(dt),
            format!(
                "is longer than its phase, {phase_key} = {}",
                render_float(phase)
            ),
        ))
    } else {
        Ok(())
    }
}

fn steps_bounded(key: &str, dt: f64, phase_key: &str, phase: f64) -> Check {
    let steps = phase / dt;
    if steps > MAX_STEPS_PER_PHASE {
        Err(ConfigError::invalid(
            key,
            render_float(dt),
            format!(
                "gives {steps:.3e} steps over {phase_key} = {}; at most {MAX_STEPS_PER_PHASE:e} \
                 per phase",
                render_float(phase)
            ),
        ))
    } else {
        Ok(())
    }
}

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
    /// Inradius of the outermost hexagonal ring.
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
        count_at_least("tissue.max_cells", self.max_cells, 1)
    }
}

/// The `[material]` section's ranges.
fn validate_material(m: &MaterialConfig) -> Check {
    // The energies and the far field's moduli are products of up to six of these values
    // (k ε² l, γ(1 + ε), λ_A (ΔA/A₀)², …): above 1e50 such a product can overflow, and no
    // tissue is described by such a value anyway.
    for (key, v) in [
        ("material.k_d", m.k_d),
        ("material.k_v", m.k_v),
        ("material.gamma_d", m.gamma_d),
        ("material.gamma_v", m.gamma_v),
        ("material.eps_d", m.eps_d),
        ("material.eps_v", m.eps_v),
        ("material.lambda_a", m.lambda_a),
    ] {
        within_material_magnitude(key, v)?;
    }
    above("material.k_d", m.k_d, 0.0)?;
    above("material.k_v", m.k_v, 0.0)?;
    at_least("material.gamma_d", m.gamma_d, 0.0)?;
    at_least("material.gamma_v", m.gamma_v, 0.0)?;
    // ε ≤ −1 would make the rest length L = l/(1+ε) infinite or negative.
    above("material.eps_d", m.eps_d, -1.0)?;
    above("material.eps_v", m.eps_v, -1.0)?;
    above("material.lambda_a", m.lambda_a, 0.0)?;
    // One tangent holds the cells' area stiffness and the bars': beyond a ratio of 1e12 the
    // bars' part is lost to round-off (and λ_A near f64::MAX overflows the energy).
    let ratio = m.lambda_a / m.k_d.max(m.k_v);
    if ratio > MAX_STIFFNESS_RATIO {
        return Err(ConfigError::invalid(
            "material.lambda_a",
            render_float(m.lambda_a),
            format!(
                "is {} times the stiffer bar's k: at most {} times fits in one tangent",
                render_float(ratio),
                render_float(MAX_STIFFNESS_RATIO)
            ),
        ));
    }
    Ok(())
}

/// The largest λ_A / max(k_D, k_V) that one double-precision tangent resolves.
const MAX_STIFFNESS_RATIO: f64 = 1e12;

/// Errors when `v` is beyond [`MAX_MATERIAL_MAGNITUDE`] (see `validate_material`).
fn within_material_magnitude(key: &str, v: f64) -> Check {
    if v.is_finite() && v.abs() > MAX_MATERIAL_MAGNITUDE {
        return Err(ConfigError::invalid(
            key,
            render_float(v),
            format!(
                "must be within ±{}: products of the material values would overflow",
                render_float(MAX_MATERIAL_MAGNITUDE)
            ),
        ));
    }
    Ok(())
}

/// The `[remodel]` section's range (its other keys are enumerations).
fn validate_remodel(r: &RemodelConfig) -> Check {
    within_material_magnitude("remodel.delta", r.delta)?;
    at_least("remodel.delta", r.delta, 0.0)?;
    // A fraction of a cell's size: from 1 on, every cell of a regular ring would qualify.
    between("remodel.short_ring_edge", r.short_ring_edge, 0.0, 1.0, true)
}

/// The `[purse_string]` section's ranges.
fn validate_purse_string(p: &PurseStringConfig) -> Check {
    within_material_magnitude("purse_string.eps_w", p.eps_w)?;
    // As for ε_D and ε_V: ε ≤ −1 would make the rest length infinite or negative.
    above("purse_string.eps_w", p.eps_w, -1.0)?;
    at_least("purse_string.ramp_time", p.ramp_time, 0.0)?;
    at_least("purse_string.relax_rate", p.relax_rate, 0.0)
}

/// The largest magnitude of a material value (see `validate_material`).
const MAX_MATERIAL_MAGNITUDE: f64 = 1e50;

fn validate_wound(w: &WoundConfig) -> Check {
    finite("wound.centre", w.centre[0])
        .and(finite("wound.centre", w.centre[1]))
        .map_err(|_| {
            ConfigError::invalid(
                "wound.centre",
                format!(
                    "[{}, {}]",
                    render_float(w.centre[0]),
                    render_float(w.centre[1])
                ),
                "must be finite",
            )
        })?;
    above("wound.radius", w.radius, 0.0)
}

fn validate_protocol(p: &ProtocolConfig) -> Check {
    above("protocol.precondition_dt", p.precondition_dt, 0.0)?;
    at_least("protocol.precondition_max", p.precondition_max, 0.0)?;
    between(
        "protocol.precondition_strain_tol",
        p.precondition_strain_tol,
        0.0,
        1.0,
        false,
    )?;
    at_least("protocol.recoil_duration", p.recoil_duration, 0.0)?;
    above("protocol.recoil_dt", p.recoil_dt, 0.0)?;
    above("protocol.closure_dt", p.closure_dt, 0.0)?;
    at_least("protocol.t_end", p.t_end, 0.0)?;
    // Otherwise the run would end before the purse string is switched on at t_c.
    if p.t_end < p.recoil_duration {
        return Err(ConfigError::invalid(
            "protocol.t_end",
            render_float(p.t_end),
            format!(
                "is shorter than protocol.recoil_duration = {}",
                render_float(p.recoil_duration)
            ),
        ));
    }
    step_fits(
        "protocol.precondition_dt",
        p.precondition_dt,
        "protocol.precondition_max",
        p.precondition_max,
    )?;
    step_fits(
        "protocol.recoil_dt",
        p.recoil_dt,
        "protocol.recoil_duration",
        p.recoil_duration,
    )?;
    step_fits(
        "protocol.closure_dt",
        p.closure_dt,
        "protocol.t_end − protocol.recoil_duration",
        p.t_end - p.recoil_duration,
    )?;
    count_at_most("protocol.max_dt_cuts", p.max_dt_cuts, MAX_DT_CUTS)?;
    count_at_most(
        "protocol.ablation_steps",
        p.ablation_steps,
        MAX_ABLATION_STEPS,
    )?;
    count_at_most(
        "protocol.topology_rounds",
        p.topology_rounds,
        MAX_TOPOLOGY_ROUNDS,
    )?;
    if p.ablation_steps == 0 {
        return Err(ConfigError::invalid(
            "protocol.ablation_steps",
            "0",
            "must be ≥ 1 (1 releases the cut at once)",
        ));
    }
    steps_bounded(
        "protocol.precondition_dt",
        p.precondition_dt,
        "protocol.precondition_max",
        p.precondition_max,
    )?;
    steps_bounded(
        "protocol.recoil_dt",
        p.recoil_dt,
        "protocol.recoil_duration",
        p.recoil_duration,
    )?;
    steps_bounded(
        "protocol.closure_dt",
        p.closure_dt,
        "protocol.t_end − protocol.recoil_duration",
        p.t_end - p.recoil_duration,
    )?;
    between(
        "protocol.closure_fraction",
        p.closure_fraction,
        0.0,
        1.0,
        false,
    )?;
    at_least("protocol.stall_window", p.stall_window, 0.0)?;
    between(
        "protocol.stall_tolerance",
        p.stall_tolerance,
        0.0,
        1.0,
        false,
    )
}

fn validate_solver(s: &SolverConfig) -> Check {
    at_most("solver.rel_tol", s.rel_tol, 0.0, MAX_REL_TOL)?;
    at_most("solver.abs_tol", s.abs_tol, 0.0, MAX_ABS_TOL)?;
    if s.rel_tol == 0.0 && s.abs_tol == 0.0 {
        return Err(ConfigError::invalid(
            "solver.abs_tol",
            "0.0",
            "and solver.rel_tol = 0.0 leave Newton no way to converge",
        ));
    }
    at_most(
        "solver.increment_tol",
        s.increment_tol,
        0.0,
        MAX_INCREMENT_TOL,
    )?;
    for (key, v) in [
        ("solver.max_iterations", s.max_iterations),
        (
            "solver.final_attempt_iterations",
            s.final_attempt_iterations,
        ),
    ] {
        count_at_least(key, v, 1)?;
        count_at_most(key, v, MAX_ITERATIONS)?;
    }
    count_at_most(
        "solver.line_search_steps",
        s.line_search_steps,
        MAX_LINE_SEARCH_STEPS,
    )?;
    above("solver.shift_growth", s.shift_growth, 1.0)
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

fn validate_effects(e: &EffectsConfig) -> Check {
    at_least("effects.drag", e.drag, 0.0)?;
    above("effects.fluidisation", e.fluidisation, 0.0)?;
    above("effects.fluidisation_length", e.fluidisation_length, 0.0)?;
    // Either sign is meaningful: cells may shrink or grow their target area.
    finite("effects.area_rate", e.area_rate)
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
        validate_material(&self.material)?;
        validate_remodel(&self.remodel)?;
        validate_purse_string(&self.purse_string)?;
        validate_wound(&self.wound)?;
        if let Some(extent) = self.tissue.extent() {
            extent.check_wound(&self.wound)?;
        }
        validate_protocol(&self.protocol)?;
        validate_solver(&self.solver)?;
        self.output.validate()?;
        validate_effects(&self.effects)?;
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
