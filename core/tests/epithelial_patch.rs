//! The framework example (examples/epithelial_patch, the model of docs/FRAMEWORK.md's
//! guide): its new law and element pass the public FD checker at random states, the
//! assembled patch does too, Newton converges quadratically on its instantaneous response,
//! and as the adhesions slip the patch creeps until its cells and junctions alone are in
//! equilibrium (their own residual, assembled here without the adhesions, vanishes).

#[path = "../../examples/epithelial_patch/anchor.rs"]
mod anchor;
#[path = "../../examples/epithelial_patch/junction.rs"]
mod junction;
#[path = "../../examples/epithelial_patch/patch.rs"]
mod patch;

use anchor::Anchor;
use epimech_core::assembly::{Assembler, ElementSet};
use epimech_core::dofs::DofMap;
use epimech_core::elements::{Element, ElementError, LocalEval, Vector2};
use epimech_core::fdcheck::{check_element, check_material, check_system};
use epimech_core::linsolve::LinearSolver;
use epimech_core::newton::NewtonOptions;
use epimech_core::stepping::{step, Evolving, StepOptions};
use patch::{Parameters, Patch};

/// A deterministic stream of numbers in [0, 1) (a 64-bit LCG; no dependency needed).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn between(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// An adhesion with the right energy and the gradient and Hessian of Δt = 0.
struct ForgetsTheSlip(Anchor);

impl Element for ForgetsTheSlip {
    fn n_points(&self) -> usize {
        1
    }
    fn energy(&self, points: &[Vector2<f64>], dt: f64) -> Result<f64, ElementError> {
        self.0.energy(points, dt)
    }
    fn evaluate(
        &self,
        p: &[Vector2<f64>],
        _dt: f64,
        out: &mut LocalEval,
    ) -> Result<(), ElementError> {
        self.0.evaluate(p, 0.0, out)
    }
    fn commit(&mut self, points: &[Vector2<f64>], dt: f64) -> Result<(), ElementError> {
        self.0.commit(points, dt)
    }
}

#[test]
fn the_new_law_and_element_pass_the_fd_check_at_random_states() {
    let p = Parameters::default();
    let mut s = Stream(7);
    for _ in 0..50 {
        let l = s.between(0.6, 1.6) * p.junction.rest_length;
        let r = check_material(&p.junction, &(), l, 0.0, 1e-6).unwrap();
        assert!(r.worst() < 1e-6, "junction at l = {l}: {r}");
        let a = Vector2::new(s.between(-1.0, 1.0), s.between(-1.0, 1.0));
        let point = [Vector2::new(s.between(-1.0, 1.0), s.between(-1.0, 1.0))];
        let adhesion = Anchor::new(s.between(0.1, 2.0), s.between(0.0, 1.0), a).unwrap();
        let dt = s.between(0.0, 5.0);
        let r = check_element(&adhesion, &point, dt, 1e-6).unwrap();
        assert!(r.worst() < 1e-6, "adhesion at dt = {dt}: {r}");
    }
    // The same check catches a derivative that forgets the slip: an adhesion whose force
    // is k(p − a_n), the frozen anchor's, under the slipping anchor's energy.
    let slipping = Anchor::new(1.0, 0.5, Vector2::zeros()).unwrap();
    let r = check_element(
        &ForgetsTheSlip(slipping),
        &[Vector2::new(0.3, -0.2)],
        2.0,
        1e-6,
    );
    assert!(r.unwrap().gradient_error > 0.1);
}

#[test]
fn the_assembled_patch_passes_the_fd_check_away_from_its_start() {
    let mut patch = Patch::new(&Parameters::default()).unwrap();
    let mut s = Stream(11);
    for v in &mut patch.x {
        *v += Vector2::new(s.between(-0.1, 0.1), s.between(-0.1, 0.1));
    }
    let (mut system, u) = patch.step_system(2.0).unwrap();
    let r = check_system(&mut system, &u, 1e-6).unwrap();
    assert!(r.worst() < 1e-6, "{r}");
}

#[test]
fn newton_converges_quadratically_on_the_contraction() {
    let mut patch = Patch::new(&Parameters::default()).unwrap();
    let start = patch.area(0);
    let report = patch
        .respond(&NewtonOptions::default(), &mut LinearSolver::new())
        .unwrap();
    assert!(report.converged && report.iterations() >= 3, "{report:?}");
    assert!(report.final_residual < 1e-12, "{report:?}");
    // Quadratic in the last iterations before round-off: some order near 2.
    let orders = report.convergence_orders();
    assert!(orders.iter().any(|&o| o > 1.9), "{orders:?}");
    // The centre cell contracts, held back by its neighbours and the adhesions.
    let reference = Parameters::default().contraction * start;
    let a = patch.area(0);
    assert!(reference < a && a < start, "{reference} < {a} < {start}");
}

/// max |∂(W_A + W_J)/∂x| over every component: the force the cells and junctions alone
/// leave unbalanced, which the adhesions carry.
fn unbalanced_by_the_cells(patch: &Patch) -> f64 {
    let sets: [&dyn ElementSet; 2] = [&patch.areas, &patch.junctions];
    let mut asm = Assembler::new(DofMap::all_free(patch.x.len()), &sets).unwrap();
    let mut r = vec![0.0; 2 * patch.x.len()];
    asm.residual(&sets, &patch.x, 0.0, &mut r).unwrap();
    r.iter().fold(0.0, |m, v| m.max(v.abs()))
}

#[test]
fn the_adhesions_slip_until_the_cells_alone_are_in_equilibrium() {
    let mut patch = Patch::new(&Parameters::default()).unwrap();
    let mut linear = LinearSolver::new();
    patch
        .respond(&NewtonOptions::default(), &mut linear)
        .unwrap();
    let held = unbalanced_by_the_cells(&patch);
    assert!(
        held > 1e-3,
        "the adhesions carry {held} after the contraction"
    );
    let (mut area, mut force) = (patch.area(0), patch.max_adhesion_force());
    let options = StepOptions::default();
    for k in 0..200 {
        let r = step(&mut patch, k as f64, 1.0, &options, &mut linear).unwrap();
        assert_eq!(r.cuts, 0);
        let (a, f) = (patch.area(0), patch.max_adhesion_force());
        // The creep goes one way: the centre cell keeps contracting as the adhesions let
        // go, until the force is within reach of Newton's tolerance (abs_tol 1e-10).
        if f > 1e-8 {
            assert!(
                a < area && f < force,
                "step {k}: area {a} after {area}, force {f} after {force}"
            );
        }
        (area, force) = (a, f);
    }
    let left = unbalanced_by_the_cells(&patch);
    assert!(left < 1e-6 * held, "{left} of {held}");
}
