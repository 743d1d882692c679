//! Range checks of the model's parameter sections. Each section's `validate()` reports the
//! first field out of its range as a [`ParamError`] naming the field (by its key in a
//! run's configuration, e.g. `material.k_d`), its value and the range, and adjusts
//! nothing, so that any host (the configuration, the Python `Session`, another program)
//! refuses a bad value before anything runs. The range helpers are public for the hosts'
//! own sections.

use crate::protocol::{EffectsParams, ProtocolParams, SolverParams, WoundParams};
use crate::{MaterialParams, PurseStringParams, RemodelParams};

/// A parameter outside its admissible range: `key = value reason`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{key} = {value} {reason}")]
pub struct ParamError {
    /// The field's dotted key, `section.field`.
    pub key: String,
    /// The value as a configuration file writes it.
    pub value: String,
    /// The range it is outside, or why it cannot be used.
    pub reason: String,
}

impl ParamError {
    pub fn new(key: &str, value: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError {
            key: key.to_owned(),
            value: value.into(),
            reason: reason.into(),
        }
    }
}

/// The result of a range check.
pub type Check = Result<(), ParamError>;

/// A float as TOML writes it: Rust's `{:?}` keeps the shortest exact form (`1e-8`,
/// `0.2`, `200.0`) but spells the non-finite values differently.
pub fn render_float(v: f64) -> String {
    if v.is_nan() {
        "nan".to_owned()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.to_owned()
    } else {
        format!("{v:?}")
    }
}

pub fn finite(key: &str, v: f64) -> Check {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ParamError::new(key, render_float(v), "must be finite"))
    }
}

/// v > lo, and finite.
pub fn above(key: &str, v: f64, lo: f64) -> Check {
    finite(key, v)?;
    if v > lo {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            render_float(v),
            format!("must be > {}", render_float(lo)),
        ))
    }
}

/// v ≥ lo, and finite.
pub fn at_least(key: &str, v: f64, lo: f64) -> Check {
    finite(key, v)?;
    if v >= lo {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            render_float(v),
            format!("must be ≥ {}", render_float(lo)),
        ))
    }
}

/// lo < v < hi, or lo ≤ v < hi with `closed_low`.
pub fn between(key: &str, v: f64, lo: f64, hi: f64, closed_low: bool) -> Check {
    finite(key, v)?;
    let low_ok = if closed_low { v >= lo } else { v > lo };
    if low_ok && v < hi {
        Ok(())
    } else {
        let bracket = if closed_low { "[" } else { "(" };
        Err(ParamError::new(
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

/// lo ≤ v ≤ hi.
pub fn at_most(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    at_least(key, v, lo)?;
    if v <= hi {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            render_float(v),
            format!("must be ≤ {}", render_float(hi)),
        ))
    }
}

pub fn count_at_least(key: &str, v: usize, lo: usize) -> Check {
    if v >= lo {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            v.to_string(),
            format!("must be ≥ {lo}"),
        ))
    }
}

pub fn count_at_most(key: &str, v: usize, hi: usize) -> Check {
    if v <= hi {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            v.to_string(),
            format!("must be ≤ {hi}"),
        ))
    }
}

/// The largest magnitude of a material value (see [`MaterialParams::validate`]).
pub const MAX_MATERIAL_MAGNITUDE: f64 = 1e50;

/// The largest λ_A / max(k_D, k_V) that one double-precision tangent resolves.
pub const MAX_STIFFNESS_RATIO: f64 = 1e12;

