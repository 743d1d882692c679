//! The exact per-element projection of the core's Newton (`NewtonOptions::project_hessians`,
//! issue 25, docs/MODEL.md §10) on the 95-cell tyssue sheet of the vertex-model example:
//! at random non-trivial states the projected tangent has the tangent's energy and
//! residual bit for bit, is positive semidefinite where the tangent is indefinite, lies
//! above it in the Loewner order, and leaves the exact path (the tangent, its finite
//! differences) as it was. (Newton with it: tests/vertex_model_convex.rs.)

#[path = "../examples/vertex_model/sheet.rs"]
mod sheet;

use epimech_core::assembly::Assembler;
use epimech_core::element_system::ElementSystem;
use epimech_core::elements::Vector2;
use epimech_core::fdcheck::check_system;
use epimech_core::newton::System;
use faer::sparse::SparseColMatRef;
use faer::{Mat, Side};
use sheet::{Parameters, Sheet, VertexModel};
use std::path::Path;

fn sheet(cells: usize) -> Sheet {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/data/tyssue/sheet_{cells}"));
    Sheet::read(&dir).unwrap()
}

/// The files' state with every vertex moved by up to `size` in x and y (a fixed
/// pseudo-random sequence per `seed`).
fn perturbed(s: &Sheet, size: f64, seed: u64) -> Vec<Vector2<f64>> {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    s.vertices
        .iter()
        .map(|p| Vector2::new(p.x + size * next(), p.y + size * next()))
        .collect()
}

fn dense(k: SparseColMatRef<'_, usize, f64>) -> Mat<f64> {
    let n = k.nrows();
    let mut m = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for (&i, &v) in k.row_idx_of_col_raw(j).iter().zip(k.val_of_col(j)) {
            m[(i, j)] += v;
        }
    }
    m
}

/// The smallest and the largest eigenvalue magnitude of a symmetric matrix.
fn extremes(m: &Mat<f64>) -> (f64, f64) {
    let e = m.self_adjoint_eigenvalues(Side::Lower).unwrap();
    let largest = e.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    (e[0], largest)
}

#[test]
fn the_projected_tangent_is_semidefinite_above_the_tangent_and_leaves_the_exact_path() {
    let s = sheet(95);
    let p = Parameters::from_sheet(&s, "S").unwrap();
    let model = VertexModel::new(&s, &p).unwrap();
    let sets = model.sets();
    let mut indefinite = 0;
    for seed in 1..=3 {
        let x = perturbed(&s, 0.05, seed);
        // Not an equilibrium: the state is a non-trivial one.
        let gradient = model.full_gradient_norm(&x).unwrap();
        assert!(gradient > 1e-2, "seed {seed}: max |∇E| = {gradient:e}");
        let mut asm = Assembler::new(s.rigid_body_dofs().unwrap(), &sets).unwrap();
        let mut sys = ElementSystem::new(&mut asm, &sets, x, 0.0);
        let u = sys.unknowns();
        let n = sys.dim();
        let (mut r, mut rp) = (vec![0.0; n], vec![0.0; n]);
        let (e, k) = sys.tangent(&u, &mut r).unwrap();
        let (k, k_values) = (dense(k), k.val().to_vec());
        let (ep, kp) = sys.projected_tangent(&u, &mut rp).unwrap().unwrap();
        let kp = dense(kp);
        // The energy and the residual are the tangent's bit for bit.
        assert_eq!(e.to_bits(), ep.to_bits(), "seed {seed}");
        assert!(r.iter().zip(&rp).all(|(a, b)| a.to_bits() == b.to_bits()));
        let (k_min, k_max) = extremes(&k);
        let (p_min, p_max) = extremes(&kp);
        let (d_min, _) = extremes(&(&kp - &k));
        if k_min < -1e-6 * k_max {
            indefinite += 1;
        }
        let scale = k_max.max(p_max);
        assert!(
            p_min >= -1e-12 * scale,
            "seed {seed}: λ_min(K₊) = {p_min:e}, |λ|max {scale:e}"
        );
        assert!(
            d_min >= -1e-12 * scale,
            "seed {seed}: λ_min(K₊ − K) = {d_min:e}"
        );
        // The exact path after a projected assembly: the same tangent values, and the
        // tangent against finite differences of the residual.
        let (_, k_again) = sys.tangent(&u, &mut r).unwrap();
        assert!(k_again
            .val()
            .iter()
            .zip(&k_values)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        sys.projected_tangent(&u, &mut rp).unwrap().unwrap();
        let fd = check_system(&mut sys, &u, 1e-5).unwrap();
        assert!(fd.worst() <= 1e-6, "seed {seed}: {fd}");
    }
    assert_eq!(
        indefinite, 3,
        "the perturbed states' tangents are not indefinite"
    );
}
