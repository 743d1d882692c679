//! epimech-model: the hybrid cell-centre/vertex tissue of Mosaffa et al. as a set of element
//! groups on epimech-core, with its mesh ([`mesh`]) and remeshing.
//!
//! State is kept as *geometry + topology + per-element internal state keyed by identity*:
//! - cell centres x^i and independent boundary vertices y_b (with stable identifiers);
//! - the cell-centre triangulation and its boundary loops (outer edge, wound);
//! - rest lengths of bars keyed by the pair of things they join, reference areas by cell.
//!
//! After any topology change the element groups are rebuilt from this state ([`build`]),
//! carrying over every surviving element's state, and the new bars get rest lengths from
//! the equilibrium-preserving mapping ([`epm`]).

// The framework this model is built on, under the paths the model's modules use.
use epimech_core::{assembly, dofs, element_system, linsolve, newton, nodal, stepping};
pub use epimech_core::{elements, materials};

pub mod mesh;
pub mod param_check;
pub mod protocol;
pub mod snapshot;

mod ablation;
mod boundary;
mod build;
mod epm;
mod far_field;
mod geometry;
mod keyed_state;
mod law;
mod observe;
mod release;
mod remodel;
mod rim;
mod step;

pub use build::{BarRole, TissueSystem, VertexKey};
pub use epm::{map_groups, Column, EpmReport, MappedBars, NewBars};
pub use far_field::{FarFieldModuli, Modulus, SupportKey};
pub use geometry::{loops_of, Loop, LoopKind};
pub use keyed_state::KeyedState;
pub use law::{BarEnergy, BarLaw, FreeSide, StepForce};
pub use remodel::RemodelReport;
pub use step::StepReport;

use crate::elements::Vector2;
use crate::mesh::Triangulation;
use std::collections::BTreeMap;
use thiserror::Error;

/// What a topology change does to the reference area A₀ of a cell whose polygon it redraws
/// (docs/MODEL.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AreaTarget {
    /// A₀ is mapped so that the cell's area pressure λ_A (A − A₀)/A₀² is what it was before
    /// the change: the area part of the equilibrium-preserving mapping (the default).
    #[default]
    Pressure,
    /// A₀ is kept: the redrawn polygon starts off its target (docs/MODEL.md §6).
    Keep,
}

/// Where Eq (3) puts the new primary vertex when a wound-edge cell leaves the ring
/// (docs/MODEL.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntercalationVertex {
    /// The reflection of the new triangle's barycentre across the new boundary edge, as
    /// Appendix A places every primary vertex.
    Reflection,
    /// Halfway along the leaving cell's free side: the new edge starts where the old one
    /// was, with no outward jump (the default).
    #[default]
    SideMidpoint,
}

/// What Eq (3) does with the free sides of the two cells that meet at the new primary
/// vertex when a cell leaves a free edge (docs/MODEL.md §2d, session 9).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JoinedSides {
    /// Their secondary vertices stay where they are; the bars to the new primary are new
    /// and mapped by the EPM (sessions 1–8): the event's jump grows with α.
    Kept,
    /// Their secondary vertices are placed anew on the arc between their primaries that
    /// keeps each cell's area, as at ablation, and their bars start at the mean strain of
    /// the loop's other free-side bars: the line's tension carries over (the default since
    /// session 9: the event converges in α).
    #[default]
    Redressed,
}

/// What a wound ring of three cells is (docs/MODEL.md §5, session 15). Eq (3) cannot take
/// a cell out of it, since that would leave a ring of two; the paper says nothing of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThreeCellRing {
    /// The ring stays a ring of three cells with Eq (3) off on it, and the wound closes by
    /// its area alone (`protocol.closure_fraction`), however large the hole (the default
    /// since session 15).
    #[default]
    Kept,
    /// The hole is filled with the three cells' triangle and the wound counts as closed,
    /// however large the hole (sessions 1–14).
    Filled,
}

/// Condition on the outer edge of the tissue (docs/MODEL.md §2b).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OuterBoundary {
    /// Outer boundary vertices and outermost cell centres held fixed: the simulated patch
    /// is part of a larger tissue under tension, which is what lets the wound recoil.
    Clamped,
    /// Only the rigid-body modes are removed.
    Free,
    /// Clamped until ablation, then held by the far field: one viscoelastic support per
    /// outer node for the tissue beyond the patch, loaded with the clamp's reaction (the
    /// default: its answers do not depend on the patch size).
    #[default]
    FarField,
}

