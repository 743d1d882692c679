//! The wound protocol in time (Fig 4): precondition, ablate, recoil, purse string, closure.
//!
//! Time is measured from ablation, except during preconditioning, whose rows carry the
//! time since preconditioning began: its length is known only once it ends, and the rows
//! are written as they are computed so that a stopped run keeps them. The purse string
//! switches on at t_c = recoil duration, and the run ends at closure or at `t_end`.

use crate::config::{Config, TissueShape};
use crate::elements::Vector2;
use crate::linsolve::LinearSolver;
use crate::mesh::{self, Triangulation};
use crate::model::{ModelError, Params, Tissue};
use crate::newton::NewtonOptions;
use crate::output::StepRecord;
use std::sync::atomic::{AtomicBool, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RunError {
    #[error("configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("tissue: {0}")]
    Mesh(#[from] crate::mesh::MeshError),
    #[error("model: {0}")]
    Model(#[from] ModelError),
    #[error("output: {0}")]
    Observer(String),
    /// An energy, residual or area that is not a number: the configuration has no finite
    /// equilibrium, and every later row would be meaningless.
    #[error("{quantity} = {value} at t = {time_s} s ({phase}): not finite")]
    NonFinite {
        quantity: &'static str,
        value: f64,
        time_s: f64,
        phase: &'static str,
    },
}

/// The phases of Fig 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Precondition,
    Recoil,
    Closure,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Precondition => "precondition",
            Phase::Recoil => "recoil",
            Phase::Closure => "closure",
        }
    }
}

/// Receives every step as it is computed, so that nothing is lost if the run stops.
pub trait Observer {
    fn record(&mut self, record: &StepRecord, tissue: &Tissue) -> Result<(), String>;
}

/// An observer that keeps the records in memory.
#[derive(Default)]
pub struct Collect(pub Vec<StepRecord>);

impl Observer for Collect {
    fn record(&mut self, r: &StepRecord, _: &Tissue) -> Result<(), String> {
        self.0.push(r.clone());
        Ok(())
    }
}

/// How and why a run ended, with the figures a user asks for first.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    pub stop_reason: String,
    pub completed: bool,
    pub closed: bool,
    pub closure_criterion: Option<String>,
    pub closure_time_s: Option<f64>,
    pub precondition_time_s: f64,
    pub precondition_strain_deviation: f64,
    pub precondition_converged: bool,
    pub ablated_cells: usize,
    pub cells: usize,
    pub wound_area_at_ablation: f64,
    pub peak_recoil: f64,
    pub peak_recoil_time_s: f64,
    pub energy_elastic_before_ablation: f64,
    pub energy_elastic_at_peak_recoil: f64,
    pub energy_elastic_final: f64,
    pub peak_energy_elastic: f64,
    pub n_remodel: usize,
    pub steps: usize,
    pub newton_iterations: usize,
    pub max_area_change: f64,
}

/// Model parameters from a configuration.
pub fn params(c: &Config) -> Params {
    let m = &c.material;
    Params {
        k_d: m.k_d,
        k_v: m.k_v,
        gamma_d: m.gamma_d,
        gamma_v: m.gamma_v,
        eps_d: m.eps_d,
        eps_v: m.eps_v,
        eps_w: m.eps_w,
        delta: m.delta,
        lambda_a: m.lambda_a,
        arc_density: c.tissue.boundary_arc_vertices / c.tissue.cell_size,
        outer: c.boundary.outer,
        drag: c.effects.drag,
        fluidisation: c.effects.fluidisation,
        fluidisation_length: c.effects.fluidisation_length * c.tissue.cell_size,
        area_target: c.remodel.area_target,
        bar_energy: m.bar_energy,
        step_force: m.step_force,
        cell_size: c.tissue.cell_size,
        intercalation_vertex: c.remodel.intercalation_vertex,
    }
}

