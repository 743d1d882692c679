//! The protocol's pieces over one tissue: preconditioning, ablation with its elastic
//! response, and one step of the recoil–closure schedule. [`Protocol::run`] and the
//! Python `Session` both drive them, so that the two cannot drift apart.

use super::{
    EdgeCytoplasm, NonFinite, Normalisation, Observer, Phase, ProtocolError, ProtocolSetup,
    StepRecord, Summary,
};
use crate::elements::Vector2;
use crate::linsolve::{unknown_coordinates, LinearSolver};
use crate::stepping::StepOptions;
use crate::{ModelError, RemodelReport, ShrinkReference, StepReport, Tissue};
use std::sync::atomic::{AtomicBool, Ordering};

/// Cell sizes beyond the ablated circle that count as the wound region of the energy
/// figures (the Conclusions compare the energy "of the tissue" at three instants).
pub const WOUND_REGION_RINGS: f64 = 3.0;

/// A tissue under the wound protocol, with the run's counts. A clone is the protocol in
/// its state, apart from it: stepped as the original is, it gives the same rows to the bit
/// (`model/tests/protocol.rs`); the Python `Session`'s copies are clones.
#[derive(Clone)]
pub struct Protocol {
    /// The schedule, the wound and the Newton controls the protocol reads (the effects
    /// are the tissue's: `tissue.params.effects`).
    pub setup: ProtocolSetup,
    pub tissue: Tissue,
    linear: LinearSolver,
    options: StepOptions,
    /// Counts and figures so far; `wound_area_at_ablation` (A(t_ab)) normalises A(t).
    pub summary: Summary,
}

/// One step of the recoil–closure schedule, as [`Protocol::scheduled_step`] took it.
pub struct ProtocolStep {
    pub phase: Phase,
    /// The row of the step (time at its end).
    pub record: StepRecord,
    /// The topology changes after the step (closure phase only).
    pub remodel: Option<RemodelReport>,
}

/// Whether `cancel` is set; if so, the summary says the run was interrupted.
pub(super) fn cancelled(cancel: &AtomicBool, s: &mut Summary) -> bool {
    let c = cancel.load(Ordering::Relaxed);
    if c {
        s.stop_reason = "interrupted".into();
    }
    c
}

impl Protocol {
    /// The protocol of `setup` over `tissue`, with the step options of `setup.solver` and
    /// `setup.schedule` for the tissue's material and cell size.
    pub fn new(setup: ProtocolSetup, tissue: Tissue) -> Self {
        let p = &tissue.params;
        let linear = setup.solver.linear_solver();
        Self {
            options: setup.solver.step_options(
                &p.material,
                p.cell_size,
                setup.schedule.max_dt_cuts,
            ),
            summary: Summary {
                cells: tissue.centres.len(),
                ..Summary::default()
            },
            setup,
            tissue,
            linear,
        }
    }

    /// One step of `dt` from `time` (Δt cut up to `protocol.max_dt_cuts` times), counted
    /// in the summary.
    pub fn step(&mut self, time: f64, dt: f64) -> Result<StepReport, ProtocolError> {
        self.set_coordinates();
        let r = self
            .tissue
            .step(time, dt, &self.options, &mut self.linear)?;
        self.count(&r);
        Ok(r)
    }

    /// Under `solver.ordering` = "nested-dissection", the unknowns' positions at the start
    /// of the step, which the linear solver orders a new pattern by. A topology change
    /// within the step (flips along a response) keeps the unknowns and their numbering,
    /// so it is ordered by these positions, a few hundredths of a cell off; one that
    /// changes their number leaves that pattern to minimum degree (counted in
    /// `ordering_fallbacks`).
    fn set_coordinates(&mut self) {
        if self.linear.ordering == crate::linsolve::Ordering::NestedDissection {
            let s = &self.tissue.system;
            self.linear.coordinates = unknown_coordinates(s.assembler.dofs(), &s.x);
        }
    }

    /// The linear solver of the steps, with its settings and counts.
    pub fn linear_solver(&self) -> &LinearSolver {
        &self.linear
    }

    /// Adds a step (or the opening at ablation) to the summary's counts.
    fn count(&mut self, r: &StepReport) {
        self.summary.steps += 1;
        self.summary.newton_iterations += r.newton_iterations;
        self.summary.remeshes_along += r.remeshes_along;
        self.summary.max_area_change = self
            .summary
            .max_area_change
            .max(self.tissue.max_area_change());
    }