/// What load each far-field support carries at ablation (docs/MODEL.md §2b).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FarFieldLoad {
    /// The clamp's reaction at each node (the default): attaching the supports keeps the
    /// equilibrium exactly, node by node.
    #[default]
    Reaction,
    /// The exterior's smooth homeostatic traction σ₀ n Δs, σ₀ from the rim's virial: the
    /// tissue beyond is a continuum, so the node-to-node part of the clamp's reaction is
    /// released at ablation with the cut.
    Traction,
}

/// Which part of the intact patch the far field's moduli are measured on (docs/MODEL.md
/// §2b, session 11).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FarFieldModuliFrom {
    /// The elements that touch neither a boundary vertex nor a cell of the outer loop,
    /// each over the area it stands for: the tissue's bulk, which the exterior is.
    #[default]
    Bulk,
    /// Every element over the whole patch's area (sessions 4–10): the rim's arcs, spokes
    /// and missing bars make an error of order 1/rings.
    Patch,
}

/// What holds the outer edge and what the far field carries (docs/MODEL.md §2b). The
/// `[boundary]` section of a run's configuration deserialises straight into this type.
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoundaryParams {
    pub outer: OuterBoundary,
    pub far_field_load: FarFieldLoad,
    pub far_field_rim: FarFieldRim,
    pub far_field_moduli: FarFieldModuliFrom,
}

/// Constitutive parameters, paper Table 1 (D: cell-centre network, V: vertex network).
///
/// The `[material]` section of a run's configuration deserialises straight into this type
/// (every key optional, an unknown key an error); the defaults are Table 1.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialParams {
    /// Stiffness of the D bars [force·length].
    pub k_d: f64,
    /// Stiffness of the V bars [force·length].
    pub k_v: f64,
    /// Rest-length remodelling rate of the D bars [1/s].
    pub gamma_d: f64,
    /// Rest-length remodelling rate of the V bars [1/s].
    pub gamma_v: f64,
    /// Target contractile strain of the D bars [-].
    pub eps_d: f64,
    /// Target contractile strain of the V bars [-].
    pub eps_v: f64,
    /// Area penalty λ_A (not in Table 1).
    pub lambda_a: f64,
    /// Reading of Eq (7): energy per bar or per unit rest length (docs/MODEL.md §2).
    pub bar_energy: BarEnergy,
    /// What a step's equilibrium equation is made of (docs/MODEL.md §2c).
    pub step_force: StepForce,
    /// What a free cell side's bars and its cell's area are read on (docs/MODEL.md §2d).
    pub free_side: FreeSide,
}

impl Default for MaterialParams {
    fn default() -> Self {
        Self {
            k_d: 0.2,
            k_v: 2.0,
            gamma_d: 0.001,
            gamma_v: 0.004,
            eps_d: 0.85,
            eps_v: 1.0,
            lambda_a: 200.0,
            bar_energy: BarEnergy::PerLength,
            step_force: StepForce::Tension,
            free_side: FreeSide::Curves,
        }
    }
}

/// The topology changes: the intercalation tolerance of Eq (3) and the readings the paper
/// leaves open. The `[remodel]` section of a run's configuration deserialises straight
/// into this type.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemodelParams {
    /// Intercalation tolerance δ of Eq (3) [-] (Table 1).
    pub delta: f64,
    /// Reference areas of cells whose polygons a topology change redraws.
    pub area_target: AreaTarget,
    /// Where Eq (3) puts the new primary vertex when a wound-edge cell leaves the ring.
    pub intercalation_vertex: IntercalationVertex,
    /// A free edge's cell-centre edge shorter than this fraction of the smaller of its two
    /// cells' sizes √A makes the one of them with the smaller l/P leave the edge by Eq (3)
    /// whatever its l/P (0 = off, the paper as written; docs/MODEL.md §5a) [-].
    pub short_ring_edge: f64,
    /// The free sides that an Eq (3) intercalation joins at its new primary vertex.
    pub joined_sides: JoinedSides,
    /// What a wound ring of three cells is: kept open, or filled and counted closed.
    pub three_cell_ring: ThreeCellRing,
}

impl Default for RemodelParams {
    fn default() -> Self {
        Self {
            delta: 1.0,
            area_target: AreaTarget::default(),
            intercalation_vertex: IntercalationVertex::default(),
            short_ring_edge: 0.3,
            joined_sides: JoinedSides::default(),
            three_cell_ring: ThreeCellRing::Kept,
        }
    }
}