/// Errors when `v` is beyond [`MAX_MATERIAL_MAGNITUDE`].
fn within_material_magnitude(key: &str, v: f64) -> Check {
    if v.is_finite() && v.abs() > MAX_MATERIAL_MAGNITUDE {
        return Err(ParamError::new(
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

impl MaterialParams {
    /// The `[material]` section's ranges.
    pub fn validate(&self) -> Check {
        let m = self;
        // The energies and the far field's moduli are products of up to six of these
        // values (k ε² l, γ(1 + ε), λ_A (ΔA/A₀)², …): above 1e50 such a product can
        // overflow, and no tissue is described by such a value anyway.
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
        // One tangent holds the cells' area stiffness and the bars': beyond a ratio of
        // 1e12 the bars' part is lost to round-off (and λ_A near f64::MAX overflows the
        // energy).
        let ratio = m.lambda_a / m.k_d.max(m.k_v);
        if ratio > MAX_STIFFNESS_RATIO {
            return Err(ParamError::new(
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
}

impl RemodelParams {
    /// The `[remodel]` section's ranges (its other keys are enumerations).
    pub fn validate(&self) -> Check {
        within_material_magnitude("remodel.delta", self.delta)?;
        at_least("remodel.delta", self.delta, 0.0)?;
        // A fraction of a cell's size: from 1 on, every cell of a regular ring would
        // qualify.
        between(
            "remodel.short_ring_edge",
            self.short_ring_edge,
            0.0,
            1.0,
            true,
        )
    }
}

impl PurseStringParams {
    /// The `[purse_string]` section's ranges.
    pub fn validate(&self) -> Check {
        within_material_magnitude("purse_string.eps_w", self.eps_w)?;
        // As for ε_D and ε_V: ε ≤ −1 would make the rest length infinite or negative.
        above("purse_string.eps_w", self.eps_w, -1.0)?;
        at_least("purse_string.ramp_time", self.ramp_time, 0.0)?;
        at_least("purse_string.relax_rate", self.relax_rate, 0.0)?;
        at_least("purse_string.delay", self.delay, 0.0)?;
        let beta = self.shrink_exponent;
        at_most("purse_string.shrink_exponent", beta, -4.0, 4.0)
    }
}

impl WoundParams {
    /// The `[wound]` section's ranges (whether the circle fits a tissue is the tissue's
    /// question).
    pub fn validate(&self) -> Check {
        let [x, y] = self.centre;
        if !(x.is_finite() && y.is_finite()) {
            return Err(ParamError::new(
                "wound.centre",
                format!("[{}, {}]", render_float(x), render_float(y)),
                "must be finite",
            ));
        }
        above("wound.radius", self.radius, 0.0)
    }
}

impl EffectsParams {
    /// The `[effects]` section's ranges.
    pub fn validate(&self) -> Check {
        at_least("effects.drag", self.drag, 0.0)?;
        above("effects.fluidisation", self.fluidisation, 0.0)?;
        above("effects.fluidisation_length", self.fluidisation_length, 0.0)?;
        // Either sign is meaningful: cells may shrink or grow their target area.
        finite("effects.area_rate", self.area_rate)
    }
}

/// Upper bounds of the Newton tolerances: above them a "converged" step can be far from
/// equilibrium (`solver.abs_tol = 10` leaves the wound where it was).
pub const MAX_REL_TOL: f64 = 1e-3;
pub const MAX_ABS_TOL: f64 = 1e-4;
pub const MAX_INCREMENT_TOL: f64 = 1e-3;
/// Beyond these the counts buy nothing but time (2⁻⁶⁰ of a step).
pub const MAX_ITERATIONS: usize = 1000;
pub const MAX_LINE_SEARCH_STEPS: usize = 60;

impl SolverParams {
    /// The `[solver]` section's ranges.
    pub fn validate(&self) -> Check {
        let s = self;
        at_most("solver.rel_tol", s.rel_tol, 0.0, MAX_REL_TOL)?;
        at_most("solver.abs_tol", s.abs_tol, 0.0, MAX_ABS_TOL)?;
        if s.rel_tol == 0.0 && s.abs_tol == 0.0 {
            return Err(ParamError::new(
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
        count_at_most(
            "solver.remeshes_along",
            s.remeshes_along,
            MAX_REMESHES_ALONG,
        )?;
        // The convexified tangent is a step of the element bound, which only the energy
        // globalisation takes: anywhere else the key would be read and do nothing.
        let bounded = s.globalisation == crate::newton::Globalisation::Energy && s.element_bound;
        if s.convexify && !bounded {
            return Err(ParamError::new(
                "solver.convexify",
                "true",
                "needs solver.globalisation = \"energy\" and solver.element_bound = true \
                 (it changes the element bound's step and nothing else)",
            ));
        }
        above("solver.shift_growth", s.shift_growth, 1.0)
    }
}

/// Upper bound of `solver.remeshes_along`: each is a bisection and a Δt = 0 solve.
pub const MAX_REMESHES_ALONG: usize = 64;
/// Most Δt halvings for one failed step (2⁻³⁰ of Δt).
pub const MAX_DT_CUTS: usize = 30;
/// More release steps than this only repeat the same branch at a higher cost.
pub const MAX_ABLATION_STEPS: usize = 1000;
/// Upper bound of `protocol.topology_rounds`: each round is a Δt = 0 solve.
pub const MAX_TOPOLOGY_ROUNDS: usize = 100;
/// Most steps a phase may take (the default run takes about 1000 in all): a tiny Δt
/// typed by mistake would otherwise run for days.
pub const MAX_STEPS_PER_PHASE: f64 = 1e6;

/// A step may not be longer than the phase it steps through: one recoil step of 240 s
/// takes A/A(t_ab) from 1.0 to 0.19, and the step is otherwise silently cut.
fn step_fits(key: &str, dt: f64, phase_key: &str, phase: f64) -> Check {
    if phase > 0.0 && dt > phase {
        Err(ParamError::new(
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
        Err(ParamError::new(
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

impl ProtocolParams {
    /// The `[protocol]` section's ranges: each duration and step, each step within its
    /// phase and at most [`MAX_STEPS_PER_PHASE`] of them, and the counts.
    pub fn validate(&self) -> Check {
        self.validate_durations()?;
        let p = self;
        let closure = p.t_end - p.recoil_duration;
        let phases = [
            (
                "protocol.precondition_dt",
                p.precondition_dt,
                "protocol.precondition_max",
                p.precondition_max,
            ),
            (
                "protocol.recoil_dt",
                p.recoil_dt,
                "protocol.recoil_duration",
                p.recoil_duration,
            ),
            (
                "protocol.closure_dt",
                p.closure_dt,
                "protocol.t_end − protocol.recoil_duration",
                closure,
            ),
        ];
        for (key, dt, phase_key, phase) in phases {
            step_fits(key, dt, phase_key, phase)?;
        }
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
            return Err(ParamError::new(
                "protocol.ablation_steps",
                "0",
                "must be ≥ 1 (1 releases the cut at once)",
            ));
        }
        for (key, dt, phase_key, phase) in phases {
            steps_bounded(key, dt, phase_key, phase)?;
        }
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

    /// Each duration and step on its own, and t_end after t_c.
    fn validate_durations(&self) -> Check {
        let p = self;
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
            return Err(ParamError::new(
                "protocol.t_end",
                render_float(p.t_end),
                format!(
                    "is shorter than protocol.recoil_duration = {}",
                    render_float(p.recoil_duration)
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The key, value and reason of `r`'s error, or a panic naming `what` if it passed.
    fn refusal(what: &str, r: Check) -> (String, String, String) {
        let e = r.expect_err(what);
        (e.key, e.value, e.reason)
    }

    #[test]
    fn every_section_passes_its_defaults_and_names_a_bad_field_and_value() {
        MaterialParams::default().validate().unwrap();
        RemodelParams::default().validate().unwrap();
        PurseStringParams::default().validate().unwrap();
        WoundParams::default().validate().unwrap();
        EffectsParams::default().validate().unwrap();
        SolverParams::default().validate().unwrap();
        ProtocolParams::default().validate().unwrap();
        // Past 10¹² times the stiffer bar's k (k_V = 2).
        let material = MaterialParams {
            lambda_a: 3e12,
            ..MaterialParams::default()
        };
        let solver = SolverParams {
            rel_tol: 0.0,
            abs_tol: 0.0,
            ..SolverParams::default()
        };
        let recoil = ProtocolParams::default().recoil_duration;
        let protocol = ProtocolParams {
            recoil_dt: recoil * 2.0,
            ..ProtocolParams::default()
        };
        let cases = [
            (
                material.validate(),
                (
                    "material.lambda_a",
                    "3000000000000.0",
                    "times the stiffer bar's k",
                ),
            ),
            (
                RemodelParams {
                    short_ring_edge: 1.0,
                    ..RemodelParams::default()
                }
                .validate(),
                ("remodel.short_ring_edge", "1.0", "must lie in [0.0, 1.0)"),
            ),
            (
                PurseStringParams {
                    eps_w: f64::NAN,
                    ..PurseStringParams::default()
                }
                .validate(),
                ("purse_string.eps_w", "nan", "must be finite"),
            ),
            (
                WoundParams {
                    centre: [0.0, f64::INFINITY],
                    ..WoundParams::default()
                }
                .validate(),
                ("wound.centre", "[0.0, inf]", "must be finite"),
            ),
            (
                EffectsParams {
                    fluidisation: 0.0,
                    ..EffectsParams::default()
                }
                .validate(),
                ("effects.fluidisation", "0.0", "must be > 0.0"),
            ),
            (
                solver.validate(),
                ("solver.abs_tol", "0.0", "no way to converge"),
            ),
            (
                protocol.validate(),
                (
                    "protocol.recoil_dt",
                    &render_float(recoil * 2.0),
                    "longer than its phase",
                ),
            ),
        ];
        for (r, (key, value, reason)) in cases {
            let (k, v, why) = refusal(key, r);
            assert_eq!((k.as_str(), v.as_str()), (key, value));
            assert!(why.contains(reason), "{key}: {why}");
        }
    }

    #[test]
    fn convexify_is_refused_where_the_element_bound_does_not_run() {
        let on = SolverParams {
            convexify: true,
            ..SolverParams::default()
        };
        on.validate().unwrap();
        let (mut unbounded, mut residual) = (on.clone(), on.clone());
        unbounded.element_bound = false;
        residual.globalisation = crate::newton::Globalisation::Residual;
        for off in [unbounded, residual] {
            let (k, v, why) = refusal("solver.convexify", off.validate());
            assert_eq!((k.as_str(), v.as_str()), ("solver.convexify", "true"));
            assert!(why.contains("element_bound"), "{why}");
        }
    }

    #[test]
    fn the_first_field_out_of_range_is_the_one_named() {
        // k_d and k_v both bad: k_d, the first checked, is named; and the message reads
        // as the configuration's (`key = value reason`).
        let m = MaterialParams {
            k_d: -1.0,
            k_v: 0.0,
            ..MaterialParams::default()
        };
        let e = m.validate().unwrap_err();
        assert_eq!(e.to_string(), "material.k_d = -1.0 must be > 0.0");
    }
}
