//! `newton::project_to_semidefinite`, the exact per-element projection of a Hessian onto
//! the positive semidefinite matrices (docs/MODEL.md §10): at random symmetric matrices
//! of 1–24 rows it gives a semidefinite matrix above the input in the Loewner order, at
//! the Frobenius distance of the negative eigenvalues, idempotent, and leaves a
//! semidefinite input (of any rank) bit for bit.

use epimech_core::newton::project_to_semidefinite;
use faer::{Mat, Side};

fn random(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn eigenvalues(h: &[f64], f: usize) -> Vec<f64> {
    Mat::from_fn(f, f, |i, j| h[i * f + j])
        .self_adjoint_eigenvalues(Side::Lower)
        .unwrap()
}

#[test]
fn the_projection_is_the_nearest_semidefinite_matrix_above_the_input() {
    let mut next = random(7);
    for f in 1..=24 {
        for scale in [1e-3, 1.0, 1e4] {
            let mut h = vec![0.0; f * f];
            for i in 0..f {
                for j in 0..=i {
                    let v = scale * next();
                    h[i * f + j] = v;
                    h[j * f + i] = v;
                }
            }
            let before = eigenvalues(&h, f);
            let largest = before.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mut p = h.clone();
            let negative = project_to_semidefinite(&mut p, f);
            assert_eq!(
                negative,
                before.iter().filter(|&&l| l < 0.0).count(),
                "f = {f}"
            );
            let tol = 1e-13 * largest * f as f64;
            let after = eigenvalues(&p, f);
            assert!(after[0] >= -tol, "f = {f}: λ_min = {:e}", after[0]);
            let lift: Vec<f64> = p.iter().zip(&h).map(|(a, b)| a - b).collect();
            assert!(
                eigenvalues(&lift, f)[0] >= -tol,
                "f = {f}: not above the input"
            );
            let distance: f64 = lift.iter().map(|d| d * d).sum::<f64>().sqrt();
            let expected: f64 = before
                .iter()
                .filter(|&&l| l < 0.0)
                .map(|l| l * l)
                .sum::<f64>()
                .sqrt();
            assert!((distance - expected).abs() <= 1e-10 * largest, "f = {f}");
            assert!(p
                .iter()
                .enumerate()
                .all(|(k, v)| v.to_bits() == p[(k % f) * f + k / f].to_bits()));
            // Idempotent: a projected matrix has nothing left to project.
            let mut again = p.clone();
            assert_eq!(project_to_semidefinite(&mut again, f), 0, "f = {f}");
            assert_eq!(again, p);
        }
    }
}

#[test]
fn a_semidefinite_input_is_left_bit_for_bit() {
    let mut next = random(11);
    for f in 1..=16 {
        for rank in [0, 1, f / 2, f] {
            // B Bᵀ with B of `rank` columns: semidefinite, with a null space below full rank.
            let b: Vec<f64> = (0..f * rank).map(|_| next()).collect();
            let mut h = vec![0.0; f * f];
            for i in 0..f {
                for j in 0..f {
                    h[i * f + j] = (0..rank).map(|c| b[i * rank + c] * b[j * rank + c]).sum();
                }
            }
            let mut p = h.clone();
            assert_eq!(
                project_to_semidefinite(&mut p, f),
                0,
                "f = {f}, rank {rank}"
            );
            assert_eq!(p, h);
        }
    }
}
