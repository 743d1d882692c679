//! Shared by the tissue-level tests: the finite-difference check of a tissue's system.

use epimech::element_system::ElementSystem;
use epimech::fdcheck::{check_system, FdReport};
use epimech::model::Tissue;

#[allow(dead_code)]
/// The FD check of the tissue's system at step `dt`, at its positions moved off
/// equilibrium by up to ±0.01 per unknown (a deterministic pattern): at a converged state
/// the residual is round-off and the gradient check would mean nothing.
pub fn fd_check_off_equilibrium(t: &mut Tissue, dt: f64) -> FdReport {
    let b = &mut t.system;
    let x = b.x.clone();
    let (assembler, sets) = b.split();
    let mut sys = ElementSystem::new(assembler, &sets, x, dt);
    let u = off_equilibrium(&sys.unknowns());
    check_system(&mut sys, &u, 1e-6).unwrap()
}

#[allow(dead_code)]
/// The residual over the tissue's free unknowns at its positions, for a step of `dt`.
pub fn residual(t: &mut Tissue, dt: f64) -> Vec<f64> {
    use epimech::newton::System;
    let b = &mut t.system;
    let x = b.x.clone();
    let (assembler, sets) = b.split();
    let mut sys = ElementSystem::new(assembler, &sets, x, dt);
    let u = sys.unknowns();
    let mut r = vec![0.0; sys.dim()];
    sys.residual(&u, &mut r).expect("residual");
    r
}

/// `unknowns` moved by up to ±0.01 each, in a deterministic pattern.
pub fn off_equilibrium(unknowns: &[f64]) -> Vec<f64> {
    unknowns
        .iter()
        .enumerate()
        .map(|(k, &x)| x + 0.02 * ((k as f64 * 0.618_034).fract() - 0.5))
        .collect()
}
