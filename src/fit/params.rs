//! Fitted parameters: which configuration key, within which bounds, on which scale.
//!
//! The optimiser works on an unbounded variable z per parameter. The physical value is
//! reached through u = u_lo + (u_hi − u_lo)·σ(z), with u = ln(value) for scale parameters
//! (stiffnesses, rates, times: only ratios are meaningful) and u = value otherwise. The
//! logistic keeps every trial inside its bounds without clamping, which would give a
//! flat, zero Jacobian column at the bound and stall Levenberg–Marquardt there.

use crate::config::Config;

/// The one fitted quantity that is not a configuration key: the offset τ between the
/// data's t = 0 and the model's ablation, in seconds (model time = data time + τ).
pub const TIME_OFFSET: &str = "time_offset";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Log,
    Linear,
}

/// One fitted parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Dotted configuration key (`material.k_v`) or [`TIME_OFFSET`].
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
    /// What a value of this parameter means, for the report.
    pub meaning: String,
}

impl ParamSpec {
    pub fn log(key: &str, lo: f64, hi: f64, meaning: &str) -> Self {
        Self {
            key: key.into(),
            lo,
            hi,
            scale: Scale::Log,
            meaning: meaning.into(),
        }
    }

    pub fn linear(key: &str, lo: f64, hi: f64, meaning: &str) -> Self {
        Self {
            key: key.into(),
            lo,
            hi,
            scale: Scale::Linear,
            meaning: meaning.into(),
        }
    }

    pub fn is_offset(&self) -> bool {
        self.key == TIME_OFFSET
    }

    fn u_bounds(&self) -> (f64, f64) {
        match self.scale {
            Scale::Log => (self.lo.ln(), self.hi.ln()),
            Scale::Linear => (self.lo, self.hi),
        }
    }

    /// The scale on which the report's sensitivities and uncertainties are given.
    pub fn to_u(&self, value: f64) -> f64 {
        match self.scale {
            Scale::Log => value.max(f64::MIN_POSITIVE).ln(),
            Scale::Linear => value,
        }
    }

    pub fn from_z(&self, z: f64) -> f64 {
        let (a, b) = self.u_bounds();
        let u = a + (b - a) * logistic(z);
        match self.scale {
            Scale::Log => u.exp(),
            Scale::Linear => u,
        }
    }

    /// Inverse of [`ParamSpec::from_z`]; values at or beyond a bound are pulled just
    /// inside so that the start is finite.
    pub fn to_z(&self, value: f64) -> f64 {
        let (a, b) = self.u_bounds();
        let s = ((self.to_u(value) - a) / (b - a)).clamp(1e-4, 1.0 - 1e-4);
        (s / (1.0 - s)).ln()
    }

    /// du/dz at z, to turn a Jacobian in z into one in u.
    pub fn du_dz(&self, z: f64) -> f64 {
        let (a, b) = self.u_bounds();
        let s = logistic(z);
        (b - a) * s * (1.0 - s)
    }

    /// A finite-difference step in z that is a fixed step in u: 5 % of the value for a
    /// scale parameter (large enough to smooth over the discrete intercalation events
    /// that make A(t) piecewise), 2 % of the range otherwise.
    pub fn fd_step(&self, z: f64) -> f64 {
        let (a, b) = self.u_bounds();
        let hu = match self.scale {
            Scale::Log => 0.05,
            Scale::Linear => 0.02 * (b - a),
        };
        let h = hu / self.du_dz(z).max(1e-12);
        // Far in the logistic's tail a fixed step in u would need a huge step in z.
        h.min(1.0)
    }

    /// The value that switches an effect off: 0 for a linear parameter whose range
    /// contains it, else the lower bound (a factor of 1, a rate or time of ~0).
    pub fn off_value(&self) -> f64 {
        if self.scale == Scale::Linear && self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            self.lo
        }
    }

    /// The value in `config`, or 0 for the offset.
    pub fn read(&self, config: &Config) -> Option<f64> {
        if self.is_offset() {
            return Some(0.0);
        }
        let v = toml::Value::try_from(config).ok()?;
        let (section, field) = self.key.split_once('.')?;
        let x = v.get(section)?.get(field)?;
        x.as_float().or_else(|| x.as_integer().map(|i| i as f64))
    }
}

fn logistic(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// `config` with the non-offset parameters set; an inadmissible combination is an error
/// that the fit treats like a failed simulation.
pub fn apply(config: &Config, specs: &[ParamSpec], values: &[f64]) -> Result<Config, String> {
    let assignments: Vec<(String, toml::Value)> = specs
        .iter()
        .zip(values)
        .filter(|(s, _)| !s.is_offset())
        .map(|(s, &v)| (s.key.clone(), toml::Value::Float(v)))
        .collect();
    if assignments.is_empty() {
        return Ok(config.clone());
    }
    config.with_values(&assignments).map_err(|e| e.to_string())
}

/// The base parameters fitted by default. Appendix C: recoil informs (k, γ)_D and
/// (k, γ)_V, closure ε_w^c with (γ_D, γ_V). ε_D and ε_V set the pre-stress and with it
/// the tissue's homeostatic state; the paper fixes them from the closure trend only when
/// the rest is not unique, so they stay at Table 1. δ acts through discrete
/// intercalation events, which give a residual that is piecewise constant in δ: a
/// finite-difference Jacobian cannot see it, so it stays fixed too.
pub fn base_params(fit_offset: bool) -> Vec<ParamSpec> {
    let mut p = vec![
        ParamSpec::log(
            "material.k_d",
            0.02,
            2.0,
            "stiffness of the cell-centre (cytoplasm) network",
        ),
        ParamSpec::log(
            "material.k_v",
            0.2,
            20.0,
            "stiffness of the vertex (junction) network",
        ),
        ParamSpec::log(
            "material.gamma_d",
            1e-4,
            1e-2,
            "remodelling rate of the cell-centre network [1/s]",
        ),
        ParamSpec::log(
            "material.gamma_v",
            4e-4,
            4e-2,
            "remodelling rate of the vertex network [1/s]",
        ),
        ParamSpec::log(
            "material.eps_w",
            1.02,
            4.0,
            "purse-string contractility of the wound edge",
        ),
    ];
    if fit_offset {
        p.push(offset_param());
    }
    p
}

/// The ablation-time nuisance parameter, ±3 min (one frame, data README).
pub fn offset_param() -> ParamSpec {
    ParamSpec::linear(
        TIME_OFFSET,
        -180.0,
        180.0,
        "model time minus data time at the same frame [s]",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_round_trips_inside_the_bounds() {
        for s in [
            ParamSpec::log("material.k_v", 0.2, 20.0, ""),
            ParamSpec::linear("effects.area_rate", -1e-3, 1e-3, ""),
        ] {
            for v in [
                0.99 * s.lo + 0.01 * s.hi,
                0.5 * (s.lo + s.hi),
                0.01 * s.lo + 0.99 * s.hi,
            ] {
                let back = s.from_z(s.to_z(v));
                assert!((back - v).abs() <= 1e-9 * v.abs().max(1e-12), "{v} {back}");
            }
            assert!(s.from_z(50.0) <= s.hi && s.from_z(-50.0) >= s.lo);
        }
    }

    #[test]
    fn reads_config_values() {
        let c = Config::default();
        let s = ParamSpec::log("material.k_v", 0.2, 20.0, "");
        assert_eq!(s.read(&c), Some(c.material.k_v));
        let d = apply(&c, &[s], &[3.0]).unwrap();
        assert_eq!(d.material.k_v, 3.0);
    }
}
