//! The instantaneous opening at ablation as a radial profile (issue 18 item 4): how far the
//! cell centres move in the Δt = 0 solve, ring by ring, to compare a clamped patch with the
//! far field and both with the linear fields u = B/r (exterior) and B(1/r − r/R²) (clamp).
//!
//! `cargo run --release --example opening_profile -- [key=value]...` prints, per unit-wide
//! radial bin of the intact tissue, the mean radial displacement ū_r, r·ū_r (constant for
//! u = B/r) and the mean |u_θ|, then the wound area before and after the solve.

use epimech::config::Config;
use epimech::model::Tissue;
use epimech::output::StepRecord;
use epimech::protocol::{self, Observer};
use nalgebra::Vector2;
use std::sync::atomic::AtomicBool;

#[derive(Default)]
struct Opening {
    /// Centres at the latest preconditioning record: the state the wound is cut from.
    before: Vec<Vector2<f64>>,
    after: Vec<Vector2<f64>>,
    area_after: f64,
    /// The lowest eigenvalues of the Δt = 0 tangent at the opened state, and the largest
    /// tangential component of the lowest one's eigenvector on a cell centre: a negative
    /// one means the opening found is a saddle.
    lowest: Vec<f64>,
    /// Mean tension of the wound-edge arcs and of the spokes that end on the wound.
    arc_tension: f64,
    spoke_tension: f64,
}

fn wound_tensions(t: &Tissue) -> Result<(f64, f64), String> {
    use epimech::model::BarRole;
    let b = &t.system;
    let Some(w) = t.wound_loop() else {
        return Ok((f64::NAN, f64::NAN));
    };
    let wound_nodes: std::collections::BTreeSet<usize> =
        w.polygon().iter().map(|id| b.node_of[id]).collect();
    let (mut arc, mut spoke) = ((0.0, 0usize), (0.0, 0usize));
    for (i, role) in b.vertex_roles.iter().enumerate() {
        let p = b.vertex.points(i, &b.x);
        let (_, _, r) = b.vertex.elements[i]
            .response(&p, 0.0)
            .map_err(|e| e.to_string())?;
        let on_wound = b.vertex.stencils[i]
            .nodes()
            .iter()
            .any(|n| wound_nodes.contains(n));
        match role {
            BarRole::Arc { wound: true, .. } => {
                arc.0 += r.force;
                arc.1 += 1;
            }
            BarRole::Spoke if on_wound => {
                spoke.0 += r.force;
                spoke.1 += 1;
            }
            _ => {}
        }
    }
    Ok((arc.0 / arc.1 as f64, spoke.0 / spoke.1 as f64))
}

fn lowest_eigenvalues(t: &Tissue) -> Result<Vec<f64>, String> {
    let b = &t.system;
    let dofs = b.assembler.dofs().clone();
    let sets = b.sets();
    let mut asm = epimech::assembly::Assembler::new(dofs, &sets).map_err(|e| e.to_string())?;
    let n = asm.dofs().n_free();
    // A dense eigen-decomposition is O(n³): beyond a few thousand unknowns, skip it.
    if n > 3000 {
        return Ok(Vec::new());
    }
    let mut r = vec![0.0; n];
    let (_, k) = asm
        .tangent(&sets, &b.x, 0.0, &mut r)
        .map_err(|e| e.to_string())?;
    let k = k.to_dense();
    let dense = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| k[(i, j)]);
    let mut ev: Vec<f64> = dense.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    ev.truncate(4);
    Ok(ev)
}

impl Observer for Opening {
    fn record(&mut self, r: &StepRecord, t: &Tissue) -> Result<(), String> {
        if r.phase == "precondition" {
            self.before = t.positions()[..t.centres.len()].to_vec();
        } else if self.after.is_empty() {
            self.after = t.positions()[..t.centres.len()].to_vec();
            self.area_after = r.wound_area;
            self.lowest = lowest_eigenvalues(t)?;
            (self.arc_tension, self.spoke_tension) = wound_tensions(t)?;
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut c = Config::default();
    c.output.data_file = None;
    c.protocol.t_end = c.protocol.recoil_duration;
    for kv in std::env::args().skip(1) {
        c = c.with_assignment(&kv)?;
    }
    let mut o = Opening::default();
    let s = protocol::run(&c, &mut o, &AtomicBool::new(false))?;
    let centre = Vector2::new(c.wound.centre[0], c.wound.centre[1]);
    // Ablation keeps the order of the surviving centres, so the k-th survivor is the k-th
    // centre outside the circle.
    let kept: Vec<Vector2<f64>> = o
        .before
        .iter()
        .copied()
        .filter(|p| (p - centre).norm() >= c.wound.radius)
        .collect();
    if kept.len() != o.after.len() {
        return Err(format!("{} survivors, {} centres after", kept.len(), o.after.len()).into());
    }
    let r_max = kept.iter().map(|p| (p - centre).norm()).fold(0.0, f64::max);
    let bins = r_max.ceil() as usize + 1;
    let mut acc = vec![(0.0, 0.0, 0.0, 0usize); bins];
    for (p, q) in kept.iter().zip(&o.after) {
        let d = p - centre;
        let r = d.norm();
        let e_r = d / r;
        let u = q - p;
        let b = &mut acc[r.floor() as usize];
        b.0 += r;
        b.1 += u.dot(&e_r);
        b.2 += (u.x * e_r.y - u.y * e_r.x).abs();
        b.3 += 1;
    }
    println!("r\tu_r\tr*u_r\t|u_theta|\tn");
    for (r, ur, ut, n) in acc.into_iter().filter(|b| b.3 > 0) {
        let n_f = n as f64;
        let (r, ur) = (r / n_f, ur / n_f);
        println!("{r:.3}\t{ur:.5}\t{:.5}\t{:.5}\t{n}", r * ur, ut / n_f);
    }
    println!("A(t_ab) {:.4}  {}", o.area_after, s.stop_reason);
    println!(
        "mean tension: wound arcs {:.3}, spokes on the wound {:.3}",
        o.arc_tension, o.spoke_tension
    );
    println!("lowest eigenvalues of the Δt = 0 tangent: {:?}", o.lowest);
    Ok(())
}
