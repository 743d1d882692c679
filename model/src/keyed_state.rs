//! The tissue's keyed state as plain, serialisable data: what a checkpoint of a run
//! stores to rebuild the tissue exactly (docs/PERFORMANCE.md, resumable runs).
//!
//! A tissue rebuilt from its keyed state steps on bit for bit, with one exception: the
//! bars' rates (γ times the fluidisation factor) are frozen at each build from the
//! positions then, and a rebuild would take them from the positions now. So the state
//! also carries every bar's rate, keyed like its rest length, and the rebuild puts them
//! back.

use crate::build::{TissueSystem, VertexKey};
use crate::elements::{MaxwellSupport, SupportBranch, Vector2};
use crate::geometry::{Loop, LoopKind};
use crate::mesh::Triangulation;
use crate::{BoundaryId, ModelError, Params, SupportKey, Tissue, WoundSite};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

type Point = [f64; 2];

fn point(p: Vector2<f64>) -> Point {
    [p.x, p.y]
}

fn vector(p: Point) -> Vector2<f64> {
    Vector2::new(p[0], p[1])
}

/// A boundary loop: its kind, cells, primary vertices and arcs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct LoopState {
    wound: bool,
    nodes: Vec<usize>,
    primaries: Vec<BoundaryId>,
    arcs: Vec<Vec<BoundaryId>>,
}

/// One viscoelastic branch of a far-field support.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct BranchState {
    stiffness: f64,
    rate: f64,
    anchor: Point,
}

/// A far-field support: its branches, constant load and origin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct SupportState {
    branches: Vec<BranchState>,
    load: Point,
    origin: Point,
}

/// Everything a [`Tissue`] is made of but its parameters, which come from the run's
/// configuration: [`Tissue::keyed_state`] takes it, [`Tissue::from_keyed_state`] rebuilds
/// the tissue from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyedState {
    centres: Vec<Point>,
    n_nodes: usize,
    triangles: Vec<[usize; 3]>,
    loops: Vec<LoopState>,
    boundary_positions: Vec<(BoundaryId, Point)>,
    next_boundary_id: BoundaryId,
    nodal_rest: Vec<((usize, usize), f64)>,
    vertex_rest: Vec<((VertexKey, VertexKey), f64)>,
    /// The rate of every bar as built (γ times its fluidisation factor), keyed by bar.
    nodal_rate: Vec<((usize, usize), f64)>,
    vertex_rate: Vec<((VertexKey, VertexKey), f64)>,
    reference_area: Vec<f64>,
    area_scale: f64,
    purse_contractility: Option<f64>,
    /// Absent from the states of earlier versions, which had no such contractility.
    #[serde(default)]
    edge_nodal_contractility: Option<f64>,
    wound: Option<(Point, f64)>,
    n_remodel: usize,
    far_field: Vec<(SupportKey, SupportState)>,
    rim_weights: Vec<(BoundaryId, Vec<(usize, f64)>)>,
    cut_loads: Vec<(SupportKey, Point)>,
    cut_load_scale: f64,
}

fn support_state(s: &MaxwellSupport) -> SupportState {
    SupportState {
        branches: s
            .branches
            .iter()
            .map(|b| BranchState {
                stiffness: b.stiffness,
                rate: b.rate,
                anchor: point(b.anchor),
            })
            .collect(),
        load: point(s.load),
        origin: point(s.origin),
    }
}

fn support(s: &SupportState) -> Result<MaxwellSupport, ModelError> {
    let branches = s
        .branches
        .iter()
        .map(|b| SupportBranch {
            stiffness: b.stiffness,
            rate: b.rate,
            anchor: vector(b.anchor),
        })
        .collect();
    let mut m = MaxwellSupport::new(branches, vector(s.load))?;
    m.origin = vector(s.origin);
    Ok(m)
}

