//! The connectivity along an instantaneous (Δt = 0) response (docs/MODEL.md §4, "Along a
//! response"): flips made part of the way keep the residual the old connectivity has
//! there, and a response whose equilibrium would turn a triangle inside out closes the
//! wound where it used to stop the run.

use epimech::config::Config;
use epimech::elements::Vector2;
use epimech::mesh::check_orientation;
use epimech::model::{FarFieldRim, Tissue};
use epimech::protocol::build_tissue;
use rand::{Rng, SeedableRng};

#[path = "common/tissue_check.rs"]
mod tissue_check;
use tissue_check::residual;

#[path = "common/protocol.rs"]
mod protocol;

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A jittered 5-ring disc at δ = 0 with its cell centres moved at random by up to 0.2 of
/// a cell size: off equilibrium, every triangle still positive, some edges not Delaunay.
fn moved_tissue(seed: u64) -> Option<Tissue> {
    let mut c = Config::default();
    c.tissue.rings = 5;
    c.tissue.jitter = 0.3;
    c.remodel.delta = 0.0;
    let mut t = build_tissue(&c).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = t.system.n_cells;
    for p in &mut t.system.x[..n] {
        *p += 0.2 * Vector2::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
    }
    let centres = &t.system.x[..n];
    check_orientation(t.mesh.n_nodes, t.mesh.triangles(), centres)
        .ok()
        .map(|_| t)
}

#[test]
fn flips_along_a_response_keep_the_residual_the_old_connectivity_has() {
    let mut events = 0;
    for seed in 1..=20 {
        let Some(mut t) = moved_tissue(seed) else {
            continue;
        };
        let before = residual(&mut t, 0.0);
        let mut towards_equilibrium = t.clone();
        let along = t.flip_along_response().unwrap();
        if along.flips == 0 {
            continue;
        }
        let at_equilibrium = towards_equilibrium.remodel().unwrap();
        assert_eq!(along.flips, at_equilibrium.flips, "seed {seed}");
        assert_eq!(t.mesh.triangles(), towards_equilibrium.mesh.triangles());
        let kept = distance(&residual(&mut t, 0.0), &before);
        let zeroed = distance(&residual(&mut towards_equilibrium, 0.0), &before);
        println!(
            "seed {seed}: {} flips, |R| before {:.3e}; |R − R_before| {kept:.3e} kept, \
             {zeroed:.3e} mapped towards equilibrium",
            along.flips,
            distance(&before, &vec![0.0; before.len()])
        );
        assert!(kept < zeroed, "seed {seed}: {kept} against {zeroed}");
        events += 1;
    }
    assert!(events >= 3, "only {events} seeds flipped");
}

fn jittered(remeshes_along: usize) -> Config {
    let mut c = protocol::config(10);
    // Session 13's event is the followed rim's: under the ghost rim (docs/MODEL.md §2b,
    // session 17) this tissue closes without it.
    c.boundary.far_field_rim = FarFieldRim::Follow;
    c.tissue.jitter = 0.49;
    c.solver.remeshes_along = remeshes_along;
    c
}

/// Session 13's one stop of the full matrix (docs/ROBUSTNESS.md): at 2110 s an Eq (3)
/// event's Δt = 0 response flattens the neighbouring triangle [3, 17, 4] and overshoots.
/// Followed along its way, one flip at 0.89 of the admissible stretch (edge 4–17 becomes
/// 3–18) and the response converges; the wound closes as with a closure step of 5 s,
/// which never tangles the mesh.
#[test]
fn a_response_that_would_tangle_the_mesh_follows_it_with_flips_and_the_wound_closes() {
    let (stopped, _) = protocol::simulate(&jittered(0));
    println!("remeshes_along 0: {}", stopped.stop_reason);
    assert!(
        stopped.stop_reason.contains("[3, 17, 4] turned inside out"),
        "{}",
        stopped.stop_reason
    );
    let (followed, _) = protocol::simulate(&jittered(8));
    let mut fine = jittered(0);
    fine.protocol.closure_dt = 5.0;
    let (finer, _) = protocol::simulate(&fine);
    println!(
        "followed: {}; closure Δt 5 s, remeshes_along 0: {}",
        followed.stop_reason, finer.stop_reason
    );
    // The summary says the run took the new path, and the runs that did not, that they
    // did not.
    assert!(followed.remeshes_along >= 1, "{}", followed.remeshes_along);
    assert_eq!((stopped.remeshes_along, finer.remeshes_along), (0, 0));
    let (a, b) = (followed.closure_time_s, finer.closure_time_s);
    let (a, b) = (a.expect("followed closes"), b.expect("5-s steps close"));
    assert!((a - b).abs() <= 0.02 * b, "closure {a} s against {b} s");
}
