//! Topology changes: graded-Delaunay flips and boundary intercalation (Eq 3); ablation is
//! in `ablation.rs`.

use super::epm::{self, EpmReport};
use super::geometry::{barycentre, reflect, LoopKind};
use super::{BarRole, IntercalationVertex, JoinedSides, ModelError, ThreeCellRing, Tissue};
use crate::elements::Vector2;
use crate::materials::MaxwellState;

/// Topology changes made between two steps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RemodelReport {
    pub flips: usize,
    pub intercalations: usize,
    /// The last three wound-edge cells met and the hole was filled.
    pub closed: bool,
    pub epm: Option<EpmReport>,
}

impl RemodelReport {
    pub fn changes(&self) -> usize {
        self.flips + self.intercalations + usize::from(self.closed)
    }

    /// Adds a later round's changes to this one's.
    pub fn absorb(&mut self, later: RemodelReport) {
        self.flips += later.flips;
        self.intercalations += later.intercalations;
        self.closed |= later.closed;
        if let Some(e) = later.epm {
            self.epm.get_or_insert_with(EpmReport::default).add(&e);
        }
    }
}

/// The point halfway along a polyline, by arc length.
fn arc_length_midpoint(points: &[Vector2<f64>]) -> Vector2<f64> {
    let total: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let mut left = 0.5 * total;
    for w in points.windows(2) {
        let d = (w[1] - w[0]).norm();
        if d >= left && d > 0.0 {
            return w[0] + (w[1] - w[0]) * (left / d);
        }
        left -= d;
    }
    points[points.len() - 1]
}

