//! The protocol's own parameters: its schedule, the wound, the Newton controls and the
//! candidate effects. The `[protocol]`, `[wound]`, `[solver]` and `[effects]` sections of
//! a run's configuration deserialise straight into these types (every key optional, an
//! unknown key an error), so that the model and the configuration hold one definition.

use crate::linsolve::{LinearSolver, Ordering};
use crate::newton::{Globalisation, NewtonOptions};
use crate::stepping::StepOptions;
use crate::MaterialParams;
use serde::{Deserialize, Serialize};

/// Time stepping of the wound protocol: preconditioning, ablation, recoil, closure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolParams {
    /// Step of the pre-ablation relaxation [s].
    pub precondition_dt: f64,
    /// Longest pre-ablation relaxation [s].
    pub precondition_max: f64,
    /// Preconditioning ends when every bar strain is within this fraction of its
    /// contractility [-].
    pub precondition_strain_tol: f64,
    /// Recoil phase after ablation; the purse string acts from its end, t_c [s].
    pub recoil_duration: f64,
    /// Step during recoil [s].
    pub recoil_dt: f64,
    /// Step during closure [s].
    pub closure_dt: f64,
    /// Simulated time after ablation [s].
    pub t_end: f64,
    /// Closed when A < closure_fraction · A(t_ab) [-].
    pub closure_fraction: f64,
    /// Halvings of Δt allowed for one failed step before the run stops.
    pub max_dt_cuts: usize,
    /// Equal parts in which the ablated cells' forces are released for the instantaneous
    /// response (1 = at once, in one Δt = 0 solve).
    pub ablation_steps: usize,
    /// Rounds of topology changes within a closure step, each followed by the tissue's
    /// instantaneous (Δt = 0) response; 0: one round, equilibrated by the next step
    /// (docs/MODEL.md §9).
    pub topology_rounds: usize,
    /// The run ends "stalled open" when A/A(t_ab) has moved by less than
    /// `stall_tolerance` over the last `stall_window` seconds of closure with no topology
    /// change (0 = run to t_end) [s].
    pub stall_window: f64,
    /// See `stall_window` [-].
    pub stall_tolerance: f64,
    /// The area A(t) is reported against (`wound_area_rel`, the peak recoil); the run's
    /// own criteria (closure, stall, rim) always use A(t_ab) (docs/MODEL.md §8).
    pub normalisation: Normalisation,
}

/// Which area the reported A(t) is divided by (`protocol.normalisation`). The paper's
/// Fig 5 plots A/A_0 without saying which frame A_0 is; the measured series is normalised
/// to its first frame after ablation. The choice changes no state of the run: closure
/// (`closure_fraction`), the stall watch and the rim watch keep A(t_ab), so every reading
/// runs the same steps and only the reported ratio differs by a constant factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// A(t_ab): the hole after the instantaneous (Δt = 0) response to the cut (sessions
    /// 1–15; the default).
    Opened,
    /// The ablated cells' own area, summed just before the cut. It is also the hole as
    /// cut, before the instantaneous response (Fig 3 (b)): the wound-edge cells keep
    /// their areas through the cut (`model/tests/normalisation.rs`).
    AblatedCells,
}

impl Normalisation {
    /// The symbol of the area A(t) is divided by, as the run's pictures and progress
    /// lines name it: "A(t_ab)" or "A_cells".
    pub fn symbol(self) -> &'static str {
        match self {
            Normalisation::Opened => "A(t_ab)",
            Normalisation::AblatedCells => "A_cells",
        }
    }
}

impl Default for ProtocolParams {
    fn default() -> Self {
        Self {
            precondition_dt: 100.0,
            precondition_max: 20000.0,
            precondition_strain_tol: 0.01,
            recoil_duration: 240.0,
            recoil_dt: 5.0,
            closure_dt: 10.0,
            t_end: 7200.0,
            closure_fraction: 0.05,
            max_dt_cuts: 5,
            ablation_steps: 1,
            topology_rounds: 8,
            stall_window: 1800.0,
            stall_tolerance: 1e-3,
            normalisation: Normalisation::Opened,
        }
    }
}

