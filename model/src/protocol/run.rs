//! The whole protocol over a built tissue, from preconditioning to closure, as the
//! `epimech` program runs it, and where such a run stands ([`Progress`]), to go on from.

use super::stall::StallWatch;
use super::steps::cancelled;
use super::{Observer, Phase, Protocol, ProtocolError};
use crate::elements::Vector2;
use crate::ModelError;
use std::sync::atomic::AtomicBool;

/// Where a run of the protocol stands between two steps: with the tissue and the
/// summary, everything [`Protocol::run_from`] needs to go on as if it had not stopped.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Progress {
    /// Preconditioning, `t` seconds after it began; `settled_from` is when every strain
    /// first came within the tolerance, if it has.
    Precondition { t: f64, settled_from: Option<f64> },
    /// Recoil and closure, `t` seconds after ablation, with the rows the stall watch holds;
    /// `rim_watch`: the run ends open when the wound meets the far-field rim (it did not
    /// at ablation).
    Schedule {
        t: f64,
        stall: StallWatch,
        rim_watch: bool,
    },
}

impl Progress {
    /// The start of a run.
    pub fn start() -> Self {
        Progress::Precondition {
            t: 0.0,
            settled_from: None,
        }
    }
}

impl Protocol {
    /// Runs the protocol, passing every step to `observer`; the outcome is in
    /// [`Protocol::summary`]. Stops early (with `completed = false` and the reason) when
    /// `cancel` is set or a step cannot converge even after Δt cuts; everything computed
    /// until then has been passed on. An observer's failure, and a wound that the
    /// preconditioned tissue cannot take, are errors.
    pub fn run(
        &mut self,
        observer: &mut dyn Observer,
        cancel: &AtomicBool,
    ) -> Result<(), ProtocolError> {
        self.run_from(&mut Progress::start(), observer, cancel)
    }

    /// [`Protocol::run`] from `progress`, which it keeps up to date: after a stop by
    /// `cancel` it is where the run stood, and `run_from` with it (and the summary as it
    /// was) goes on with the next step.
    pub fn run_from(
        &mut self,
        progress: &mut Progress,
        observer: &mut dyn Observer,
        cancel: &AtomicBool,
    ) -> Result<(), ProtocolError> {
        self.summary.stop_reason.clear();
        match self.run_phases(progress, observer, cancel) {
            Ok(()) => {}
            Err(ProtocolError::Model(e)) => {
                self.summary.stop_reason = format!("stopped: {e}");
            }
            Err(ProtocolError::NonFinite(e)) => {
                self.summary.stop_reason = format!("stopped: {e}");
            }
            Err(e) => return Err(e),
        }
        self.summary.n_remodel = self.tissue.n_remodel;
        Ok(())
    }

    /// Preconditioning, ablation and its elastic response, then recoil and closure, from
    /// `progress`.
    fn run_phases(
        &mut self,
        progress: &mut Progress,
        obs: &mut dyn Observer,
        cancel: &AtomicBool,
    ) -> Result<(), ProtocolError> {
        if let Progress::Precondition { t, settled_from } = progress {
            let outcome = self.precondition_from(obs, cancel, t, settled_from);
            self.summary.precondition_time_s = *t;
            outcome?;
            if !self.summary.stop_reason.is_empty() {
                return Ok(());
            }
            self.open_the_wound(obs)?;
            *progress = Progress::Schedule {
                t: 0.0,
                stall: StallWatch::default(),
                rim_watch: self.tissue.params.boundary.outer == crate::OuterBoundary::FarField
                    && !self.tissue.wound_meets_rim(),
            };
        }
        match progress {
            Progress::Schedule {
                t,
                stall,
                rim_watch,
            } => self.recoil_and_closure(t, stall, *rim_watch, obs, cancel),
            Progress::Precondition { .. } => Ok(()),
        }
    }