/// Newton options from a configuration; the absolute tolerance is scaled by the largest
/// stiffness so that it means the same for any choice of units of force.
pub fn newton_options(c: &Config) -> NewtonOptions {
    let s = &c.solver;
    NewtonOptions {
        rel_tol: s.rel_tol,
        abs_tol: s.abs_tol * c.material.k_v.max(c.material.k_d),
        increment_tol: s.increment_tol * c.tissue.cell_size,
        max_iterations: s.max_iterations,
        line_search_steps: s.line_search_steps,
        globalisation: s.globalisation,
        element_bound: s.element_bound,
        shift_warm_start: s.shift_warm_start,
        shift_growth: s.shift_growth,
        ..NewtonOptions::default()
    }
}

/// The initial tissue of a configuration: cell centres, Delaunay triangulation with the
/// hull's slivers trimmed, boundary cells dressed.
pub fn build_tissue(c: &Config) -> Result<Tissue, RunError> {
    let (centres, tri) = initial_mesh(c)?;
    Ok(Tissue::new(params(c), centres, tri)?)
}

/// The cell centres and their trimmed triangulation; with a centres file, its size is
/// checked before the tissue is dressed with boundary vertices (the allocation that a
/// point far away would make impossible).
pub fn initial_mesh(c: &Config) -> Result<(Vec<Vector2<f64>>, Triangulation), RunError> {
    c.validate()?;
    let t = &c.tissue;
    let centres: Vec<Vector2<f64>> = match &t.centres_file {
        Some(path) => mesh::read_centres_csv(path)?,
        None => match t.shape {
            TissueShape::Disc => mesh::hex_disc(t.rings, t.cell_size, t.jitter, t.seed)?,
            TissueShape::Rectangle => {
                mesh::hex_rectangle(t.nx, t.ny, t.cell_size, t.jitter, t.seed)?
            }
        },
    };
    if t.centres_file.is_some() {
        crate::config::SizeEstimate::new(centres.len() as f64, 0.0, 0.0).check(c)?;
    }
    let mut tri = Triangulation::delaunay(&centres)?;
    tri.trim_hull(&centres, 4.0)?;
    if t.centres_file.is_some() {
        let outline: f64 = tri
            .boundary_loops()?
            .iter()
            .flat_map(|l| (0..l.len()).map(|k| (l[k], l[(k + 1) % l.len()])))
            .map(|(a, b)| (centres[a] - centres[b]).norm())
            .sum();
        let arc_density = t.boundary_arc_vertices / t.cell_size;
        crate::config::SizeEstimate::new(centres.len() as f64, outline, arc_density).check(c)?;
    }
    Ok((centres, tri))
}

/// Refuses a wound that the actual tissue cannot take before preconditioning: the same
/// ablation (the surgery, which is where such wounds fail) on a throw-away copy of the
/// initial tissue. Preconditioning moves centres little, so the cells inside the circle
/// are the same; a convergence failure later is the run's, not the wound's.
pub fn check_wound(
    c: &Config,
    centres: &[Vector2<f64>],
    tri: &Triangulation,
) -> Result<(), RunError> {
    let w = &c.wound;
    let refuse = |e: &dyn std::fmt::Display| {
        RunError::Config(crate::config::ConfigError::invalid_wound(
            w,
            "initial",
            e.to_string(),
        ))
    };
    let mut trial = Tissue::new(params(c), centres.to_vec(), tri.clone())?;
    trial
        .ablate(Vector2::new(w.centre[0], w.centre[1]), w.radius)
        .map_err(|e| refuse(&e))?;
    Ok(())
}

/// Contractility of the purse string in the step that ends at time t after ablation: None
/// up to and including t_c, so that the step ending at t_c is still pure recoil (Fig 4).
pub fn purse_contractility(c: &Config, t: f64) -> Option<f64> {
    let tc = c.protocol.recoil_duration;
    if t <= tc + 1e-9 {
        return None;
    }
    let (ev, ew) = (c.material.eps_v, c.material.eps_w);
    let e = &c.effects;
    let ramp = if e.purse_ramp_time > 0.0 {
        ((t - tc) / e.purse_ramp_time).min(1.0)
    } else {
        1.0
    };
    Some(ev + (ew - ev) * ramp * (-e.purse_relax_rate * (t - tc)).exp())
}