/// The ablated region: every cell whose centre lies inside the circle is removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WoundParams {
    /// Centre of the circle [length].
    #[serde(deserialize_with = "exactly_two")]
    pub centre: [f64; 2],
    /// Radius of the circle [length]; 1.5 takes the centre cell and its first ring.
    pub radius: f64,
    /// The state of the wound-edge cells' nodal bars at the cut (`wound.edge_cytoplasm`,
    /// docs/MODEL.md §7).
    pub edge_cytoplasm: EdgeCytoplasm,
}

/// What the cut does to the cytoplasm (nodal bars) of the cells left on the wound edge
/// (`wound.edge_cytoplasm`). The paper's Fig 3 (b) keeps the cells' current areas and
/// builds new "non-coupled" boundary vertices; it says nothing of the nodal bars' state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeCytoplasm {
    /// They keep their homeostatic state, ε = ε_D (sessions 1–16; the default).
    Homeostatic,
    /// Every nodal bar with an end in a wound-edge cell is set stress-free, L = l, in the
    /// configuration of the cut (ε = 0 in Eq (7)); Eq (10) then brings it back towards
    /// ε_D at γ_D. The cytoplasm's homeostatic pull is taken off the edge at the cut.
    StressFree,
    /// From the cut on, every nodal bar from a wound-edge cell to a cell off the edge has
    /// contractility ε_c = 0 in Eq (10) instead of ε_D; the chords between two edge cells
    /// keep ε_D. Their state is kept at the cut, and Eq (10) relaxes their pull away at
    /// γ_D; it stays off for the whole run, on the wound edge of each moment
    /// ([`crate::Tissue::set_edge_nodal_contractility`]).
    RelaxedContractility,
}

impl Default for WoundParams {
    fn default() -> Self {
        Self {
            centre: [0.0, 0.0],
            radius: 1.5,
            edge_cytoplasm: EdgeCytoplasm::Homeostatic,
        }
    }
}

/// `[x, y]`, refusing any other number of values: serde's fixed-size arrays ignore
/// trailing elements, which would drop a third coordinate without a word.
fn exactly_two<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 2]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!(
            "expected 2 values [x, y], found {}: {v:?}",
            v.len()
        ))
    })
}

/// Newton–Raphson controls. The residual criterion is relative because the absolute
/// floor is about 1e-9 at λ_A ~ 10² (measured in development).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverParams {
    /// Residual tolerance relative to the first residual of the step [-].
    pub rel_tol: f64,
    /// Absolute residual tolerance [force].
    pub abs_tol: f64,
    /// Increment tolerance relative to `tissue.cell_size` [-].
    pub increment_tol: f64,
    pub max_iterations: usize,
    /// Backtracking steps of the line search (0 = full Newton steps).
    pub line_search_steps: usize,
    /// What a Newton step must decrease: "energy" or "residual".
    pub globalisation: Globalisation,
    /// Element-wise step bound of the energy globalisation (docs/MODEL.md §10).
    pub element_bound: bool,
    /// Start the shift scan near the last iteration's shift (docs/MODEL.md §10).
    pub shift_warm_start: bool,
    /// Factor between successive shifts of the scan, > 1.
    pub shift_growth: f64,
    /// Where the tangent is indefinite, take the direction from the elements' convexified
    /// Hessians instead of a shift of the whole tangent (docs/MODEL.md §10; off by
    /// default).
    pub convexify: bool,
    /// Newton iterations of an attempt that cannot be cut: a Δt = 0 solve, or a step at
    /// `protocol.max_dt_cuts` (at least `max_iterations`).
    pub final_attempt_iterations: usize,
    /// How many times a refused instantaneous (Δt = 0) response may stop part of the way
    /// and update the connectivity there (docs/MODEL.md §4, "Along a response").
    pub remeshes_along: usize,
    /// Fill-reducing ordering of the tangent's Cholesky factorisation: "minimum-degree"
    /// (faer's approximate minimum degree; default) or "nested-dissection" (from the
    /// unknowns' positions, at each new pattern; less work at 10⁵ cells,
    /// docs/PERFORMANCE.md).
    pub ordering: TangentOrdering,
    /// Factorise the tangent in single precision and refine each solution in double
    /// precision to a double-precision solve's backward error (off by default: the
    /// answers then agree with the default's to that tolerance, not bit for bit).
    pub mixed_precision: bool,
}

