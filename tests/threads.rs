//! The number of threads does not change a result: the assembly (serial pass on one
//! thread, parallel pass and value-by-value sum on two) and the Cholesky solve (faer's
//! kernels sequential, or on every thread for a factor of at least 2·10⁷ values) give the
//! same bits on a pool of one thread and on a pool of two, on the synthetic hybrid tissue
//! of the benches.

#[path = "core/tissue.rs"]
mod tissue;

use epimech::assembly::{Assembler, ElementSet};
use epimech::dofs::DofMap;
use epimech::elements::Vector2;
use epimech::linsolve::{
    nested_dissection, unknown_coordinates, Factorization, LinearSolve, LinearSolver, Ordering,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::ThreadPool;
use tissue::{deform, Hybrid, Lattice};

struct Case {
    lat: Lattice,
    model: Hybrid,
    x: Vec<Vector2<f64>>,
}

/// A tissue of about `side²` cells with non-trivial states (prestrain, shear and noise at
/// the benches' near-converged level, so its tangent is positive definite).
fn case(side: usize, seed: u64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lat = Lattice::hex(side, side, 0.12, &mut rng);
    let model = Hybrid::new(&lat, 0.004, &mut rng);
    let x = deform(&lat.x, 0.002, 0.001, &mut rng);
    Case { lat, model, x }
}

fn pool(threads: usize) -> ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn assembler(c: &Case) -> Assembler {
    let dofs = DofMap::with_fixed_nodes(c.lat.n_nodes(), &c.lat.boundary).unwrap();
    Assembler::new(dofs, &c.model.sets()).unwrap()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Energy, residual, tangent values and convexified tangent values, as bits.
fn assembled(c: &Case, asm: &mut Assembler) -> (u64, Vec<u64>, Vec<u64>, Vec<u64>) {
    let sets: [&dyn ElementSet; 3] = c.model.sets();
    let mut r = vec![0.0; asm.dofs().n_free()];
    let (e, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
    let (e, k) = (e.to_bits(), bits(k.val()));
    let mut rc = vec![0.0; r.len()];
    let (_, kc) = asm.convex_tangent(&sets, &c.x, 10.0, &mut rc).unwrap();
    assert_eq!(
        bits(&rc),
        bits(&r),
        "the convex pass's residual is the tangent's"
    );
    (e, bits(&r), k, bits(kc.val()))
}

#[test]
fn the_assembly_gives_the_same_bits_on_one_and_on_two_threads() {
    let c = case(36, 7);
    // Above the assembler's parallel threshold (4096 elements).
    assert!(c.model.n_elements() > 6000, "{}", c.model.n_elements());
    let one = pool(1).install(|| {
        let mut asm = assembler(&c);
        assembled(&c, &mut asm)
    });
    let two = pool(2).install(|| {
        let mut asm = assembler(&c);
        // Twice: the value-by-value lists are built at the first tangent and reused.
        assembled(&c, &mut asm);
        assembled(&c, &mut asm)
    });
    assert_eq!(one.0, two.0, "energy");
    assert_eq!(one.1, two.1, "residual");
    assert_eq!(one.2, two.2, "tangent");
    assert_eq!(one.3, two.3, "convexified tangent");
    // Not vacuous: the tangent's entries are not all alike.
    assert!(one.2.iter().filter(|&&b| b != one.2[0]).count() > one.2.len() / 2);
}

/// The solution of the tangent system, as bits, with the solver's analysis done on the
/// pool it solves on (faer's thread count is fixed there), and the factor's length.
fn solved(c: &Case, ordering: &Ordering, mixed: bool, threads: usize) -> (Vec<u64>, usize) {
    pool(threads).install(|| {
        let mut asm = assembler(c);
        let sets: [&dyn ElementSet; 3] = c.model.sets();
        let mut r = vec![0.0; asm.dofs().n_free()];
        let pattern = asm.pattern_id();
        let (_, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
        let mut linear = LinearSolver::with_ordering(ordering.clone());
        linear.mixed_precision = mixed;
        let mut du: Vec<f64> = r.iter().map(|v| -v).collect();
        let f = linear.solve(pattern, k.as_ref(), &mut du).unwrap();
        assert_eq!(f, Factorization::Cholesky);
        if mixed {
            assert_eq!(linear.mixed_fallbacks(), 0, "the mixed path was taken");
        }
        (bits(&du), linear.factor_len().unwrap())
    })
}

#[test]
fn the_cholesky_solve_gives_the_same_bits_on_one_and_on_two_threads() {
    // About 4·10⁴ cells: a factor above 2·10⁷ values under the nested dissection, so that
    // faer's kernels run on both threads of the second pool.
    let c = case(202, 11);
    let mut asm = assembler(&c);
    let sets: [&dyn ElementSet; 3] = c.model.sets();
    let mut r = vec![0.0; asm.dofs().n_free()];
    let coords = unknown_coordinates(asm.dofs(), &c.x);
    let (_, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
    let order = Ordering::Custom(nested_dissection(&coords, k.symbolic()).unwrap());
    for mixed in [false, true] {
        let (one, len) = solved(&c, &order, mixed, 1);
        assert!(
            len >= 20_000_000,
            "factor of {len} values: below the parallel threshold"
        );
        let (two, _) = solved(&c, &order, mixed, 2);
        assert_eq!(one, two, "mixed precision: {mixed}");
    }
}