/// The area a shrinking purse string's drive is measured against
/// (`purse_string.shrink_reference`, docs/MODEL.md §2g).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShrinkReference {
    /// A(t_ab), the area right after the instantaneous response (session 16): the drive
    /// at the onset is already scaled by the recoil's opening.
    #[default]
    Ablation,
    /// The wound's area at the purse string's onset t_c + delay: the drive starts at the
    /// law's ε_w and grows only as the wound shrinks below its onset area.
    Onset,
}

/// Which bars of the wound front take the purse string's contractility after t_c
/// (docs/MODEL.md §2e, session 10): the paper gives "the edges at the wound front" ε_w
/// without saying of which network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PurseNetwork {
    /// The vertex bars along the wound-edge cells' free sides, the junctions (sessions 1–9).
    #[default]
    Junctions,
    /// Those and the nodal bars that join consecutive wound-edge cell centres, the
    /// cytoplasm network's own edge of the wound.
    JunctionsAndCytoplasm,
}

/// The purse string: the contractility of the wound-edge V bars after t_c and how it
/// reaches and leaves that value. The `[purse_string]` section of a run's configuration
/// deserialises straight into this type.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PurseStringParams {
    /// Contractility ε_w^c of the wound-edge V bars after t_c [-] (Table 1).
    pub eps_w: f64,
    /// Linear ramp from ε_V to ε_w over this time after t_c (0 = a step) [s].
    pub ramp_time: f64,
    /// Relaxation rate of ε_w back towards ε_V after t_c (0 = none) [1/s].
    pub relax_rate: f64,
    /// The purse string starts this long after t_c: up to t_c + delay the wound edge is a
    /// junction like any other (ε_V), and the ramp and relaxation run from t_c + delay
    /// (0 = the paper's onset at t_c; our extension, docs/MODEL.md §2f) [s].
    pub delay: f64,
    /// The purse string's drive (its contractility above ε_V) grows as (R_ab/R)^β as the
    /// wound's equivalent radius R = √(A/π) shrinks below its value R_ab at ablation
    /// (β > 0: a closure that does not slow down as the edge shortens, e.g. a cable that
    /// keeps its myosin as it shortens; β < 0 the opposite). Read from the area at each
    /// closure step's start; 0 = off, the paper's law (our extension, docs/MODEL.md §2g)
    /// [-].
    pub shrink_exponent: f64,
    /// The area the shrink exponent's R_ab is read from: A(t_ab) (the default, session
    /// 16) or the wound's area at the purse string's onset t_c + delay, so that the drive
    /// starts at ε_w exactly and grows only as the wound shrinks from there (session 17).
    /// Has no effect at `shrink_exponent` = 0.
    pub shrink_reference: ShrinkReference,
    /// Which bars of the wound front contract to ε_w.
    pub network: PurseNetwork,
}

impl Default for PurseStringParams {
    fn default() -> Self {
        Self {
            eps_w: 2.1,
            ramp_time: 0.0,
            relax_rate: 0.0,
            delay: 0.0,
            shrink_exponent: 0.0,
            shrink_reference: ShrinkReference::Ablation,
            network: PurseNetwork::Junctions,
        }
    }
}

impl PurseStringParams {
    /// The wound edge's contractility `since` seconds after the purse string's onset
    /// (t_c + delay; > 0), starting from the junctions' own ε_V:
    /// ε_V + (ε_w − ε_V)·ramp·e^(−rate·since).
    pub fn contractility(&self, eps_v: f64, since: f64) -> f64 {
        let ramp = if self.ramp_time > 0.0 {
            (since / self.ramp_time).min(1.0)
        } else {
            1.0
        };
        eps_v + (self.eps_w - eps_v) * ramp * (-self.relax_rate * since).exp()
    }

    /// [`Self::contractility`] with the drive scaled by (A_ref/A)^(β/2) = (R_ref/R)^β for
    /// a wound of area `area` against `reference` (A(t_ab) or the onset's area, as
    /// `shrink_reference` says; β = `shrink_exponent`; exactly [`Self::contractility`] at
    /// β = 0, and for a wound without area, which has no edge left to pull).
    pub fn contractility_at_area(&self, eps_v: f64, since: f64, area: f64, reference: f64) -> f64 {
        let c = self.contractility(eps_v, since);
        if self.shrink_exponent == 0.0 || area <= 0.0 || reference <= 0.0 {
            return c;
        }
        eps_v + (c - eps_v) * (reference / area).powf(0.5 * self.shrink_exponent)
    }
}