    /// The row of the current state; a quantity that is not finite is an error.
    pub fn record(
        &self,
        time: f64,
        phase: Phase,
        iters: usize,
        res: f64,
        dt: f64,
    ) -> Result<StepRecord, ProtocolError> {
        let (we, wa) = self.tissue.energies()?;
        let a = self.tissue.wound_area();
        let max_area_change = self.tissue.max_area_change();
        let reference = self.summary.wound_area_reference;
        let rel = if reference > 0.0 {
            a / reference
        } else {
            f64::NAN
        };
        let mut checked = vec![
            ("energy_elastic", we),
            ("energy_area", wa),
            ("residual_norm", res),
            ("wound_area", a),
            ("max_area_change", max_area_change),
        ];
        // Before ablation there is no wound to normalise by: NaN there means "none".
        if phase != Phase::Precondition {
            checked.push(("wound_area_rel", rel));
        }
        if let Some(&(quantity, value)) = checked.iter().find(|(_, v)| !v.is_finite()) {
            return Err(ProtocolError::NonFinite(NonFinite {
                quantity,
                value,
                time_s: time,
                phase: phase.name(),
            }));
        }
        Ok(StepRecord {
            time_s: time,
            phase: phase.name().to_owned(),
            wound_area: a,
            wound_area_rel: rel,
            energy_total: we + wa,
            energy_elastic: we,
            energy_area: wa,
            n_remodel: self.tissue.n_remodel,
            newton_iterations: iters,
            residual_norm: res,
            dt_s: dt,
            max_area_change,
        })
    }

    /// Steps of precondition_dt until every strain is within the tolerance of its
    /// contractility, then one relaxation time of the vertex network at the recoil step, so
    /// that ablation starts from a state that is steady at the Δt used after it. `t` is the
    /// time reached (since preconditioning began); the summary holds the outcome.
    pub fn precondition(
        &mut self,
        obs: &mut dyn Observer,
        cancel: &AtomicBool,
        t: &mut f64,
    ) -> Result<(), ProtocolError> {
        self.precondition_from(obs, cancel, t, &mut None)
    }

    /// The topology rules applied to the tissue as built, before its first step, until
    /// none is due (at most `protocol.topology_rounds` rounds): a tissue read from a
    /// segmented image can start with a free-edge cell whose side is far below Eq (3)'s
    /// threshold (a corner cell of 0.007 l/P), whose few short arc bars leave the first
    /// step without a minimum nearby (docs/ROBUSTNESS.md, session 8). A lattice needs no
    /// change, so nothing happens there.
    fn conform_initial_topology(&mut self) -> Result<(), ProtocolError> {
        for _ in 0..self.setup.schedule.topology_rounds {
            if self.tissue.remodel()?.changes() == 0 {
                break;
            }
        }
        Ok(())
    }

