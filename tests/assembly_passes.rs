//! The assembler's passes share and exchange buffers (the block energies and gradients of a
//! tangent are kept for the element models by exchange, not copy; the serial pass walks
//! the blocks without per-call lists): whatever the order of the calls, each result is the
//! element-by-element sum, bit for bit, and the element models stay those of the last
//! exact tangent. On the benches' synthetic hybrid tissue (nodal bars, interpolated vertex
//! bars and area cells), below the parallel threshold (the serial pass).

#[path = "core/tissue.rs"]
mod tissue;

use epimech::assembly::{Assembler, ElementSet};
use epimech::dofs::DofMap;
use epimech::elements::{LocalEval, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tissue::{deform, Hybrid, Lattice};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Energy, residual and dense tangent summed element by element in block order, each
/// element's chain rule by [`epimech::elements::Stencil::scatter`]: the terms of every
/// entry in the order the assembler adds them. And per element, how far its energy at `xd`
/// (`x` moved by `du`) is from its quadratic model at `x`.
fn reference(
    sets: &[&dyn ElementSet],
    dofs: &DofMap,
    x: &[Vector2<f64>],
    (xd, du): (&[Vector2<f64>], &[f64]),
    dt: f64,
) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = dofs.n_free();
    let (mut energies, mut r, mut k) = (Vec::new(), vec![0.0; n], vec![0.0; n * n]);
    let mut models = Vec::new();
    let (mut local, mut g, mut h, mut pts) = (LocalEval::default(), vec![], vec![], vec![]);
    for set in sets {
        for i in 0..set.len() {
            let (s, e) = (set.stencil(i), set.element(i));
            s.gather(x, &mut pts);
            local.reset(e.n_points());
            e.evaluate(&pts, dt, &mut local).unwrap();
            s.scatter(&local, &mut g, &mut h);
            energies.push(local.energy);
            let free: Vec<(usize, usize)> = (0..2 * s.nodes().len())
                .filter_map(|l| dofs.equation(s.nodes()[l / 2], l % 2).map(|q| (l, q)))
                .collect();
            let nn = 2 * s.nodes().len();
            let mut model = 0.0;
            for &(l, q) in &free {
                r[q] += g[l];
                model += du[q] * g[l];
                for &(m, p) in &free {
                    k[q * n + p] += h[l * nn + m];
                    model += 0.5 * du[q] * h[l * nn + m] * du[p];
                }
            }
            models.push(s.energy(e, xd, dt).unwrap() - local.energy - model);
        }
    }
    (energies.iter().sum(), r, k, models)
}

/// The sparse matrix's values at their places in a dense one (zeros elsewhere).
fn dense(k: faer::sparse::SparseColMatRef<'_, usize, f64>) -> Vec<f64> {
    let n = k.nrows();
    let mut d = vec![0.0; n * n];
    for c in 0..n {
        for (&row, &v) in k.row_idx_of_col_raw(c).iter().zip(k.val_of_col(c)) {
            d[row * n + c] = v;
        }
    }
    d
}

#[test]
fn every_pass_is_the_element_by_element_sum_whatever_the_order_of_the_calls() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let lat = Lattice::hex(9, 8, 0.12, &mut rng);
    let model = Hybrid::new(&lat, 0.05, &mut rng);
    let sets = model.sets();
    let dofs = DofMap::with_fixed_nodes(lat.n_nodes(), &lat.boundary).unwrap();
    let mut asm = Assembler::new(dofs.clone(), &sets).unwrap();
    assert!(asm.n_blocks() < 4096, "the serial pass");
    let states: Vec<Vec<Vector2<f64>>> = (0..3)
        .map(|_| deform(&lat.x, 0.03, 0.01, &mut rng))
        .collect();
    let n = dofs.n_free();
    let du: Vec<f64> = (0..n).map(|i| 1e-3 * ((i as f64) * 0.37).sin()).collect();
    let mut r = vec![0.0; n];
    let mut models = Vec::new();
    for x in &states {
        let mut xd = x.clone();
        let ud: Vec<f64> = dofs.gather(x).iter().zip(&du).map(|(a, b)| a + b).collect();
        dofs.scatter(&ud, &mut xd);
        let (e0, r0, k0, m0) = reference(&sets, &dofs, x, (&xd, &du), 10.0);
        // A residual before and after the tangent, a convexified tangent and an energy
        // between: the tangent's figures are the reference's, and so are the others'.
        let e = asm.residual(&sets, x, 10.0, &mut r).unwrap();
        assert_eq!((e.to_bits(), bits(&r)), (e0.to_bits(), bits(&r0)));
        let (e, k) = asm.tangent(&sets, x, 10.0, &mut r).unwrap();
        let differ = bits(&dense(k.as_ref())) != bits(&k0);
        assert!(
            !differ,
            "tangent values differ from the element-by-element sum"
        );
        assert_eq!((e.to_bits(), bits(&r)), (e0.to_bits(), bits(&r0)));
        let mut xd = x.clone();
        dofs.scatter(
            &dofs
                .gather(x)
                .iter()
                .zip(&du)
                .map(|(a, b)| a + b)
                .collect::<Vec<_>>(),
            &mut xd,
        );
        let mut first = vec![0.0; asm.n_blocks()];
        asm.model_errors(&sets, &xd, 10.0, &du, &mut first).unwrap();
        asm.convex_tangent(&sets, &states[0], 10.0, &mut r).unwrap();
        let _ = asm.residual(&sets, &states[2], 10.0, &mut r).unwrap();
        assert_eq!(
            asm.energy(&sets, x, 10.0).unwrap().to_bits(),
            e0.to_bits(),
            "the energy alone is the residual's"
        );
        // The convexified tangent's block figures are kept as a tangent's are; the exact
        // tangent again, and its models are those of a fresh assembler's only tangent.
        asm.tangent(&sets, x, 10.0, &mut r).unwrap();
        let mut again = vec![0.0; asm.n_blocks()];
        asm.model_errors(&sets, &xd, 10.0, &du, &mut again).unwrap();
        let mut fresh = Assembler::new(dofs.clone(), &sets).unwrap();
        fresh.tangent(&sets, x, 10.0, &mut r).unwrap();
        let mut only = vec![0.0; asm.n_blocks()];
        fresh
            .model_errors(&sets, &xd, 10.0, &du, &mut only)
            .unwrap();
        assert_eq!(bits(&first), bits(&only));
        assert_eq!(bits(&again), bits(&only));
        assert_eq!(only.len(), m0.len());
        // The models' terms in another order: equal to rounding.
        for (b, (&m, &m0)) in only.iter().zip(&m0).enumerate() {
            assert!(
                (m - m0).abs() <= 1e-9 * m0.abs() + 1e-15,
                "block {b}: {m} against {m0}"
            );
        }
        assert!(only.iter().any(|&m| m.abs() > 1e-12), "non-trivial models");
        models.push(only);
    }
    assert_ne!(bits(&models[0]), bits(&models[1]), "the states differ");
}