/// What the far field's rim boundary vertices are after ablation (docs/MODEL.md §2b).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FarFieldRim {
    /// Independent degrees of freedom, each held by its own support (sessions 4–6).
    Free,
    /// Each follows three cell centres of the rim affinely, with the barycentric weights
    /// it had at ablation: the junctions it stands for are shared with cells beyond the
    /// patch, and those vertices follow the centres (Eq 2), not a support of their own
    /// (the default up to session 17; it extrapolates the exterior's motion affinely).
    Follow,
    /// Each moves with the piecewise-affine displacement of the band of triangles between
    /// the rim centres and ghost exterior centres, which the far field's u ∝ 1/r carries
    /// with the rim (sessions 16–17): the exterior centres are not extrapolated from the
    /// patch, and a free side's image is one curve whatever its number of vertices
    /// (docs/MODEL.md §2b). The default since session 18: it meets issue 18's patch-size
    /// target without the purse string, which the followed rim misses.
    #[default]
    Ghost,
}

/// In a rim vertex's weights ([`Tissue::rim_weights`]), the vertex's own fixed node,
/// which holds a constant: a ghost-following vertex is an affine, not a linear,
/// function of the centres, as the exterior does not translate with the patch.
pub const RIM_ANCHOR: usize = usize::MAX;

/// Node `j` of a rim vertex's weights, with [`RIM_ANCHOR`] read as the vertex's own node.
pub(crate) fn anchored(j: usize, own: usize) -> usize {
    if j == RIM_ANCHOR {
        own
    } else {
        j
    }
}

/// Every parameter of the model: the material, remodelling, purse-string, boundary and
/// effects sections as configured, and what the geometry sets (in lengths, not cell sizes).
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub material: MaterialParams,
    pub remodel: RemodelParams,
    pub purse_string: PurseStringParams,
    /// α of Appendix A: secondary boundary vertices per unit arc length.
    pub arc_density: f64,
    /// What holds the outer edge and what the far field carries (`[boundary]`).
    pub boundary: BoundaryParams,
    /// The candidate effects: drag, fluidisation (its length in cell sizes) and the
    /// shrinking reference area.
    pub effects: protocol::EffectsParams,
    /// Nearest-neighbour spacing of the lattice the tissue was made from: sets ℓ₀ of the
    /// per-length law.
    pub cell_size: f64,
}

/// ℓ₀ of the per-length law for each bar group (docs/MODEL.md §2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceLengths {
    pub nodal: f64,
    pub vertex: f64,
}

impl Default for Params {
    /// Table 1, one cell per unit length, the far field, no effects.
    fn default() -> Self {
        Self {
            material: MaterialParams::default(),
            remodel: RemodelParams::default(),
            purse_string: PurseStringParams::default(),
            arc_density: 1.0,
            boundary: BoundaryParams::default(),
            effects: protocol::EffectsParams::default(),
            cell_size: 1.0,
        }
    }
}

impl Params {
    /// The model's parameters from the sections of a run: the material, remodelling,
    /// purse-string, boundary and effects sections as they are, and the lattice
    /// converted to lengths: `cell_size` is the lattice spacing and `arc_vertices` α in
    /// boundary vertices per cell size.
    pub fn from_sections(
        material: MaterialParams,
        remodel: RemodelParams,
        purse_string: PurseStringParams,
        boundary: BoundaryParams,
        effects: protocol::EffectsParams,
        cell_size: f64,
        arc_vertices: f64,
    ) -> Self {
        Params {
            material,
            remodel,
            purse_string,
            arc_density: arc_vertices / cell_size,
            boundary,
            effects,
            cell_size,
        }
    }

    /// The homeostatic rest lengths of the regular hexagonal lattice of spacing
    /// `cell_size`: nodal bars s/(1 + ε_D), junctions (s/√3)/(1 + ε_V). With these the two
    /// readings of Eq (7) give every bar of that lattice the same tension.
    pub fn reference_lengths(&self) -> ReferenceLengths {
        let m = &self.material;
        ReferenceLengths {
            nodal: self.cell_size / (1.0 + m.eps_d),
            vertex: self.cell_size / (3f64.sqrt() * (1.0 + m.eps_v)),
        }
    }
}

