//! The model: a honeycomb patch of seven cells held to the substrate by slipping
//! adhesions, whose centre cell contracts. Built from the core's parts (an area element, a
//! bar per junction with the new law, the new adhesion element), solved by its Newton and
//! stepped in time by its driver.

use crate::anchor::Anchor;
use crate::junction::StiffeningJunction;
use epimech_core::assembly::{Assembler, ElementSet, Group};
use epimech_core::dofs::DofMap;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::{polygon_area, AreaCell, Bar, Stencil, Vector2};
use epimech_core::linsolve::LinearSolve;
use epimech_core::newton::{solve, NewtonOptions, NewtonReport, SystemError};
use epimech_core::stepping::Evolving;
use std::collections::{BTreeMap, BTreeSet};

pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The patch's parameters (dimensionless: lengths in units of a cell's side).
#[derive(Clone, Copy, Debug)]
pub struct Parameters {
    /// λ_A of every cell's area element.
    pub area_penalty: f64,
    pub junction: StiffeningJunction,
    /// k and β of every vertex's adhesion.
    pub adhesion_stiffness: f64,
    pub slip_rate: f64,
    /// The centre cell's reference area as a fraction of its area: < 1 contracts it.
    pub contraction: f64,
}

impl Default for Parameters {
    fn default() -> Self {
        Self {
            area_penalty: 1.0,
            junction: StiffeningJunction {
                stiffness: 1.0,
                rest_length: 1.0,
                stiffening: 4.0,
            },
            adhesion_stiffness: 0.5,
            slip_rate: 0.2,
            contraction: 0.8,
        }
    }
}

/// The corners of a centre cell and its six neighbours: regular hexagons of side 1,
/// corners counter-clockwise, shared corners merged. Returns (vertices, cells).
pub fn honeycomb() -> (Vec<Vector2<f64>>, Vec<Vec<usize>>) {
    let at =
        |deg: f64, r: f64| Vector2::new(r * deg.to_radians().cos(), r * deg.to_radians().sin());
    let centres =
        std::iter::once(Vector2::zeros()).chain((0..6).map(|k| at(60.0 * k as f64, 3f64.sqrt())));
    let (mut vertices, mut cells) = (Vec::new(), Vec::new());
    // Corners are merged by position rounded to 1e-9: exact for shared corners, which
    // the formula gives up to rounding.
    let mut index = BTreeMap::new();
    for c in centres {
        let corners = (0..6)
            .map(|j| {
                let p = c + at(30.0 + 60.0 * j as f64, 1.0);
                let key = ((p.x * 1e9).round() as i64, (p.y * 1e9).round() as i64);
                *index.entry(key).or_insert_with(|| {
                    vertices.push(p);
                    vertices.len() - 1
                })
            })
            .collect();
        cells.push(corners);
    }
    (vertices, cells)
}

/// The patch: vertex positions, its three groups of elements and their assembler.
pub struct Patch {
    pub x: Vec<Vector2<f64>>,
    pub areas: Group<AreaCell>,
    pub junctions: Group<Bar<StiffeningJunction>>,
    pub adhesions: Group<Anchor>,
    assembler: Assembler,
}

impl Patch {
    pub fn new(p: &Parameters) -> Result<Self, Error> {
        let (x, cells) = honeycomb();
        let mut areas = Group::new();
        for (i, corners) in cells.iter().enumerate() {
            let pts: Vec<_> = corners.iter().map(|&v| x[v]).collect();
            let scale = if i == 0 { p.contraction } else { 1.0 };
            let cell = AreaCell::new(p.area_penalty, scale * polygon_area(&pts), corners.len())?;
            areas.push(cell, Stencil::direct(corners));
        }
        let edges: BTreeSet<(usize, usize)> = cells
            .iter()
            .flat_map(|c| (0..c.len()).map(move |k| (c[k], c[(k + 1) % c.len()])))
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        let mut junctions = Group::new();
        for (a, b) in edges {
            junctions.push(Bar::new(p.junction, ())?, Stencil::direct(&[a, b]));
        }
        let mut adhesions = Group::new();
        for (v, &anchor) in x.iter().enumerate() {
            let adhesion = Anchor::new(p.adhesion_stiffness, p.slip_rate, anchor)?;
            adhesions.push(adhesion, Stencil::direct(&[v]));
        }
        // The adhesions hold every rigid motion, so every component is free.
        let dofs = DofMap::all_free(x.len());
        let assembler = Assembler::new(dofs, &[&areas, &junctions, &adhesions])?;
        Ok(Self {
            x,
            areas,
            junctions,
            adhesions,
            assembler,
        })
    }

    /// The area of cell `c` at the current positions.
    pub fn area(&self, c: usize) -> f64 {
        polygon_area(&self.areas.points(c, &self.x))
    }

    /// The largest force an adhesion pulls its vertex with.
    pub fn max_adhesion_force(&self) -> f64 {
        let a = &self.adhesions;
        (0..a.len())
            .map(|i| a.elements[i].force(a.points(i, &self.x)[0]).norm())
            .fold(0.0, f64::max)
    }

    /// The instantaneous (Δt = 0) response, solved by hand as a host that drives Newton
    /// itself would: the step's system, Newton, then accept and commit.
    pub fn respond<L: LinearSolve>(
        &mut self,
        options: &NewtonOptions,
        linear: &mut L,
    ) -> Result<NewtonReport, Error> {
        let (mut system, mut u) = self.step_system(0.0)?;
        let report = solve(&mut system, &mut u, options, linear)?;
        self.accept(&u, 0.0)?;
        self.commit(0.0)?;
        Ok(report)
    }
}

impl Evolving for Patch {
    type Step<'a> = ElementSystem<'a>;
    /// The patch keeps its topology; a model with T1s or ablation rebuilds its groups and
    /// assembler here and reports what changed.
    type Remesh = ();

    fn step_system(&mut self, dt: f64) -> Result<(ElementSystem<'_>, Vec<f64>), SystemError> {
        let sets: Vec<&dyn ElementSet> = vec![&self.areas, &self.junctions, &self.adhesions];
        Ok(ElementSystem::starting_at(
            &mut self.assembler,
            sets,
            self.x.clone(),
            dt,
        ))
    }

    /// Refuses a solution with a cell turned inside out: the energy has minima there too.
    fn accept(&mut self, u: &[f64], _dt: f64) -> Result<(), String> {
        let mut x = self.x.clone();
        self.assembler.dofs().scatter(u, &mut x);
        for c in 0..self.areas.len() {
            let a = polygon_area(&self.areas.points(c, &x));
            if a <= 0.0 {
                return Err(format!("cell {c} turned inside out (area {a:.3e})"));
            }
        }
        self.x = x;
        Ok(())
    }

    fn commit(&mut self, dt: f64) -> Result<(), SystemError> {
        self.areas.commit(&self.x, dt)?;
        self.junctions.commit(&self.x, dt)?;
        self.adhesions.commit(&self.x, dt)?;
        Ok(())
    }

    fn remesh(&mut self, _time: f64) -> Result<(), SystemError> {
        Ok(())
    }
}
