//! One row of the protocol's time series, as the protocol computes it and
//! `timeseries.csv` stores it.

/// One accepted time step.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    pub time_s: f64,
    pub phase: String,
    pub wound_area: f64,
    /// Wound area over the area just after ablation.
    pub wound_area_rel: f64,
    pub energy_total: f64,
    pub energy_elastic: f64,
    pub energy_area: f64,
    /// Topology changes (flips, intercalations, the closure) so far in the run.
    pub n_remodel: usize,
    pub newton_iterations: usize,
    pub residual_norm: f64,
    pub dt_s: f64,
    /// Largest relative change of a cell area in this step.
    pub max_area_change: f64,
}
