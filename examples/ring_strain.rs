//! The purse string's elastic strain over a run (issue 20, docs/REPRODUCTION.md, session
//! 16): is closure ring-paced (the ring's strain far below ε_w, so that Eq (10) shortens
//! it at nearly its full rate) or strain-limited (the strain near ε_w)?
//!
//! `cargo run --release --example ring_strain -- EVERY_S [key=value]...` prints, every
//! EVERY_S seconds after ablation, A over the area `protocol.normalisation` names, the
//! wound-edge arc bars' elastic strain l/L − 1 (mean weighted by rest length, min, max),
//! their contractility, (ε − ε_c) the rest length's rate of Eq (10) over γ_V, and the mean
//! strain and contractility of the nodal bars from the edge cells outward, the ring's line
//! tension T (the arc bars' tension, mean weighted by length), the hole's equivalent
//! radius R = √(A/π) and T/R, the tissue's pull the ring balances there; once, the far
//! field's shear moduli of the intact preconditioned patch (relaxing and persistent
//! parts, `Tissue::far_field_moduli`); at the end the
//! peak, A(t_ab), the ablated cells' area and the closure time.

use epimech::config::Config;
use epimech::model::{BarRole, FarFieldModuli, Tissue};
use epimech::output::StepRecord;
use epimech::protocol::{self, Observer};
use std::sync::atomic::AtomicBool;

struct Ring {
    every: f64,
    next: f64,
    /// The far field's moduli of the intact patch at the last preconditioning step,
    /// printed once after ablation (none without a bulk to measure them on).
    intact: Option<FarFieldModuli>,
}

/// The wound-edge arc bars: (rest-length-weighted mean, min, max) strain, their
/// contractility, and their tension (mean weighted by length), the ring's line tension T.
fn ring_strain(t: &Tissue) -> Option<(f64, f64, f64, f64, f64)> {
    let b = &t.system;
    let (mut sum, mut weight, mut lo, mut hi, mut c) = (0.0, 0.0, f64::MAX, f64::MIN, 0.0);
    let (mut tension, mut length) = (0.0, 0.0);
    for (i, (bar, role)) in b.vertex.elements.iter().zip(&b.vertex_roles).enumerate() {
        if let BarRole::Arc { wound: true, .. } = role {
            let points = b.vertex.points(i, &b.x);
            let rest = bar.state.rest_length;
            let l = bar.length_at(&points);
            let strain = l / rest - 1.0;
            sum += strain * rest;
            weight += rest;
            lo = lo.min(strain);
            hi = hi.max(strain);
            c = bar.material.maxwell().contractility;
            if let Ok((_, _, resp)) = bar.response(&points, 0.0) {
                tension += resp.force * l;
                length += l;
            }
        }
    }
    (weight > 0.0).then(|| (sum / weight, lo, hi, c, tension / length))
}

/// (mean strain, contractility) of the nodal bars from a wound-edge cell to a cell off
/// the edge: the cytoplasm's pull on the edge (`wound.edge_cytoplasm`).
fn outward_strain(t: &Tissue) -> Option<(f64, f64)> {
    let edge = &t.wound_loop()?.nodes;
    let b = &t.system;
    let (mut sum, mut n, mut c) = (0.0, 0, 0.0);
    for (k, (bar, &(i, j))) in b.nodal.elements.iter().zip(&b.nodal_keys).enumerate() {
        if edge.contains(&i) != edge.contains(&j) {
            sum += bar.length_at(&b.nodal.points(k, &b.x)) / bar.state.rest_length - 1.0;
            n += 1;
            c = bar.material.maxwell().contractility;
        }
    }
    (n > 0).then(|| (sum / n as f64, c))
}

impl Observer for Ring {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        if r.phase == "precondition" {
            self.intact = t.far_field_moduli().ok();
            return Ok(());
        }
        if let Some(m) = self.intact.take() {
            println!(
                "intact patch: nodal shear modulus {:.4} relaxing (rate {:.5} /s) + {:.4} \
                 persistent; vertex {:.4} relaxing (rate {:.5} /s) + {:.4} persistent",
                m.nodal.relaxing,
                m.nodal.rate,
                m.nodal.persistent,
                m.vertex.relaxing,
                m.vertex.rate,
                m.vertex.persistent
            );
        }
        if r.time_s + 1e-9 < self.next {
            return Ok(());
        }
        self.next += self.every;
        if let Some((mean, lo, hi, c, tension)) = ring_strain(t) {
            // The hole's equivalent radius, and the pull T/R the ring holds there
            // (Laplace: the tissue's radial stress at the edge that T balances).
            let radius = (r.wound_area / std::f64::consts::PI).sqrt();
            let (out, out_c) = outward_strain(t).unwrap_or((f64::NAN, f64::NAN));
            println!(
                "t = {:6.0} s  A/A_ref = {:.4}  ring strain {mean:.3} ({lo:.3}..{hi:.3})  \
                 eps_c = {c:.2}  (eps - eps_c) = {:+.3}  outward nodal {out:.3} \
                 (eps_c {out_c:.2})  T = {tension:.3}  R = {radius:.3}  T/R = {:.3}  N = {}",
                r.time_s,
                r.wound_area_rel,
                mean - c,
                tension / radius,
                r.n_remodel
            );
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let every: f64 = args
        .first()
        .ok_or("usage: ring_strain EVERY_S [key=value]...")?
        .parse()?;
    let mut c = Config::default();
    c.output.data_file = None;
    for kv in &args[1..] {
        c = c.with_assignment(kv)?;
    }
    let mut ring = Ring {
        every,
        next: 0.0,
        intact: None,
    };
    let s = protocol::run(&c, &mut ring, &AtomicBool::new(false))?;
    println!(
        "{}\npeak {:.5} at {} s; A(t_ab) {:.4}, A_cells {:.4}; closure {:?} s",
        s.stop_reason,
        s.peak_recoil,
        s.peak_recoil_time_s,
        s.wound_area_at_ablation,
        s.ablated_cells_area,
        s.closure_time_s
    );
    Ok(())
}