/// The bars' rates in build order, keyed.
/// A value of every bar, keyed by bar and sorted by key, as the keyed maps hold them.
fn per_bar<K: Ord + Copy>(
    keys: &[K],
    bars: &[crate::elements::Bar<crate::BarLaw>],
    value: fn(&crate::elements::Bar<crate::BarLaw>) -> f64,
) -> Vec<(K, f64)> {
    let by_key: BTreeMap<K, f64> = keys.iter().zip(bars).map(|(&k, b)| (k, value(b))).collect();
    by_key.into_iter().collect()
}

fn rest(b: &crate::elements::Bar<crate::BarLaw>) -> f64 {
    b.state.rest_length
}

fn rate(b: &crate::elements::Bar<crate::BarLaw>) -> f64 {
    b.material.maxwell().rate
}

/// Puts the stored rates back on the bars of a rebuild, which must have the same bars.
fn restore_rates<K: Ord + Copy + std::fmt::Debug>(
    what: &str,
    keys: &[K],
    bars: &mut [crate::elements::Bar<crate::BarLaw>],
    stored: &[(K, f64)],
) -> Result<(), ModelError> {
    let stored: BTreeMap<K, f64> = stored.iter().copied().collect();
    if stored.len() != keys.len() {
        return Err(ModelError::Geometry(format!(
            "the keyed state holds {} {what} rates, its rebuild {} {what} bars",
            stored.len(),
            keys.len()
        )));
    }
    for (k, bar) in keys.iter().zip(bars) {
        let rate = stored.get(k).ok_or_else(|| {
            ModelError::Geometry(format!("the keyed state has no rate for {what} bar {k:?}"))
        })?;
        bar.material.maxwell_mut().rate = *rate;
    }
    Ok(())
}

impl Tissue {
    /// The keyed state as [`Tissue::sync_state`] would leave it, with every bar's rate:
    /// taken from the element groups, the tissue itself unchanged.
    pub fn keyed_state(&self) -> KeyedState {
        let b = &self.system;
        let mut boundary_positions = self.boundary_positions.clone();
        for (k, id) in b.boundary_ids.iter().enumerate() {
            boundary_positions.insert(*id, b.x[b.n_cells + k]);
        }
        let mut far_field = self.far_field.clone();
        for (key, s) in b.support_keys.iter().zip(&b.support.elements) {
            far_field.insert(*key, s.clone());
        }
        KeyedState {
            centres: b.x[..b.n_cells].iter().map(|&p| point(p)).collect(),
            n_nodes: self.mesh.n_nodes,
            triangles: self.mesh.triangles.clone(),
            loops: self
                .loops
                .iter()
                .map(|l| LoopState {
                    wound: l.kind == LoopKind::Wound,
                    nodes: l.nodes.clone(),
                    primaries: l.primaries.clone(),
                    arcs: l.arcs.clone(),
                })
                .collect(),
            boundary_positions: boundary_positions
                .into_iter()
                .map(|(id, p)| (id, point(p)))
                .collect(),
            next_boundary_id: self.next_boundary_id,
            nodal_rest: per_bar(&b.nodal_keys, &b.nodal.elements, rest),
            vertex_rest: per_bar(&b.vertex_keys, &b.vertex.elements, rest),
            nodal_rate: per_bar(&b.nodal_keys, &b.nodal.elements, rate),
            vertex_rate: per_bar(&b.vertex_keys, &b.vertex.elements, rate),
            reference_area: self.reference_area.clone(),
            area_scale: self.area_scale,
            purse_contractility: self.purse_contractility,
            edge_nodal_contractility: self.edge_nodal_contractility,
            wound: self.wound.map(|w| (point(w.centre), w.radius)),
            n_remodel: self.n_remodel,
            far_field: far_field
                .iter()
                .map(|(&k, s)| (k, support_state(s)))
                .collect(),
            rim_weights: self
                .rim_weights
                .iter()
                .map(|(&k, w)| (k, w.clone()))
                .collect(),
            cut_loads: self
                .cut_loads
                .iter()
                .map(|(&k, &g)| (k, point(g)))
                .collect(),
            cut_load_scale: self.cut_load_scale,
        }
    }