struct Runner<'a> {
    c: &'a Config,
    tissue: Tissue,
    linear: LinearSolver,
    opts: NewtonOptions,
    summary: Summary,
    a_ab: f64,
}

impl Runner<'_> {
    fn record(
        &self,
        time: f64,
        phase: Phase,
        iters: usize,
        res: f64,
        dt: f64,
    ) -> Result<StepRecord, RunError> {
        let (we, wa) = self.tissue.energies()?;
        let a = self.tissue.wound_area();
        let max_area_change = self.tissue.max_area_change();
        let rel = if self.a_ab > 0.0 {
            a / self.a_ab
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
            return Err(RunError::NonFinite {
                quantity,
                value,
                time_s: time,
                phase: phase.name(),
            });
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

    fn open_wound(&mut self) -> Result<crate::model::StepReport, RunError> {
        let steps = self.c.protocol.ablation_steps;
        let r = self
            .tissue
            .open_wound(steps, &self.opts, &mut self.linear)?;
        self.summary.steps += 1;
        self.summary.newton_iterations += r.newton_iterations;
        self.summary.max_area_change = self
            .summary
            .max_area_change
            .max(self.tissue.max_area_change());
        Ok(r)
    }

    fn step(&mut self, time: f64, dt: f64) -> Result<crate::model::StepReport, RunError> {
        let r = self.tissue.step(
            time,
            dt,
            &self.opts,
            &mut self.linear,
            self.c.protocol.max_dt_cuts,
        )?;
        self.summary.steps += 1;
        self.summary.newton_iterations += r.newton_iterations;
        self.summary.max_area_change = self
            .summary
            .max_area_change
            .max(self.tissue.max_area_change());
        Ok(r)
    }
}

/// Runs the protocol of `config`, passing every step to `observer`. Stops early (with
/// `completed = false` and the reason) when `cancel` is set or a step cannot converge even
/// after Δt cuts; everything computed until then has been passed on.
pub fn run(
    config: &Config,
    observer: &mut dyn Observer,
    cancel: &AtomicBool,
) -> Result<Summary, RunError> {
    // Building a large tissue takes long too: Ctrl-C is polled between its stages.
    let interrupted = || {
        cancel.load(Ordering::Relaxed).then(|| Summary {
            stop_reason: "interrupted".into(),
            ..Summary::default()
        })
    };
    let (centres, tri) = initial_mesh(config)?;
    if let Some(s) = interrupted() {
        return Ok(s);
    }
    check_wound(config, &centres, &tri)?;
    if let Some(s) = interrupted() {
        return Ok(s);
    }
    let tissue = Tissue::new(params(config), centres, tri)?;
    let mut r = Runner {
        c: config,
        summary: Summary {
            cells: tissue.centres.len(),
            ..Summary::default()
        },
        tissue,
        linear: LinearSolver::new(),
        opts: newton_options(config),
        a_ab: 0.0,
    };
    match run_phases(&mut r, observer, cancel) {
        Ok(()) => {}
        Err(RunError::Model(e)) => {
            r.summary.stop_reason = format!("stopped: {e}");
        }
        Err(e @ RunError::NonFinite { .. }) => {
            r.summary.stop_reason = format!("stopped: {e}");
        }
        Err(e) => return Err(e),
    }
    r.summary.n_remodel = r.tissue.n_remodel;
    Ok(r.summary)
}

fn cancelled(cancel: &AtomicBool, s: &mut Summary) -> bool {
    let c = cancel.load(Ordering::Relaxed);
    if c {
        s.stop_reason = "interrupted".into();
    }
    c
}

fn run_phases(r: &mut Runner, obs: &mut dyn Observer, cancel: &AtomicBool) -> Result<(), RunError> {
    let p = &r.c.protocol;
    let emit = |obs: &mut dyn Observer, rec: &StepRecord, t: &Tissue| {
        obs.record(rec, t).map_err(RunError::Observer)
    };
    // Preconditioning: steps of precondition_dt until every strain is within the tolerance
    // of its contractility, then one relaxation time of the vertex network at the recoil
    // step, so that ablation starts from a state that is steady at the Δt used after it.
    let mut t = 0.0;
    let outcome = precondition(r, obs, cancel, &mut t);
    r.summary.precondition_time_s = t;
    outcome?;
    if !r.summary.stop_reason.is_empty() {
        return Ok(());
    }
    r.summary.energy_elastic_before_ablation = r.tissue.energies()?.0;
    // Ablation, then the instantaneous elastic response (Δt = 0): the first frame after
    // ablation, to which the measured series is normalised.
    // The wound was tried on the initial tissue; preconditioning may have moved a centre
    // across the circle, so a wound the preconditioned tissue cannot take is refused as a
    // configuration error naming `wound`, like the first check, not a model failure.
    let w = &r.c.wound;
    r.summary.ablated_cells = r
        .tissue
        .ablate(Vector2::new(w.centre[0], w.centre[1]), w.radius)
        .map_err(|e| match e {
            e @ ModelError::Wound { .. } => RunError::Config(
                crate::config::ConfigError::invalid_wound(w, "preconditioned", e.to_string()),
            ),
            e => RunError::Model(e),
        })?;
    let s = r.open_wound()?;
    r.a_ab = r.tissue.wound_area();
    r.summary.wound_area_at_ablation = r.a_ab;
    r.summary.peak_recoil = 1.0;
    let rec = r.record(0.0, Phase::Recoil, s.newton_iterations, s.residual, 0.0)?;
    r.summary.energy_elastic_at_peak_recoil = rec.energy_elastic;
    r.summary.peak_energy_elastic = rec.energy_elastic;
    emit(obs, &rec, &r.tissue)?;
    let mut t = 0.0;
    let tc = p.recoil_duration;
    let mut stall = StallWatch::default();
    while t < p.t_end - 1e-9 {
        if cancelled(cancel, &mut r.summary) {
            return Ok(());
        }
        let phase = if t + 1e-9 < tc {
            Phase::Recoil
        } else {
            Phase::Closure
        };
        let dt = match phase {
            Phase::Recoil => p.recoil_dt.min(tc - t),
            _ => p.closure_dt.min(p.t_end - t),
        };
        let tn = t + dt;
        r.tissue
            .set_purse_contractility(purse_contractility(r.c, tn));
        if r.c.effects.area_rate != 0.0 {
            r.tissue.set_area_scale((r.c.effects.area_rate * tn).exp());
        }
        let s = r.step(t, dt)?;
        t = tn;
        let mut closed_by = None;
        if phase == Phase::Closure {
            let rep = r.tissue.remodel()?;
            if rep.closed {
                closed_by = Some("the last three wound-edge cells met".to_owned());
            }
        }
        let rec = r.record(t, phase, s.newton_iterations, s.residual, dt)?;
        if rec.wound_area_rel > r.summary.peak_recoil {
            r.summary.peak_recoil = rec.wound_area_rel;
            r.summary.peak_recoil_time_s = t;
            r.summary.energy_elastic_at_peak_recoil = rec.energy_elastic;
        }
        r.summary.peak_energy_elastic = r.summary.peak_energy_elastic.max(rec.energy_elastic);
        r.summary.energy_elastic_final = rec.energy_elastic;
        emit(obs, &rec, &r.tissue)?;
        if closed_by.is_none() && phase == Phase::Closure && rec.wound_area_rel < p.closure_fraction
        {
            closed_by = Some(format!(
                "wound area below {} of A(t_ab)",
                p.closure_fraction
            ));
        }
        if phase == Phase::Closure && closed_by.is_none() {
            if let Some(reason) = stall.stalled(&rec, p.stall_window, p.stall_tolerance) {
                r.summary.completed = true;
                r.summary.stop_reason = reason;
                return Ok(());
            }
        }
        if let Some(c) = closed_by {
            r.summary.closed = true;
            r.summary.closure_time_s = Some(t);
            r.summary.closure_criterion = Some(c);
            r.summary.completed = true;
            r.summary.stop_reason = "closed".into();
            return Ok(());
        }
    }
    r.summary.completed = true;
    r.summary.stop_reason = format!("reached t_end = {} s without closure", p.t_end);
    Ok(())
}

/// The closure rows since the last topology change, to tell a wound that has stopped
/// moving (the purse string in equilibrium with the tissue) from one still closing.
#[derive(Default)]
struct StallWatch {
    since_change: Vec<(f64, f64)>,
    n_remodel: usize,
}

impl StallWatch {
    /// The stop reason once A/A(t_ab) has stayed within `tolerance` over `window` seconds
    /// with no topology change; `window` = 0 never stalls.
    fn stalled(&mut self, rec: &StepRecord, window: f64, tolerance: f64) -> Option<String> {
        if rec.n_remodel != self.n_remodel {
            self.n_remodel = rec.n_remodel;
            self.since_change.clear();
        }
        self.since_change.push((rec.time_s, rec.wound_area_rel));
        let (t_now, a_now) = (rec.time_s, rec.wound_area_rel);
        let start = self
            .since_change
            .partition_point(|&(t, _)| t < t_now - window);
        // Rows older than the one that opens the window are never looked at again.
        self.since_change.drain(..start.saturating_sub(1));
        let span = &self.since_change[..];
        let covered = window > 0.0 && t_now - span[0].0 >= window;
        let moved = span
            .iter()
            .map(|&(_, a)| (a - a_now).abs())
            .fold(0.0, f64::max);
        (covered && moved < tolerance).then(|| {
            format!(
                "stalled open at A/A(t_ab) = {a_now:.4}: moved by less than {tolerance} over \
                 the last {window} s, with no topology change (the purse string and the tissue \
                 are in equilibrium)"
            )
        })
    }
}

/// Steps of precondition_dt until every strain is within the tolerance of its
/// contractility, then one relaxation time of the vertex network at the recoil step, so
/// that ablation starts from a state that is steady at the Δt used after it.
fn precondition(
    r: &mut Runner,
    obs: &mut dyn Observer,
    cancel: &AtomicBool,
    t: &mut f64,
) -> Result<(), RunError> {
    let p = &r.c.protocol;
    let settle = 1.0 / r.c.material.gamma_v.max(1e-12);
    let mut settled_from: Option<f64> = None;
    while *t < p.precondition_max {
        if cancelled(cancel, &mut r.summary) {
            break;
        }
        let dt = if settled_from.is_some() {
            p.recoil_dt
        } else {
            p.precondition_dt
        };
        let s = r.step(*t, dt)?;
        *t += dt;
        // The connectivity follows the GDT at every step (Fig 1), also before ablation.
        r.tissue.remodel()?;
        let rec = r.record(*t, Phase::Precondition, s.newton_iterations, s.residual, dt)?;
        obs.record(&rec, &r.tissue).map_err(RunError::Observer)?;
        let dev = r.tissue.max_strain_deviation();
        r.summary.precondition_strain_deviation = dev;
        match settled_from {
            None if dev <= p.precondition_strain_tol => settled_from = Some(*t),
            // Steady for the recoil Δt too: on a disordered tissue the switch of Δt moves
            // the steady state (docs/MODEL.md §2), and the strains need longer than one
            // relaxation time to come back within the tolerance.
            Some(t0) if *t - t0 >= settle && dev <= p.precondition_strain_tol => {
                r.summary.precondition_converged = true;
                break;
            }
            _ => {}
        }
    }
    Ok(())
}