#[derive(Debug, Error)]
pub enum ModelError {
    #[error("mesh: {0}")]
    Mesh(#[from] crate::mesh::MeshError),
    #[error("element: {0}")]
    Element(#[from] crate::elements::ElementError),
    #[error("assembly: {0}")]
    Assembly(#[from] crate::assembly::AssemblyError),
    #[error("the wound circle (centre ({cx}, {cy}), radius {radius}) {what}")]
    Wound {
        cx: f64,
        cy: f64,
        radius: f64,
        what: String,
    },
    #[error("{0}")]
    Geometry(String),
    /// [`Tissue::new_interruptible`] was told to stop while the tissue was built.
    #[error("interrupted while the tissue was built")]
    Interrupted,
    #[error("{}: {reason}", describe_step(*time, *dt, *cuts))]
    Step {
        time: f64,
        dt: f64,
        cuts: usize,
        reason: String,
    },
}

fn describe_step(time: f64, dt: f64, cuts: usize) -> String {
    if dt == 0.0 {
        format!("the instantaneous (Δt = 0) solve at t = {time} s failed")
    } else {
        format!("step at t = {time} s with dt = {dt} s failed after {cuts} cuts")
    }
}

/// Where the ablation was, for effects that depend on the distance to the wound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WoundSite {
    pub centre: Vector2<f64>,
    pub radius: f64,
}

/// A boundary vertex y_b: an independent degree of freedom with a stable identity.
pub type BoundaryId = u64;

/// The tissue: geometry, topology and internal state.
#[derive(Clone)]
pub struct Tissue {
    pub params: Params,
    pub centres: Vec<Vector2<f64>>,
    pub mesh: Triangulation,
    pub loops: Vec<Loop>,
    pub boundary_positions: BTreeMap<BoundaryId, Vector2<f64>>,
    next_boundary_id: BoundaryId,
    /// Rest lengths of nodal bars by sorted node pair.
    pub nodal_rest: BTreeMap<(usize, usize), f64>,
    /// Rest lengths of vertex bars by sorted pair of vertex keys.
    pub vertex_rest: BTreeMap<(build::VertexKey, build::VertexKey), f64>,
    /// Reference areas A₀ by cell (the area at construction or ablation).
    pub reference_area: Vec<f64>,
    /// Multiplier on every A₀ (target-area change effect).
    pub area_scale: f64,
    /// Contractility of the purse-string bars on the wound edge, once active.
    pub purse_contractility: Option<f64>,
    /// Contractility of the nodal bars from a wound-edge cell to a cell off the edge, from
    /// the cut on (`wound.edge_cytoplasm = "relaxed_contractility"`, docs/MODEL.md §7);
    /// None: ε_D, as every other nodal bar. Every rebuild applies it to the wound edge of
    /// the moment ([`Tissue::set_edge_nodal_contractility`]).
    pub edge_nodal_contractility: Option<f64>,
    pub wound: Option<WoundSite>,
    /// Topology changes so far (GDT flips and boundary intercalations).
    pub n_remodel: usize,
    /// The far field's supports by outer node, attached at ablation.
    pub far_field: BTreeMap<SupportKey, crate::elements::MaxwellSupport>,
    /// Rim vertices that follow the centres (`FarFieldRim::Follow` or `Ghost`): their
    /// weights over cell centres, set at ablation; a weight on [`RIM_ANCHOR`] is one on the
    /// vertex's own fixed node, whose position (in `boundary_positions`) is then that
    /// constant, not the vertex's.
    pub rim_weights: BTreeMap<BoundaryId, Vec<(usize, f64)>>,
    /// While the cut is released by continuation: the force the ablated cells exerted on
    /// each node, and the fraction of it still applied (`release.rs`).
    pub cut_loads: BTreeMap<SupportKey, Vector2<f64>>,
    pub cut_load_scale: f64,
    /// The element groups built from the state above.
    pub system: TissueSystem,
    /// The mesh's adjacency as the last remodel left it (a cache, not state: rebuilt
    /// whenever the mesh's triangles are not its own).
    gdt_adjacency: crate::mesh::AdjacencyCache,
}

impl Tissue {
    /// The wound loop, if the tissue has one.
    pub fn wound_loop(&self) -> Option<&Loop> {
        self.loops.iter().find(|l| l.kind == LoopKind::Wound)
    }

    fn fresh_boundary_id(&mut self) -> BoundaryId {
        self.next_boundary_id += 1;
        self.next_boundary_id
    }

    /// Positions of all DOF nodes in the order of the current build: cell centres, then
    /// boundary vertices.
    pub fn positions(&self) -> &[Vector2<f64>] {
        &self.system.x
    }
}
