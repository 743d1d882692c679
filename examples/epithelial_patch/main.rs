//! Another epithelial model from the framework's parts (docs/FRAMEWORK.md): a honeycomb
//! of seven cells on a substrate whose centre cell contracts, with a new junction law
//! ([`junction::StiffeningJunction`]) and a new element ([`anchor::Anchor`], an adhesion
//! that slips). The program checks both by finite differences, solves the instantaneous
//! response with the core's Newton and lets the adhesions slip with its time stepper.
//!
//! `cargo run --release --example epithelial_patch [-- <seconds> <dt>]` (default 40 s in
//! steps of 1 s). Its results are asserted in core/tests/epithelial_patch.rs.

mod anchor;
mod junction;
mod patch;

use epimech_core::elements::Vector2;
use epimech_core::fdcheck::{check_element, check_material};
use epimech_core::linsolve::LinearSolver;
use epimech_core::newton::NewtonOptions;
use epimech_core::stepping::{step, StepOptions};
use patch::{Error, Parameters, Patch};

fn argument(k: usize, default: f64) -> Result<f64, Error> {
    match std::env::args().nth(k) {
        None => Ok(default),
        Some(s) => match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
            _ => Err(format!("argument {k} = `{s}`: expected a positive number of seconds").into()),
        },
    }
}

fn main() -> Result<(), Error> {
    let (duration, dt) = (argument(1, 40.0)?, argument(2, 1.0)?);
    let p = Parameters::default();
    let law = check_material(&p.junction, &(), 1.3, 0.0, 1e-6)?;
    println!("junction law at 30 % stretch: {law}");
    let adhesion = anchor::Anchor::new(p.adhesion_stiffness, p.slip_rate, Vector2::new(0.2, -0.1))?;
    let element = check_element(&adhesion, &[Vector2::new(0.5, 0.3)], dt, 1e-6)?;
    println!("adhesion element over a step of {dt} s: {element}");

    let mut patch = Patch::new(&p)?;
    let a0 = patch.area(0);
    let mut linear = LinearSolver::new();
    let report = patch.respond(&NewtonOptions::default(), &mut linear)?;
    println!(
        "instantaneous response: {} Newton iterations, ‖R‖ = {:.1e}, orders {:.2?}",
        report.iterations(),
        report.final_residual,
        report.convergence_orders()
    );
    println!(
        "{:>8} {:>12} {:>15} {:>7}",
        "t (s)", "A_0/A_0(0)", "max adhesion F", "Newton"
    );
    println!(
        "{:>8.1} {:>12.6} {:>15.3e} {:>7}",
        0.0,
        patch.area(0) / a0,
        patch.max_adhesion_force(),
        report.iterations()
    );
    let options = StepOptions::default();
    let n = (duration / dt).round() as usize;
    for k in 0..n {
        let r = step(&mut patch, k as f64 * dt, dt, &options, &mut linear)?;
        let t = (k + 1) as f64 * dt;
        println!(
            "{:>8.1} {:>12.6} {:>15.3e} {:>7}",
            t,
            patch.area(0) / a0,
            patch.max_adhesion_force(),
            r.newton_iterations
        );
    }
    Ok(())
}