fn orient(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> f64 {
    robust::orient2d(
        robust::Coord { x: a.x, y: a.y },
        robust::Coord { x: b.x, y: b.y },
        robust::Coord { x: c.x, y: c.y },
    )
}

impl Tissue {
    /// Graded-Delaunay flips of the cell-centre triangulation and, on the wound edge and a
    /// free outer edge, the boundary intercalation of Eq (3): at most one cell per loop,
    /// the one with the smallest l/P below 0.1 (1.5 − δ), leaves it per call, because several at once
    /// move the new boundary vertices too far from equilibrium for the next solve (and an
    /// elastic Δt = 0 re-equilibration in between does not converge). After each change
    /// the groups are rebuilt and the new bars mapped (EPM).
    pub fn remodel(&mut self) -> Result<RemodelReport, ModelError> {
        self.sync_state();
        let mut report = self.gdt_flips(None)?;
        let threshold = 0.1 * (1.5 - self.params.remodel.delta);
        if let Some(li) = self.loops.iter().position(|l| l.kind == LoopKind::Wound) {
            let last_three = self.loops[li].len() <= 3;
            match self.params.remodel.three_cell_ring {
                ThreeCellRing::Filled if last_three => {
                    self.sync_state();
                    self.close_wound(li)?;
                    report.closed = true;
                    self.apply_change(&mut report, 1)?;
                }
                ThreeCellRing::Kept if last_three => {}
                _ => self.intercalate_one(li, threshold, &mut report)?,
            }
        }
        // Eq (3) holds on every free edge: on a free outer boundary too. A clamped or
        // far-field edge is held node by node, so its cells stay where they are.
        if self.params.boundary.outer == super::OuterBoundary::Free {
            if let Some(li) = self.loops.iter().position(|l| l.kind == LoopKind::Outer) {
                self.intercalate_one(li, threshold, &mut report)?;
            }
        }
        Ok(report)
    }

    /// Eq (3) on loop `li`: the best candidate below `threshold`, if any, leaves it; failing
    /// that, a cell at a vanishing edge of the loop does.
    fn intercalate_one(
        &mut self,
        li: usize,
        threshold: f64,
        report: &mut RemodelReport,
    ) -> Result<(), ModelError> {
        let below = self
            .intercalation_candidates(li, threshold)
            .first()
            .copied();
        if let Some(k) = below.or_else(|| self.short_edge_candidate(li)) {
            self.sync_state();
            self.intercalate(li, k)?;
            report.intercalations += 1;
            let at_line_strain = self.params.remodel.joined_sides == JoinedSides::Redressed;
            self.apply_change_with(report, 1, at_line_strain, None)?;
        }
        Ok(())
    }

    fn apply_change(&mut self, report: &mut RemodelReport, n: usize) -> Result<(), ModelError> {
        self.apply_change_with(report, n, false, None)
    }

    /// The graded-Delaunay flips alone, at a state part of the way along an instantaneous
    /// response whose end tangles the mesh (docs/MODEL.md §4, "Along a response"): the
    /// connectivity follows the motion as it would have between steps, and the new bars
    /// are mapped to keep the residual the old connectivity has here, since this state
    /// is not an equilibrium. Eq (3) waits for the response's end.
    pub fn flip_along_response(&mut self) -> Result<RemodelReport, ModelError> {
        self.sync_state();
        let reference = epm::residual(&mut self.system)?;
        self.gdt_flips(Some(&reference))
    }

    /// The graded-Delaunay flips (Eq 1) at the synced positions, the groups rebuilt and
    /// the new bars mapped towards `reference` (none: equilibrium) if any edge flipped.
    fn gdt_flips(&mut self, reference: Option<&[f64]>) -> Result<RemodelReport, ModelError> {
        let flips = self.mesh.gdt_with(
            &self.centres,
            self.params.remodel.delta,
            &mut self.gdt_adjacency,
        )?;
        let mut report = RemodelReport {
            flips: flips.len(),
            ..RemodelReport::default()
        };
        if report.flips > 0 {
            self.apply_change_with(&mut report, flips.len(), false, reference)?;
        }
        Ok(report)
    }

    /// Rebuilds after `n` changes and maps the new bars (towards the residual `reference`,
    /// none: equilibrium); with `at_line_strain` the new free-side bars first take their
    /// line's strain ([`Tissue::start_arcs_at_line_strain`]).
    fn apply_change_with(
        &mut self,
        report: &mut RemodelReport,
        n: usize,
        at_line_strain: bool,
        reference: Option<&[f64]>,
    ) -> Result<(), ModelError> {
        self.n_remodel += n;
        let pressure = self.params.remodel.area_target == super::AreaTarget::Pressure;
        let before = pressure.then(|| self.cell_areas());
        self.rebuild()?;
        if let Some(before) = before {
            self.preserve_pressures(&before)?;
        }
        if at_line_strain {
            self.start_arcs_at_line_strain();
        }
        let e = epm::map(&mut self.system, reference)?;
        self.system.new_nodal.clear();
        self.system.new_vertex.clear();
        report.epm.get_or_insert_with(EpmReport::default).add(&e);
        Ok(())
    }

    /// (A, A₀) of every cell in the current build.
    fn cell_areas(&self) -> Vec<(f64, f64)> {
        let b = &self.system;
        (0..b.cells.elements.len())
            .map(|i| (b.cell_area(i), b.cells.elements[i].reference_area))
            .collect()
    }

    /// A topology change redraws the polygons of the cells it touches (their vertices are
    /// barycentres of other triangles), which moves their areas away from the targets
    /// without any deformation of the tissue. For each such cell the reference area is
    /// mapped so that the area pressure dW_A/dA = λ_A (A − A₀)/A₀² is what it was before
    /// the change: the area part of the equilibrium-preserving mapping.
    fn preserve_pressures(&mut self, before: &[(f64, f64)]) -> Result<(), ModelError> {
        let after = self.cell_areas();
        for (i, (&(a, a0), &(a_new, _))) in before.iter().zip(&after).enumerate() {
            if (a_new - a).abs() <= 1e-12 * a.abs() {
                continue;
            }
            let q = (a - a0) / (a0 * a0);
            // The root of q A₀² + A₀ − A = 0 that tends to A as q → 0, in the form without
            // cancellation.
            let a0_new = 2.0 * a_new / (1.0 + (1.0 + 4.0 * q * a_new).sqrt());
            // No root when the cell was so compressed that no target keeps its pressure
            // at the redrawn area: say so rather than leave the target as it was.
            if !(a0_new.is_finite() && a0_new > 0.0) {
                return Err(ModelError::Geometry(format!(
                    "cell {i}: no reference area keeps its area pressure after a topology \
                     change (area {a} → {a_new}, reference area {a0})"
                )));
            }
            self.reference_area[i] = a0_new / self.area_scale;
            self.system.cells.elements[i].reference_area = a0_new;
        }
        Ok(())
    }

    /// l/P of Eq (3) for boundary cell k of loop `li`: the length of its free side over its
    /// perimeter, at the positions of the last sync (the committed state).
    pub fn side_ratio(&self, li: usize, k: usize) -> f64 {
        let l = &self.loops[li];
        let side: Vec<Vector2<f64>> = l
            .side(k)
            .iter()
            .map(|id| self.boundary_positions[id])
            .collect();
        let side_len: f64 = side.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let poly = self.system.cells.points(l.nodes[k], &self.system.x);
        let perim: f64 = (0..poly.len())
            .map(|i| (poly[(i + 1) % poly.len()] - poly[i]).norm())
            .sum();
        side_len / perim
    }

    /// Boundary cells of loop `li` whose boundary-side/perimeter ratio is under the
    /// threshold and whose closing triangle would be positively oriented, smallest ratio
    /// first, no two neighbours on the loop.
    fn intercalation_candidates(&self, li: usize, threshold: f64) -> Vec<usize> {
        let l = &self.loops[li];
        let n = l.len();
        let mut found: Vec<(f64, usize)> = Vec::new();
        for k in 0..n {
            let ratio = self.side_ratio(li, k);
            if ratio < threshold && self.closes_positively(li, k) {
                found.push((ratio, k));
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut taken: Vec<usize> = Vec::new();
        for (_, k) in found {
            let near = |j: usize| j == k || (j + 1) % n == k || (k + 1) % n == j;
            if !taken.iter().any(|&j| near(j)) {
                taken.push(k);
            }
        }
        taken
    }

    /// Whether the triangle that takes boundary cell k out of loop `li` (cell, prev, next)
    /// would be positively oriented.
    fn closes_positively(&self, li: usize, k: usize) -> bool {
        let l = &self.loops[li];
        let n = l.len();
        let (cell, prev, next) = (l.nodes[k], l.nodes[(k + n - 1) % n], l.nodes[(k + 1) % n]);
        orient(self.centres[cell], self.centres[prev], self.centres[next]) > 0.0
    }

    /// The cell that leaves loop `li` because the loop's shortest cell-centre edge, relative
    /// to its two cells' smaller size √A, is under `remodel.short_ring_edge` (docs/MODEL.md
    /// §5a): of the edge's two cells the one with the smaller l/P whose closing triangle is
    /// positively oriented. At steady state a Maxwell bar's tension does not depend on its
    /// length, so how a free edge is shared among its nodal bars is neutral and on a
    /// disordered edge one bar can drift to nothing; no flip can remove a boundary edge.
    fn short_edge_candidate(&self, li: usize) -> Option<usize> {
        let fraction = self.params.remodel.short_ring_edge;
        if fraction <= 0.0 {
            return None;
        }
        let l = &self.loops[li];
        let n = l.len();
        let b = &self.system;
        let size = |cell: usize| b.cell_area(cell).max(0.0).sqrt();
        let mut shortest: Option<(f64, usize)> = None;
        for k in 0..n {
            let (a, c) = (l.nodes[k], l.nodes[(k + 1) % n]);
            let relative = (self.centres[a] - self.centres[c]).norm() / size(a).min(size(c));
            if relative < fraction && shortest.is_none_or(|(s, _)| relative < s) {
                shortest = Some((relative, k));
            }
        }
        let (_, k) = shortest?;
        let mut ends = [k, (k + 1) % n];
        ends.sort_by(|&i, &j| self.side_ratio(li, i).total_cmp(&self.side_ratio(li, j)));
        ends.into_iter().find(|&k| self.closes_positively(li, k))
    }

    /// Closes boundary cell k of loop `li` out of the loop (Fig 2): triangle (cell, prev,
    /// next), a new primary vertex on the new edge, the old primaries and the cell's arc
    /// removed. Both kinds of loop run with the tissue on their left, so the same triangle
    /// is positively oriented on either.
    fn intercalate(&mut self, li: usize, k: usize) -> Result<(), ModelError> {
        let l = &self.loops[li];
        let n = l.len();
        let (cell, prev, next) = (l.nodes[k], l.nodes[(k + n - 1) % n], l.nodes[(k + 1) % n]);
        let tri = [cell, prev, next];
        let side: Vec<Vector2<f64>> = l
            .side(k)
            .iter()
            .map(|id| self.boundary_positions[id])
            .collect();
        let t = self.mesh.close_boundary_node(&self.centres, cell)?;
        if self.mesh.triangles()[t] != tri {
            return Err(ModelError::Geometry(format!(
                "boundary loop and mesh disagree at cell {cell}: the mesh closed it with \
                 triangle {:?}, the loop expects {tri:?}",
                self.mesh.triangles()[t]
            )));
        }
        let (a, b) = (self.centres[prev], self.centres[next]);
        let p = match self.params.remodel.intercalation_vertex {
            IntercalationVertex::Reflection => reflect(barycentre(&self.centres, tri), a, b),
            IntercalationVertex::SideMidpoint => {
                let m = arc_length_midpoint(&side);
                // The new primary must lie beyond the new boundary edge (prev, next), as a
                // reflection does. A side folded back behind that edge is mirrored across
                // it, the nearest such point to the side it replaces; only a side exactly
                // on the edge falls back to Appendix A's reflected barycentre.
                let mirrored = reflect(m, a, b);
                if orient(b, a, m) > 0.0 {
                    m
                } else if orient(b, a, mirrored) > 0.0 {
                    mirrored
                } else {
                    reflect(barycentre(&self.centres, tri), a, b)
                }
            }
        };
        let id = self.fresh_boundary_id();
        self.boundary_positions.insert(id, p);
        let l = &mut self.loops[li];
        let mut gone = vec![l.primaries[(k + n - 1) % n], l.primaries[k]];
        gone.extend(&l.arcs[k]);
        l.primaries[(k + n - 1) % n] = id;
        l.primaries.remove(k);
        l.arcs.remove(k);
        l.nodes.remove(k);
        for g in gone {
            self.boundary_positions.remove(&g);
        }
        if self.params.remodel.joined_sides == JoinedSides::Redressed {
            let n = self.loops[li].len();
            self.redress_side(li, (k + n - 1) % n)?;
            self.redress_side(li, k % n)?;
        }
        Ok(())
    }

    /// Gives every new free-side bar the mean strain of the old free-side bars of its
    /// loop (wound or outer), and takes it out of the EPM: a redressed side continues its
    /// line, whose bars all carry one tension at one strain under the per-length law.
    fn start_arcs_at_line_strain(&mut self) {
        let b = &mut self.system;
        let loop_of = |role: &BarRole| match role {
            BarRole::Arc { wound, .. } => Some(*wound),
            _ => None,
        };
        let mut strain = [(0.0, 0usize); 2];
        for (i, (bar, role)) in b.vertex.elements.iter().zip(&b.vertex_roles).enumerate() {
            if let (Some(w), false) = (loop_of(role), b.new_vertex.contains(&i)) {
                let p = b.vertex.points(i, &b.x);
                let s = &mut strain[usize::from(w)];
                s.0 += bar.length_at(&p) / bar.state.rest_length - 1.0;
                s.1 += 1;
            }
        }
        let mut mapped = Vec::new();
        for &i in &b.new_vertex {
            match loop_of(&b.vertex_roles[i]).map(|w| strain[usize::from(w)]) {
                Some((sum, count)) if count > 0 => {
                    let p = b.vertex.points(i, &b.x);
                    let length = b.vertex.elements[i].length_at(&p);
                    let rest_length = length / (1.0 + sum / count as f64);
                    b.vertex.elements[i].state = MaxwellState { rest_length };
                }
                _ => mapped.push(i),
            }
        }
        b.new_vertex = mapped;
    }

    /// The last three wound-edge cells meet: the hole becomes a triangle.
    fn close_wound(&mut self, li: usize) -> Result<(), ModelError> {
        let l = self.loops.remove(li);
        for id in l.polygon() {
            self.boundary_positions.remove(&id);
        }
        self.mesh.close_hole(&self.centres, &l.nodes)?;
        Ok(())
    }
}
