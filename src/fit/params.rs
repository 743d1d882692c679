//! Fitted parameters: which configuration key, within which bounds, on which scale.
//!
//! The optimiser works on u per parameter, inside the box [u(lo), u(hi)] (bounds are
//! handled by the projected Levenberg–Marquardt of `fit/lm.rs`, so a bound, in particular
//! an effect's exact "off" value, can be reached and kept). u = ln(value) for scale
//! parameters (stiffnesses, rates: only ratios are meaningful), u = value for linear ones,
//! and for an effect's magnitude a logarithm that reaches "off" exactly:
//! value = off ± unit·(e^|u| − 1), so u = 0 is the effect switched off, |u| ≫ 1 is
//! logarithmic in the magnitude, and dvalue/du = unit at the off point (a refit started
//! there has a gradient).

use crate::config::Config;

/// The one fitted quantity that is not a configuration key: the offset τ between the
/// data's t = 0 and the model's ablation, in seconds (model time = data time + τ).
pub const TIME_OFFSET: &str = "time_offset";

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scale {
    Log,
    Linear,
    /// An effect's size: `off` is the exact value at which the effect is absent, `unit`
    /// the magnitude below which the scale is linear rather than logarithmic.
    Magnitude {
        off: f64,
        unit: f64,
    },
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
    /// The finite-difference step in u, if not the scale's ([`Self::fd_step`]).
    pub step: Option<f64>,
}

impl ParamSpec {
    pub fn log(key: &str, lo: f64, hi: f64, meaning: &str) -> Self {
        Self {
            key: key.into(),
            lo,
            hi,
            scale: Scale::Log,
            meaning: meaning.into(),
            step: None,
        }
    }

    pub fn linear(key: &str, lo: f64, hi: f64, meaning: &str) -> Self {
        Self {
            key: key.into(),
            lo,
            hi,
            scale: Scale::Linear,
            meaning: meaning.into(),
            step: None,
        }
    }

    /// An effect's magnitude in [lo, hi] with its exact "off" value inside (usually at
    /// `lo`).
    pub fn magnitude(key: &str, off: f64, unit: f64, lo: f64, hi: f64, meaning: &str) -> Self {
        Self {
            key: key.into(),
            lo,
            hi,
            scale: Scale::Magnitude { off, unit },
            meaning: meaning.into(),
            step: None,
        }
    }

    /// The same parameter with the finite-difference step `h` in u.
    pub fn with_step(self, h: f64) -> Self {
        debug_assert!(h > 0.0 && h.is_finite(), "a difference step of {h}");
        Self {
            step: Some(h),
            ..self
        }
    }

    pub fn is_offset(&self) -> bool {
        self.key == TIME_OFFSET
    }

    /// The box of u.
    pub fn u_bounds(&self) -> (f64, f64) {
        (self.to_u(self.lo), self.to_u(self.hi))
    }

    /// The scale on which the optimiser moves and the report's sensitivities and
    /// uncertainties are given.
    pub fn to_u(&self, value: f64) -> f64 {
        match self.scale {
            Scale::Log => value.max(f64::MIN_POSITIVE).ln(),
            Scale::Linear => value,
            Scale::Magnitude { off, unit } => {
                let d = value - off;
                d.signum() * (d.abs() / unit).ln_1p()
            }
        }
    }

    pub fn from_u(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Log => u.exp(),
            Scale::Linear => u,
            Scale::Magnitude { off, unit } => {
                if u == 0.0 {
                    // Exactly off, whatever rounding exp_m1 would give.
                    off
                } else {
                    off + u.signum() * unit * u.abs().exp_m1()
                }
            }
        }
    }

    /// The finite-difference step in u: 2 % of the value for a scale parameter, 2 % of
    /// the range for a linear one, 0.1 for a magnitude (10 % of the unit at off), unless
    /// [`Self::with_step`] set another.
    pub fn fd_step(&self) -> f64 {
        if let Some(h) = self.step {
            return h;
        }
        match self.scale {
            Scale::Log => 0.02,
            Scale::Linear => {
                let (a, b) = self.u_bounds();
                0.02 * (b - a)
            }
            Scale::Magnitude { .. } => 0.1,
        }
    }

    /// The value that switches an effect off: its magnitude's `off`, else 0 for a
    /// linear parameter whose range contains it, else the lower bound.
    pub fn off_value(&self) -> f64 {
        match self.scale {
            Scale::Magnitude { off, .. } => off,
            Scale::Linear if self.lo <= 0.0 && self.hi >= 0.0 => 0.0,
            _ => self.lo,
        }
    }

    /// The value in `config`, or 0 for the offset.
    pub fn read(&self, config: &Config) -> Option<f64> {
        if self.is_offset() {
            return Some(0.0);
        }
        let v = toml::Value::try_from(config).ok()?;
        let (section, field) = crate::config::current_key(&self.key).split_once('.')?;
        let x = v.get(section)?.get(field)?;
        x.as_float().or_else(|| x.as_integer().map(|i| i as f64))
    }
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
            "purse_string.eps_w",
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
    fn u_round_trips_inside_the_bounds() {
        for s in [
            ParamSpec::log("material.k_v", 0.2, 20.0, ""),
            ParamSpec::linear("effects.x", -1e-3, 1e-3, ""),
            ParamSpec::magnitude("effects.area_rate", 0.0, 1e-5, -3e-4, 3e-4, ""),
            ParamSpec::magnitude("effects.fluidisation", 1.0, 0.05, 1.0, 100.0, ""),
        ] {
            for v in [
                0.99 * s.lo + 0.01 * s.hi,
                0.5 * (s.lo + s.hi),
                0.01 * s.lo + 0.99 * s.hi,
            ] {
                let back = s.from_u(s.to_u(v));
                assert!((back - v).abs() <= 1e-9 * v.abs().max(1e-12), "{v} {back}");
            }
        }
    }

    #[test]
    fn a_magnitude_is_exactly_off_at_zero_and_smooth_through_it() {
        let s = ParamSpec::magnitude("effects.area_rate", 0.0, 1e-5, -3e-4, 3e-4, "");
        assert_eq!(s.from_u(0.0), s.off_value());
        assert_eq!(s.to_u(s.off_value()), 0.0);
        // dvalue/du = unit from both sides.
        let h = 1e-7;
        let right = (s.from_u(h) - s.from_u(0.0)) / h;
        let left = (s.from_u(0.0) - s.from_u(-h)) / h;
        assert!((right / 1e-5 - 1.0).abs() < 1e-5 && (left / 1e-5 - 1.0).abs() < 1e-5);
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