    /// The tissue of `params` whose keyed state is `s`, its element groups built from it
    /// and its bars given their stored rates: the tissue [`Tissue::keyed_state`] was
    /// taken of, to step on bit for bit. A state that does not make a tissue (a
    /// triangulation or loop that does not fit, a bar without a rate) is an error.
    pub fn from_keyed_state(params: Params, s: KeyedState) -> Result<Tissue, ModelError> {
        let mesh = Triangulation {
            n_nodes: s.n_nodes,
            triangles: s.triangles,
        };
        mesh.adjacency()?;
        if s.centres.len() != s.n_nodes || s.reference_area.len() != s.n_nodes {
            return Err(ModelError::Geometry(format!(
                "the keyed state has {} centres and {} reference areas for {} nodes",
                s.centres.len(),
                s.reference_area.len(),
                s.n_nodes
            )));
        }
        let far_field = s
            .far_field
            .iter()
            .map(|(k, st)| Ok((*k, support(st)?)))
            .collect::<Result<_, ModelError>>()?;
        let mut t = Tissue {
            params,
            centres: s.centres.into_iter().map(vector).collect(),
            mesh,
            loops: s.loops.into_iter().map(loop_of).collect(),
            boundary_positions: s
                .boundary_positions
                .into_iter()
                .map(|(id, p)| (id, vector(p)))
                .collect(),
            next_boundary_id: s.next_boundary_id,
            nodal_rest: s.nodal_rest.into_iter().collect(),
            vertex_rest: s.vertex_rest.into_iter().collect(),
            reference_area: s.reference_area,
            area_scale: s.area_scale,
            purse_contractility: s.purse_contractility,
            edge_nodal_contractility: s.edge_nodal_contractility,
            wound: s.wound.map(|(c, radius)| WoundSite {
                centre: vector(c),
                radius,
            }),
            n_remodel: s.n_remodel,
            far_field,
            rim_weights: s.rim_weights.into_iter().collect(),
            cut_loads: s
                .cut_loads
                .into_iter()
                .map(|(k, g)| (k, vector(g)))
                .collect(),
            cut_load_scale: s.cut_load_scale,
            system: TissueSystem::placeholder(),
            gdt_adjacency: Default::default(),
        };
        check_loops(&t)?;
        t.rebuild()?;
        let b = &mut t.system;
        restore_rates("nodal", &b.nodal_keys, &mut b.nodal.elements, &s.nodal_rate)?;
        restore_rates(
            "vertex",
            &b.vertex_keys,
            &mut b.vertex.elements,
            &s.vertex_rate,
        )?;
        Ok(t)
    }
}

fn loop_of(l: LoopState) -> Loop {
    Loop {
        kind: if l.wound {
            LoopKind::Wound
        } else {
            LoopKind::Outer
        },
        nodes: l.nodes,
        primaries: l.primaries,
        arcs: l.arcs,
    }
}

/// The loops' cells exist, each boundary vertex has a position and each rim vertex that
/// follows the centres is on a loop and made of cells that exist, so that the build
/// indexes nothing that is not there.
fn check_loops(t: &Tissue) -> Result<(), ModelError> {
    let n = t.centres.len();
    check_rim_weights(t)?;
    for l in &t.loops {
        if l.primaries.len() != l.nodes.len() || l.arcs.len() != l.nodes.len() {
            return Err(ModelError::Geometry(format!(
                "a boundary loop of the keyed state has {} cells, {} primaries and {} arcs",
                l.nodes.len(),
                l.primaries.len(),
                l.arcs.len()
            )));
        }
        if let Some(&c) = l.nodes.iter().find(|&&c| c >= n) {
            return Err(ModelError::Geometry(format!(
                "a boundary loop of the keyed state names cell {c} of {n}"
            )));
        }
        for id in l.polygon() {
            if !t.boundary_positions.contains_key(&id) {
                return Err(ModelError::Geometry(format!(
                    "boundary vertex {id} of the keyed state has no position"
                )));
            }
        }
    }
    Ok(())
}