    /// [`Protocol::precondition`] from time `t`, the strains within the tolerance since
    /// `settled_from` (if they were): how an interrupted preconditioning goes on.
    pub(super) fn precondition_from(
        &mut self,
        obs: &mut dyn Observer,
        cancel: &AtomicBool,
        t: &mut f64,
        settled_from: &mut Option<f64>,
    ) -> Result<(), ProtocolError> {
        let p = self.setup.schedule.clone();
        let settle = 1.0 / self.tissue.params.material.gamma_v.max(1e-12);
        self.summary.precondition_converged = false;
        if *t == 0.0 {
            self.conform_initial_topology()?;
        }
        while *t < p.precondition_max {
            if cancelled(cancel, &mut self.summary) {
                break;
            }
            let dt = if settled_from.is_some() {
                p.recoil_dt
            } else {
                p.precondition_dt
            };
            let s = self.step(*t, dt)?;
            *t += dt;
            // The connectivity follows the GDT at every step (Fig 1), also before ablation.
            self.tissue.remodel()?;
            let rec = self.record(*t, Phase::Precondition, s.newton_iterations, s.residual, dt)?;
            obs.record(&rec, &self.tissue)
                .map_err(ProtocolError::Observer)?;
            let dev = self.tissue.max_strain_deviation();
            self.summary.precondition_strain_deviation = dev;
            match *settled_from {
                None if dev <= p.precondition_strain_tol => *settled_from = Some(*t),
                // Steady for the recoil Δt too: on a disordered tissue the switch of Δt
                // moves the steady state (docs/MODEL.md §2), and the strains need longer
                // than one relaxation time to come back within the tolerance.
                Some(t0) if *t - t0 >= settle && dev <= p.precondition_strain_tol => {
                    self.summary.precondition_converged = true;
                    break;
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Removes the cells whose centres lie in the circle; returns how many. The summary
    /// keeps their own area (`protocol.normalisation`). With `wound.edge_cytoplasm =
    /// "stress_free"` the wound-edge cells' nodal bars are then set stress-free; with
    /// "relaxed_contractility" their bars to cells off the edge get ε_c = 0 from now on.
    pub fn ablate(&mut self, centre: Vector2<f64>, radius: f64) -> Result<usize, ModelError> {
        // The current positions, which `Tissue::ablate` syncs before it picks the cells
        // (`centres` may be those of the last remodel).
        let t = &self.tissue;
        let ablated_area: f64 = (0..t.system.n_cells)
            .filter(|&i| (t.system.x[i] - centre).norm() < radius)
            .map(|i| t.system.cell_area(i))
            .sum();
        let n = self.tissue.ablate(centre, radius)?;
        match self.setup.wound.edge_cytoplasm {
            EdgeCytoplasm::Homeostatic => {}
            EdgeCytoplasm::StressFree => {
                self.tissue.relax_wound_edge_nodal();
            }
            EdgeCytoplasm::RelaxedContractility => {
                self.tissue.set_edge_nodal_contractility(Some(0.0))?;
            }
        }
        self.summary.ablated_cells = n;
        self.summary.ablated_cells_area = ablated_area;
        Ok(n)
    }

    /// The instantaneous elastic response to the ablation (Δt = 0): its wound area is
    /// A(t_ab), to which A(t) is normalised.
    pub fn elastic_response(&mut self) -> Result<StepReport, ProtocolError> {
        let steps = self.setup.schedule.ablation_steps;
        self.set_coordinates();
        let s = self
            .tissue
            .open_wound(steps, &self.options, &mut self.linear)?;
        self.count(&s);
        let summary = &mut self.summary;
        summary.wound_area_at_ablation = self.tissue.wound_area();
        summary.wound_area_reference = match self.setup.schedule.normalisation {
            Normalisation::Opened => summary.wound_area_at_ablation,
            Normalisation::AblatedCells => summary.ablated_cells_area,
        };
        summary.peak_recoil = summary.wound_area_at_ablation / summary.wound_area_reference;
        Ok(s)
    }

    /// When the purse string starts, after ablation: t_c + `purse_string.delay`.
    pub fn purse_onset(&self) -> f64 {
        self.setup.schedule.recoil_duration + self.tissue.params.purse_string.delay
    }

    /// Contractility of the purse string in the step that ends at time t after ablation:
    /// None up to and including its onset t_c + `purse_string.delay`, so that the step
    /// ending at t_c is still pure recoil (Fig 4) and, with a delay, the wound edge stays
    /// a plain junction until the onset. ε_V and the purse string's parameters are the
    /// tissue's own; with `purse_string.shrink_exponent` the drive is scaled by the wound's
    /// area now (the step's start: explicit, as the remodelling updates are) against
    /// A(t_ab) or, with `purse_string.shrink_reference = "onset"`, against the area at the
    /// onset (recorded by the first step after it; the area now until then)
    /// (docs/MODEL.md §2g).
    pub fn purse_contractility(&self, t: f64) -> Option<f64> {
        let params = &self.tissue.params;
        let onset = self.purse_onset();
        if t <= onset + 1e-9 {
            return None;
        }
        let ps = &params.purse_string;
        let eps_v = params.material.eps_v;
        if ps.shrink_exponent == 0.0 {
            return Some(ps.contractility(eps_v, t - onset));
        }
        let area = self.tissue.wound_area();
        let reference = match ps.shrink_reference {
            ShrinkReference::Ablation => self.summary.wound_area_at_ablation,
            ShrinkReference::Onset => self.summary.wound_area_at_onset.unwrap_or(area),
        };
        Some(ps.contractility_at_area(eps_v, t - onset, area, reference))
    }

    /// Records the wound's area at the purse string's onset when the step ending at `tn`
    /// is the first after it (the schedule lands a step on the onset, so this is the
    /// step's start), for a shrinking purse string measured against it; nothing else.
    fn note_onset_area(&mut self, tn: f64) {
        let ps = &self.tissue.params.purse_string;
        if ps.shrink_exponent != 0.0
            && ps.shrink_reference == ShrinkReference::Onset
            && self.summary.wound_area_at_onset.is_none()
            && tn > self.purse_onset() + 1e-9
        {
            self.summary.wound_area_at_onset = Some(self.tissue.wound_area());
        }
    }

    /// One step of the schedule after ablation from time `t`: recoil steps up to t_c,
    /// then closure steps with the purse string and the topology changes, each landing on
    /// t_c and t_end, and with a purse-string delay on its onset t_c + delay too (so
    /// that A(t) moves continuously with the delay, not by whole steps).
    pub fn scheduled_step(&mut self, t: f64) -> Result<ProtocolStep, ProtocolError> {
        let p = &self.setup.schedule;
        let tc = p.recoil_duration;
        let phase = if t + 1e-9 < tc {
            Phase::Recoil
        } else {
            Phase::Closure
        };
        let delay = self.tissue.params.purse_string.delay;
        let dt = match phase {
            Phase::Recoil => p.recoil_dt.min(tc - t),
            _ if delay > 0.0 && t + 1e-9 < tc + delay => {
                p.closure_dt.min(p.t_end - t).min(tc + delay - t)
            }
            _ => p.closure_dt.min(p.t_end - t),
        };
        let tn = t + dt;
        self.note_onset_area(tn);
        self.tissue
            .set_purse_contractility(self.purse_contractility(tn));
        let area_rate = self.tissue.params.effects.area_rate;
        if area_rate != 0.0 {
            self.tissue.set_area_scale((area_rate * tn).exp());
        }
        let mut s = self.step(t, dt)?;
        let remodel = match phase {
            Phase::Closure => Some(self.remodel_within_step(tn, &mut s)?),
            _ => None,
        };
        let record = self.record(tn, phase, s.newton_iterations, s.residual, dt)?;
        Ok(ProtocolStep {
            phase,
            record,
            remodel,
        })
    }

    /// The topology changes at the end of a closure step that lands on `tn`: one round
    /// left to the next step (`protocol.topology_rounds` = 0), or rounds each followed by
    /// the instantaneous (Δt = 0) response until none is due; their solves count in `s`.
    fn remodel_within_step(
        &mut self,
        tn: f64,
        s: &mut StepReport,
    ) -> Result<RemodelReport, ProtocolError> {
        let rounds = self.setup.schedule.topology_rounds;
        let pending = |r: &RemodelReport| r.changes() > 0 && !r.closed;
        let mut total = self.tissue.remodel()?;
        let mut more = pending(&total);
        for round in 1..=rounds {
            if !more {
                break;
            }
            let r = self.step(tn, 0.0)?;
            s.newton_iterations += r.newton_iterations;
            s.residual = r.residual;
            if round < rounds {
                let next = self.tissue.remodel()?;
                more = pending(&next);
                total.absorb(next);
            }
        }
        Ok(total)
    }

    /// The wound region's centre and radius: the ablated circle widened by
    /// [`WOUND_REGION_RINGS`] cell sizes.
    pub fn wound_region(&self) -> (Vector2<f64>, f64) {
        let [x, y] = self.setup.wound.centre;
        let radius = self.setup.wound.radius + WOUND_REGION_RINGS * self.tissue.params.cell_size;
        (Vector2::new(x, y), radius)
    }

    /// Elastic energy of the wound region now.
    pub fn wound_region_energy(&self) -> Result<f64, ProtocolError> {
        let (centre, radius) = self.wound_region();
        Ok(self.tissue.elastic_energy_within(centre, radius)?)
    }

    /// The summary's peak recoil and energies after the step recorded in `rec` (the first
    /// record after ablation starts the peak).
    pub fn track_energies(&mut self, rec: &StepRecord) -> Result<(), ProtocolError> {
        let region = self.wound_region_energy()?;
        let s = &mut self.summary;
        let first = rec.time_s == 0.0;
        if first || rec.wound_area_rel > s.peak_recoil {
            if !first {
                s.peak_recoil = rec.wound_area_rel;
                s.peak_recoil_time_s = rec.time_s;
            }
            s.energy_elastic_at_peak_recoil = rec.energy_elastic;
            s.energy_elastic_region_at_peak_recoil = region;
        }
        s.peak_energy_elastic = s.peak_energy_elastic.max(rec.energy_elastic);
        s.energy_elastic_final = rec.energy_elastic;
        s.energy_elastic_region_final = region;
        Ok(())
    }

    /// A/A(t_ab) of `rec`, whatever `protocol.normalisation` reports: what closure, the
    /// stall watch and the rim watch read, so that the normalisation changes no run.
    pub fn area_over_opened(&self, rec: &StepRecord) -> f64 {
        rec.wound_area / self.summary.wound_area_at_ablation
    }

    /// Why the wound counts as closed after `step`, if it does: its last three cells met,
    /// or its area fell below `protocol.closure_fraction` of A(t_ab).
    pub fn closed_by(&self, step: &ProtocolStep) -> Option<String> {
        if step.phase != Phase::Closure {
            return None;
        }
        let fraction = self.setup.schedule.closure_fraction;
        if step.remodel.as_ref().is_some_and(|r| r.closed) {
            Some("the last three wound-edge cells met".to_owned())
        } else if self.area_over_opened(&step.record) < fraction {
            Some(format!("wound area below {fraction} of A(t_ab)"))
        } else {
            None
        }
    }
}