/// The `solver.ordering` of a run: how the unknowns of the tangent's Cholesky
/// factorisation are ordered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TangentOrdering {
    MinimumDegree,
    NestedDissection,
}

impl Default for SolverParams {
    /// The Newton driver's own defaults, so that the two never drift apart.
    fn default() -> Self {
        let n = NewtonOptions::default();
        Self {
            rel_tol: n.rel_tol,
            abs_tol: n.abs_tol,
            increment_tol: n.increment_tol,
            max_iterations: n.max_iterations,
            line_search_steps: n.line_search_steps,
            globalisation: n.globalisation,
            element_bound: n.element_bound,
            shift_warm_start: n.shift_warm_start,
            shift_growth: n.shift_growth,
            convexify: n.convexify,
            final_attempt_iterations: StepOptions::default().final_attempt_iterations,
            remeshes_along: StepOptions::default().max_remeshes_along,
            ordering: TangentOrdering::MinimumDegree,
            mixed_precision: false,
        }
    }
}

impl SolverParams {
    /// The Newton options for a tissue of `material` and `cell_size`: the absolute
    /// tolerance is scaled by the largest stiffness so that it means the same for any
    /// choice of units of force, the increment tolerance by the cell size.
    pub fn newton_options(&self, material: &MaterialParams, cell_size: f64) -> NewtonOptions {
        NewtonOptions {
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol * material.k_v.max(material.k_d),
            increment_tol: self.increment_tol * cell_size,
            max_iterations: self.max_iterations,
            line_search_steps: self.line_search_steps,
            globalisation: self.globalisation,
            element_bound: self.element_bound,
            shift_warm_start: self.shift_warm_start,
            shift_growth: self.shift_growth,
            convexify: self.convexify,
            ..NewtonOptions::default()
        }
    }

    /// The linear solver of `ordering` and `mixed_precision` (the coordinates of a nested
    /// dissection are the caller's to set, [`LinearSolver::coordinates`]).
    pub fn linear_solver(&self) -> LinearSolver {
        let ordering = match self.ordering {
            TangentOrdering::MinimumDegree => Ordering::Amd,
            TangentOrdering::NestedDissection => Ordering::NestedDissection,
        };
        let mut linear = LinearSolver::with_ordering(ordering);
        linear.mixed_precision = self.mixed_precision;
        linear
    }

    /// The step options: the Newton options of [`Self::newton_options`], `max_cuts`
    /// halvings of Δt, and the last attempt's iterations.
    pub fn step_options(
        &self,
        material: &MaterialParams,
        cell_size: f64,
        max_cuts: usize,
    ) -> StepOptions {
        StepOptions {
            newton: self.newton_options(material, cell_size),
            max_cuts,
            final_attempt_iterations: self.final_attempt_iterations,
            max_remeshes_along: self.remeshes_along,
        }
    }
}

/// Candidate extensions beyond the paper's model; the defaults switch every one off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EffectsParams {
    /// Viscous friction coefficient η of every cell centre with the surroundings.
    pub drag: f64,
    /// Factor on γ near the wound (1 = off) [-].
    pub fluidisation: f64,
    /// Decay length of the fluidisation [cell sizes].
    pub fluidisation_length: f64,
    /// A0(t) = A0 · exp(area_rate · (t − t_ab)) [1/s].
    pub area_rate: f64,
}

impl Default for EffectsParams {
    fn default() -> Self {
        Self {
            drag: 0.0,
            fluidisation: 1.0,
            fluidisation_length: 2.0,
            area_rate: 0.0,
        }
    }
}

/// Every section the protocol reads besides the tissue's own parameters
/// ([`crate::Params`], which the tissue carries, `[effects]` with them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProtocolSetup {
    pub schedule: ProtocolParams,
    pub wound: WoundParams,
    pub solver: SolverParams,
}