    /// The energies before ablation, the ablation and its instantaneous elastic response
    /// (Δt = 0): the first frame after ablation, to which the measured series is
    /// normalised.
    fn open_the_wound(&mut self, obs: &mut dyn Observer) -> Result<(), ProtocolError> {
        self.summary.energy_elastic_before_ablation = self.tissue.energies()?.0;
        self.summary.wound_region_radius = self.wound_region().1;
        self.summary.energy_elastic_region_before_ablation = self.wound_region_energy()?;
        self.ablate_configured()?;
        let s = self.elastic_response()?;
        let rec = self.record(0.0, Phase::Recoil, s.newton_iterations, s.residual, 0.0)?;
        self.summary.peak_energy_elastic = rec.energy_elastic;
        self.track_energies(&rec)?;
        obs.record(&rec, &self.tissue)
            .map_err(ProtocolError::Observer)
    }

    /// The scheduled steps after ablation from `t` until the wound closes, stalls open,
    /// meets the far-field rim (with `rim_watch`) or `t_end` is reached.
    fn recoil_and_closure(
        &mut self,
        t: &mut f64,
        stall: &mut StallWatch,
        rim_watch: bool,
        obs: &mut dyn Observer,
        cancel: &AtomicBool,
    ) -> Result<(), ProtocolError> {
        while *t < self.setup.schedule.t_end - 1e-9 {
            if cancelled(cancel, &mut self.summary) {
                return Ok(());
            }
            let step = self.scheduled_step(*t)?;
            let rec = &step.record;
            *t = rec.time_s;
            self.track_energies(rec)?;
            obs.record(rec, &self.tissue)
                .map_err(ProtocolError::Observer)?;
            let closed_by = self.closed_by(&step);
            let pc = &self.setup.schedule;
            // A wound at rest before its purse string starts has not stalled: the stall
            // watch starts with the purse string.
            let pulling = rec.time_s > self.purse_onset() + 1e-9;
            if step.phase == Phase::Closure && closed_by.is_none() && pulling {
                let a = self.area_over_opened(rec);
                if let Some(reason) = stall.stalled(rec, a, pc.stall_window, pc.stall_tolerance) {
                    self.summary.completed = true;
                    self.summary.stop_reason = reason;
                    return Ok(());
                }
            }
            if rim_watch && closed_by.is_none() && self.tissue.wound_meets_rim() {
                self.summary.completed = true;
                self.summary.stop_reason = format!(
                    "open: the wound reached the patch's rim at t = {t} s (A/A(t_ab) = {:.4}): \
                     a cell-centre triangle now joins the wound edge to the outer edge, so no \
                     intact tissue is left between the wound and the far field, which stands \
                     for intact tissue beyond the rim; a patch with more tissue.rings lets it \
                     open further",
                    self.area_over_opened(rec)
                );
                return Ok(());
            }
            if let Some(c) = closed_by {
                let s = &mut self.summary;
                s.closed = true;
                s.closure_time_s = Some(*t);
                s.closure_criterion = Some(c);
                s.completed = true;
                s.stop_reason = "closed".into();
                return Ok(());
            }
        }
        self.summary.completed = true;
        self.summary.stop_reason = format!(
            "reached t_end = {} s without closure",
            self.setup.schedule.t_end
        );
        Ok(())
    }

    /// The configured wound on the preconditioned tissue. It was tried on the initial
    /// tissue; preconditioning may have moved a centre across the circle, so a wound the
    /// preconditioned tissue cannot take is [`ProtocolError::PreconditionedWound`] (the
    /// host reports it as an error of the wound's parameters), not a model failure.
    fn ablate_configured(&mut self) -> Result<usize, ProtocolError> {
        let w = &self.setup.wound;
        let centre = Vector2::new(w.centre[0], w.centre[1]);
        let radius = w.radius;
        self.ablate(centre, radius).map_err(|e| match e {
            e @ ModelError::Wound { .. } => ProtocolError::PreconditionedWound(e),
            e => ProtocolError::Model(e),
        })
    }
}
