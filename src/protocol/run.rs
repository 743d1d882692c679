//! The whole wound protocol of a configuration, from the initial tissue to closure, as the
//! CLI runs it.

use super::stall::StallWatch;
use super::steps::cancelled;
use super::{
    check_wound_interruptible, initial_mesh_interruptible, params, Observer, Phase, Protocol,
    RunError, Summary,
};
use crate::config::Config;
use crate::elements::Vector2;
use crate::model::{ModelError, Tissue};
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs the protocol of `config`, passing every step to `observer`. Stops early (with
/// `completed = false` and the reason) when `cancel` is set or a step cannot converge even
/// after Δt cuts; everything computed until then has been passed on.
pub fn run(
    config: &Config,
    observer: &mut dyn Observer,
    cancel: &AtomicBool,
) -> Result<Summary, RunError> {
    let Some(tissue) = build(config, cancel)? else {
        return Ok(Summary {
            stop_reason: "interrupted".into(),
            ..Summary::default()
        });
    };
    let mut p = Protocol::new(config.clone(), tissue);
    match run_phases(&mut p, observer, cancel) {
        Ok(()) => {}
        Err(RunError::Model(e)) => {
            p.summary.stop_reason = format!("stopped: {e}");
        }
        Err(e @ RunError::NonFinite { .. }) => {
            p.summary.stop_reason = format!("stopped: {e}");
        }
        Err(e) => return Err(e),
    }
    p.summary.n_remodel = p.tissue.n_remodel;
    Ok(p.summary)
}

/// The initial tissue with the wound tried on it, or `None` once `cancel` is set: building
/// a large tissue takes long too, so Ctrl-C is polled between the stages and, within the
/// trial ablation's tissue and the run's, once per cell.
fn build(config: &Config, cancel: &AtomicBool) -> Result<Option<Tissue>, RunError> {
    let interrupted = || cancel.load(Ordering::Relaxed);
    let stages = || {
        let (centres, tri) = initial_mesh_interruptible(config, cancel)?;
        check_wound_interruptible(config, &centres, &tri, cancel)?;
        if interrupted() {
            return Err(ModelError::Interrupted.into());
        }
        Ok(Tissue::new_interruptible(
            params(config),
            centres,
            tri,
            &interrupted,
        )?)
    };
    match stages() {
        Ok(t) => Ok(Some(t)),
        Err(RunError::Model(ModelError::Interrupted)) => Ok(None),
        Err(e) => Err(e),
    }
}

/// Preconditioning, ablation and its elastic response, then recoil and closure.
fn run_phases(
    p: &mut Protocol,
    obs: &mut dyn Observer,
    cancel: &AtomicBool,
) -> Result<(), RunError> {
    let mut t = 0.0;
    let outcome = p.precondition(obs, cancel, &mut t);
    p.summary.precondition_time_s = t;
    outcome?;
    if !p.summary.stop_reason.is_empty() {
        return Ok(());
    }
    p.summary.energy_elastic_before_ablation = p.tissue.energies()?.0;
    p.summary.wound_region_radius = p.wound_region().1;
    p.summary.energy_elastic_region_before_ablation = p.wound_region_energy()?;
    ablate(p)?;
    // The instantaneous elastic response (Δt = 0): the first frame after ablation, to
    // which the measured series is normalised.
    let s = p.elastic_response()?;
    let rec = p.record(0.0, Phase::Recoil, s.newton_iterations, s.residual, 0.0)?;
    p.summary.peak_energy_elastic = rec.energy_elastic;
    p.track_energies(&rec)?;
    obs.record(&rec, &p.tissue).map_err(RunError::Observer)?;
    let mut t = 0.0;
    let mut stall = StallWatch::default();
    let rim_watch = p.config.boundary.outer == crate::model::OuterBoundary::FarField
        && !p.tissue.wound_meets_rim();
    while t < p.config.protocol.t_end - 1e-9 {
        if cancelled(cancel, &mut p.summary) {
            return Ok(());
        }
        let step = p.scheduled_step(t)?;
        let rec = &step.record;
        t = rec.time_s;
        p.track_energies(rec)?;
        obs.record(rec, &p.tissue).map_err(RunError::Observer)?;
        let closed_by = p.closed_by(&step);
        let pc = &p.config.protocol;
        if step.phase == Phase::Closure && closed_by.is_none() {
            if let Some(reason) = stall.stalled(rec, pc.stall_window, pc.stall_tolerance) {
                p.summary.completed = true;
                p.summary.stop_reason = reason;
                return Ok(());
            }
        }
        if rim_watch && closed_by.is_none() && p.tissue.wound_meets_rim() {
            p.summary.completed = true;
            p.summary.stop_reason = format!(
                "open: the wound reached the patch's rim at t = {t} s (A/A(t_ab) = {:.4}): a \
                 cell-centre triangle now joins the wound edge to the outer edge, so no \
                 intact tissue is left between the wound and the far field, which stands for \
                 intact tissue beyond the rim; a patch with more tissue.rings lets it open \
                 further",
                rec.wound_area_rel
            );
            return Ok(());
        }
        if let Some(c) = closed_by {
            let s = &mut p.summary;
            s.closed = true;
            s.closure_time_s = Some(t);
            s.closure_criterion = Some(c);
            s.completed = true;
            s.stop_reason = "closed".into();
            return Ok(());
        }
    }
    p.summary.completed = true;
    p.summary.stop_reason = format!(
        "reached t_end = {} s without closure",
        p.config.protocol.t_end
    );
    Ok(())
}

/// The configured wound on the preconditioned tissue. It was tried on the initial tissue;
/// preconditioning may have moved a centre across the circle, so a wound the
/// preconditioned tissue cannot take is refused as a configuration error naming `wound`,
/// like the first check, not a model failure.
fn ablate(p: &mut Protocol) -> Result<usize, RunError> {
    let w = p.config.wound.clone();
    p.ablate(Vector2::new(w.centre[0], w.centre[1]), w.radius)
        .map_err(|e| match e {
            e @ ModelError::Wound { .. } => RunError::Config(
                crate::config::ConfigError::invalid_wound(&w, "preconditioned", e.to_string()),
            ),
            e => RunError::Model(e),
        })
}
