//! Fitting the model to a measured wound-area series, and the data loop that asks which
//! missing effect explains what the fit leaves (docs/DATA_LOOP.md).
//!
//! - [`observation`]: simulated A(t)/A(t_ab) at the data's frames, time offset, noise;
//! - [`params`]: fitted parameters, bounds and scales;
//! - [`lm`]: projected Levenberg–Marquardt in a box, space-filling starts;
//! - [`optimise`]: the objective over simulations, its cache, multi-start fits;
//! - [`residual`]: errors per phase, structure of the residual, identifiability;
//! - [`candidates`]: the library of effects;
//! - [`bootstrap`]: the decision threshold, calibrated under the fitted base model;
//! - [`detection`]: the smallest magnitude of each effect the series could show;
//! - [`selection`]: the loop;
//! - [`verdict`]: what the loop concludes from its fits;
//! - [`power`]: the rates of its verdicts at a design, from one noise-free run;
//! - [`progress`]: what a running loop reports (stage, simulations, best χ²).

pub mod bootstrap;
pub mod candidates;
pub mod detection;
pub mod lm;
pub mod observation;
pub mod optimise;
pub mod params;
pub mod power;
pub mod progress;
pub mod residual;
pub mod selection;
pub mod verdict;

pub use bootstrap::{calibrate, Calibration};
pub use candidates::{
    library, purse_delay, purse_delay_ramp, purse_delay_relax, purse_shrink, shipped_library,
    Candidate,
};
pub use detection::{detection_limits, Detection, SideLimit};
pub use lm::LmOptions;
pub use observation::{simulate, NoiseModel, Trajectory, INTERRUPT};
pub use optimise::{evaluate, fit, FitOptions, FitResult, Objective, SimCache};
pub use params::{base_params, offset_param, ParamSpec, Scale, TIME_OFFSET};
pub use power::{verdict_rates, verdict_rates_under, VerdictRates};
pub use residual::{analyse, describe, identifiability, Identifiability, ResidualStats, PHASES};
pub use selection::{
    diagnose, fit_base, fit_candidate, fit_config, Diagnosis, LoopOptions, ModelFit, Verdict,
};
