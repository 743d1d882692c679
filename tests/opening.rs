//! The instantaneous opening at ablation (issue 18 item 4, docs/MODEL.md §2b and §7): under
//! the far field the displacement of the cell centres is the exterior field u = C/r of the
//! derivation, a clamp bends it down to zero at the rim, and releasing the cut in steps
//! ends on the equilibrium the single solve finds. Prints what it measured (`--nocapture`).

#[path = "common/protocol.rs"]
mod common;

use common::{config, relaxed};
use epimech::elements::Vector2;
use epimech::model::{OuterBoundary, Tissue};
use epimech::nodal::nodal_gradient;

const RINGS: usize = 10;
const WOUND_RADIUS: f64 = 1.5;

/// A preconditioned clamped-or-far-field disc, ablated and opened with `steps` release
/// steps; returns the tissue and the centres just before the cut.
fn opened(outer: OuterBoundary, steps: usize) -> (Tissue, Vec<Vector2<f64>>) {
    let mut c = config(RINGS);
    c.boundary.outer = outer;
    let (mut t, opts, mut linear) = relaxed(&c, 30, true);
    let before = t.positions()[..t.centres.len()].to_vec();
    t.ablate(Vector2::zeros(), WOUND_RADIUS).unwrap();
    let opts = epimech::stepping::StepOptions::new(opts, 0);
    t.open_wound(steps, &opts, &mut linear).unwrap();
    (t, before)
}

/// r·ū_r of the surviving centres, per unit-wide radial bin: (mean r, mean r·u_r).
fn radial_profile(t: &Tissue, before: &[Vector2<f64>]) -> Vec<(f64, f64)> {
    // Ablation keeps the order of the survivors.
    let kept = before.iter().filter(|p| p.norm() >= WOUND_RADIUS);
    let after = &t.positions()[..t.centres.len()];
    let mut bins = vec![(0.0, 0.0, 0usize); RINGS + 2];
    for (p, q) in kept.zip(after) {
        let r = p.norm();
        let b = &mut bins[r.floor() as usize];
        b.0 += r;
        b.1 += (q - p).dot(&(p / r)) * r;
        b.2 += 1;
    }
    bins.into_iter()
        .filter(|b| b.2 > 0)
        .map(|(r, ru, n)| (r / n as f64, ru / n as f64))
        .collect()
}

#[test]
fn the_far_field_opening_is_the_exterior_field_and_the_clamp_bends_it_down() {
    let profile = |outer| {
        let (t, before) = opened(outer, 1);
        let p = radial_profile(&t, &before);
        println!(
            "{outer:?}: r·u_r by ring {:?}",
            p.iter()
                .map(|b| (b.0 * 100.0).round() / 100.0)
                .zip(p.iter().map(|b| (b.1 * 1000.0).round() / 1000.0))
                .collect::<Vec<_>>()
        );
        p
    };
    // From the second ring to the last full ring: the first sits on the cut, the rim's
    // bin holds a few corner cells.
    let inner = |p: &[(f64, f64)]| -> Vec<f64> {
        p.iter()
            .filter(|b| b.0 > 2.5 && b.0 < RINGS as f64 - 1.0)
            .map(|b| b.1)
            .collect()
    };
    let far = inner(&profile(OuterBoundary::FarField));
    let mean = far.iter().sum::<f64>() / far.len() as f64;
    let spread = far.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max) / mean;
    let clamped = inner(&profile(OuterBoundary::Clamped));
    let fall = 1.0 - clamped.last().unwrap() / clamped[0];
    println!("far field: r·u_r = {mean:.4} within ±{spread:.3}; clamped: falls by {fall:.3}");
    assert!(mean > 0.0, "the wound did not open");
    assert!(spread <= 0.1, "far field r·u_r spread {spread}");
    assert!(fall >= 0.5, "the clamp did not bend the field down: {fall}");
}

#[test]
fn releasing_the_cut_in_steps_ends_on_the_clamped_equilibrium() {
    let (sudden, _) = opened(OuterBoundary::Clamped, 1);
    let (stepped, _) = opened(OuterBoundary::Clamped, 5);
    let (a1, a5) = (sudden.wound_area(), stepped.wound_area());
    let b = &stepped.system;
    let g = nodal_gradient(&b.sets(), &b.x, 0.0).unwrap();
    let dofs = b.assembler.dofs();
    let free_residual = (0..b.x.len())
        .flat_map(|n| [(n, 0, g[n].x), (n, 1, g[n].y)])
        .filter(|&(n, k, _)| dofs.equation(n, k).is_some())
        .map(|(_, _, v)| v.abs())
        .fold(0.0, f64::max);
    println!("A(t_ab): at once {a1:.6}, in 5 steps {a5:.6}; residual after {free_residual:.2e}");
    assert!(b.cut_loads.elements.is_empty() && stepped.cut_loads.is_empty());
    assert!(free_residual <= 1e-8, "not in equilibrium once released");
    assert!(
        (a1 - a5).abs() <= 1e-6 * a1,
        "release in steps left the branch"
    );
}