fn check_rim_weights(t: &Tissue) -> Result<(), ModelError> {
    let n = t.centres.len();
    let on_loops: BTreeSet<BoundaryId> = t.loops.iter().flat_map(Loop::polygon).collect();
    for (id, weights) in &t.rim_weights {
        if !on_loops.contains(id) {
            return Err(ModelError::Geometry(format!(
                "rim vertex {id} of the keyed state is on no boundary loop"
            )));
        }
        if let Some((c, _)) = weights
            .iter()
            .find(|(c, _)| *c >= n && *c != crate::RIM_ANCHOR)
        {
            return Err(ModelError::Geometry(format!(
                "rim vertex {id} of the keyed state follows cell {c} of {n}"
            )));
        }
        // The anchor is the vertex's own node, whose position holds the row's constant: it
        // enters once, at one.
        let anchors: Vec<f64> = weights
            .iter()
            .filter(|(c, _)| *c == crate::RIM_ANCHOR)
            .map(|&(_, w)| w)
            .collect();
        if let Some(w) = anchors.iter().find(|&&w| w != 1.0) {
            return Err(ModelError::Geometry(format!(
                "rim vertex {id} of the keyed state has its anchor at weight {w}, not 1"
            )));
        }
        if anchors.len() > 1 {
            return Err(ModelError::Geometry(format!(
                "rim vertex {id} of the keyed state has {} anchors, not one",
                anchors.len()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::elements::Vector2;
    use crate::mesh::{hex_disc, Triangulation};
    use crate::{FarFieldRim, ModelError, Params, Tissue};

    /// A wounded tissue in the default far field, whose rim vertices follow the centres
    /// as `rim` says.
    fn far_field_tissue(rim: FarFieldRim) -> Tissue {
        let centres = hex_disc(3, 1.0, 0.1, 3).unwrap();
        let mut tri = Triangulation::delaunay(&centres).unwrap();
        tri.trim_hull(&centres, 4.0).unwrap();
        let mut params = Params::default();
        params.boundary.far_field_rim = rim;
        let mut t = Tissue::new(params, centres, tri).unwrap();
        t.ablate(Vector2::zeros(), 0.5).unwrap();
        t
    }

    #[test]
    fn a_rim_vertex_that_does_not_fit_is_an_error_not_a_panic() {
        for rim in [FarFieldRim::Follow, FarFieldRim::Ghost] {
            let t = far_field_tissue(rim);
            let state = t.keyed_state();
            assert!(
                !state.rim_weights.is_empty(),
                "no rim vertex follows the centres"
            );
            assert!(Tissue::from_keyed_state(t.params.clone(), state.clone()).is_ok());
            // A weight keyed by a boundary vertex on no loop (the build looked it up), and
            // one made of a cell that does not exist.
            let mut off_loop = state.clone();
            off_loop.rim_weights[0].0 = state.next_boundary_id + 7;
            let mut no_cell = state.clone();
            no_cell.rim_weights[0].1[1].0 = state.n_nodes;
            let mut bad = vec![(off_loop, "on no boundary loop"), (no_cell, "follows cell")];
            // A ghost rim's rows carry their vertex's own node as an anchor, at weight 1.
            if rim == FarFieldRim::Ghost {
                let mut half_anchor = state.clone();
                let anchor = half_anchor.rim_weights[0]
                    .1
                    .iter_mut()
                    .find(|(c, _)| *c == crate::RIM_ANCHOR)
                    .expect("a ghost rim row has an anchor");
                anchor.1 = 0.5;
                bad.push((half_anchor, "anchor at weight"));
                let mut two_anchors = state.clone();
                two_anchors.rim_weights[0].1.push((crate::RIM_ANCHOR, 1.0));
                bad.push((two_anchors, "2 anchors"));
            }
            for (bad, why) in bad {
                match Tissue::from_keyed_state(t.params.clone(), bad) {
                    Err(ModelError::Geometry(m)) => assert!(m.contains(why), "{rim:?}: {m}"),
                    other => panic!("expected a geometry error, got {:?}", other.err()),
                }
            }
        }
    }
}
