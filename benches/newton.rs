//! Cost of one Newton iteration of the hybrid model on synthetic tissues of 10³–10⁵ cells:
//! (a) assembly of residual and tangent, (b) assembly + numeric factorisation + solve with
//! the symbolic analysis cached, as inside a Newton solve, under faer's minimum-degree
//! order (`iteration`), a nested dissection from the coordinates (`iteration_nd`) and the
//! latter with a single-precision factor refined in double precision (`iteration_nd_mixed`);
//! then the assembly and the first and last of these on a pool of two threads (`…_2t`).
//!
//! Single-core figures: `RAYON_NUM_THREADS=1 cargo bench --bench newton` (faer is set to
//! sequential below). Set `EPIMECH_BENCH_MAX` to a smaller cell count to skip the big case.

#[path = "../tests/core/tissue.rs"]
mod tissue;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion};
use epimech::assembly::{Assembler, ElementSet};
use epimech::dofs::DofMap;
use epimech::linsolve::{
    nested_dissection, unknown_coordinates, Factorization, LinearSolve, LinearSolver, Ordering,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};
use tissue::{deform, Hybrid, Lattice};

struct Case {
    cells: usize,
    lat: Lattice,
    model: Hybrid,
    x: Vec<epimech::elements::Vector2<f64>>,
}

/// `strain` scales the prestrain, shear and noise. At 0.2 the tangent is positive definite
/// (as near a converged step); at 5 (10³–10⁴ cells) or already at 1 (10⁵) the area terms (λ_A = 200, |A − A₀|/A₀ of a few %)
/// make it indefinite and the solver falls back to LU, as early in a step.
fn case(cells: usize, strain: f64) -> Case {
    let side = (cells as f64).sqrt().ceil() as usize + 2;
    let mut rng = ChaCha8Rng::seed_from_u64(cells as u64);
    let lat = Lattice::hex(side, side, 0.12, &mut rng);
    let model = Hybrid::new(&lat, 0.02 * strain, &mut rng);
    let x = deform(&lat.x, 0.01 * strain, 0.005 * strain, &mut rng);
    Case {
        cells: lat.cells.len(),
        lat,
        model,
        x,
    }
}

/// One Newton iteration's work, as inside a solve: residual and tangent, then the solve
/// with the symbolic analysis cached under the pattern.
fn iteration(
    asm: &mut Assembler,
    sets: &[&dyn ElementSet],
    x: &[epimech::elements::Vector2<f64>],
    r: &mut [f64],
    linear: &mut LinearSolver,
) -> (Factorization, Vec<f64>) {
    let pattern = asm.pattern_id();
    let (_, k) = asm.tangent(sets, x, 10.0, r).unwrap();
    let mut du: Vec<f64> = r.iter().map(|v| -v).collect();
    let f = linear.solve(pattern, k.as_ref(), &mut du).unwrap();
    (f, du)
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// One-off timings of the stages, printed once per size, so that the criterion figures
/// can be split into where the time goes.
fn split(c: &Case) -> Factorization {
    let sets = c.model.sets();
    let dofs = DofMap::with_fixed_nodes(c.lat.n_nodes(), &c.lat.boundary).unwrap();
    let t = Instant::now();
    let mut asm = Assembler::new(dofs, &sets).unwrap();
    let t_pattern = secs(t);
    let mut r = vec![0.0; asm.dofs().n_free()];
    let t = Instant::now();
    asm.residual(&sets, &c.x, 10.0, &mut r).unwrap();
    let t_res = secs(t);
    let t = Instant::now();
    let pattern = asm.pattern_id();
    let (_, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
    let t_tan = secs(t);
    let nnz = k.compute_nnz();
    let mut linear = LinearSolver::new();
    let mut rhs = r.clone();
    let t = Instant::now();
    let f = linear.solve(pattern, k.as_ref(), &mut rhs).unwrap();
    let t_first = secs(t);
    let mut rhs = r.clone();
    let t = Instant::now();
    linear.solve(pattern, k.as_ref(), &mut rhs).unwrap();
    let t_numeric = secs(t);
    println!(
        "split {:>6} cells, {:>7} unknowns, {:>6} elements, nnz(K) {:>9}: pattern {:.3} s, \
         residual {:.4} s, residual+tangent {:.4} s, symbolic+numeric {:.3} s, \
         numeric factor+solve {:.3} s ({f:?})",
        c.cells,
        r.len(),
        c.model.n_elements(),
        nnz,
        t_pattern,
        t_res,
        t_tan,
        t_first,
        t_numeric
    );
    f
}

/// Fewer, longer samples for the 10⁵-cell case, whose iteration takes seconds.
fn set_sampling(group: &mut BenchmarkGroup<'_, WallTime>, cells: usize) {
    if cells >= 100_000 {
        group.sample_size(10);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(15));
    } else {
        group.sample_size(20);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(5));
    }
}

/// A nested-dissection order of the unknowns from their nodes' coordinates, timed.
fn nested_dissection_order(
    asm: &mut Assembler,
    sets: &[&dyn ElementSet],
    x: &[epimech::elements::Vector2<f64>],
    r: &mut [f64],
) -> Vec<usize> {
    let coords = unknown_coordinates(asm.dofs(), x);
    let (_, k) = asm.tangent(sets, x, 10.0, r).unwrap();
    let t = Instant::now();
    let order = nested_dissection(&coords, k.symbolic()).unwrap();
    println!(
        "nested dissection of {} unknowns: {:.3} s",
        r.len(),
        secs(t)
    );
    order
}

/// Assembly alone, then the whole iteration under AMD and under nested dissection, on
/// the near-converged case `c` whose first solve used `f`.
fn bench_iterations(group: &mut BenchmarkGroup<'_, WallTime>, c: &Case, f: Factorization) {
    let sets = c.model.sets();
    let dofs = DofMap::with_fixed_nodes(c.lat.n_nodes(), &c.lat.boundary).unwrap();
    let mut asm = Assembler::new(dofs, &sets).unwrap();
    let mut r = vec![0.0; asm.dofs().n_free()];
    group.bench_function(BenchmarkId::new("assembly", c.cells), |b| {
        b.iter(|| {
            let (e, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
            std::hint::black_box((e, k.compute_nnz()));
        })
    });
    if f == Factorization::Lu && c.cells >= 100_000 {
        println!(
            "tangent indefinite at {} cells: LU iterations take minutes, skipped",
            c.cells
        );
        return;
    }
    let mut linear = LinearSolver::new();
    group.bench_function(BenchmarkId::new("iteration", c.cells), |b| {
        b.iter(|| std::hint::black_box(iteration(&mut asm, &sets, &c.x, &mut r, &mut linear)))
    });
    assert!(linear.symbolic_count <= 2, "symbolic analysis redone");
    let order = nested_dissection_order(&mut asm, &sets, &c.x, &mut r);
    let mut nd = LinearSolver::with_ordering(Ordering::Custom(order.clone()));
    group.bench_function(BenchmarkId::new("iteration_nd", c.cells), |b| {
        b.iter(|| std::hint::black_box(iteration(&mut asm, &sets, &c.x, &mut r, &mut nd)))
    });
    let mut mixed = LinearSolver::with_ordering(nd.ordering.clone());
    mixed.mixed_precision = true;
    group.bench_function(BenchmarkId::new("iteration_nd_mixed", c.cells), |b| {
        b.iter(|| std::hint::black_box(iteration(&mut asm, &sets, &c.x, &mut r, &mut mixed)))
    });
    println!(
        "factor at {} cells: values AMD {}, nested dissection {}; flops AMD {:.3e}, nested \
         dissection {:.3e}; refinement steps of the mixed solve {}",
        c.cells,
        linear.factor_len().unwrap_or(0),
        nd.factor_len().unwrap_or(0),
        linear.factor_flops().unwrap_or(0.0),
        nd.factor_flops().unwrap_or(0.0),
        mixed.refinement_steps()
    );
    bench_two_threads(group, c, &mut asm, &order);
}

/// The assembly, the iteration (minimum degree, f64) and the iteration under nested
/// dissection in mixed precision on a pool of two threads (the parallel assembly pass;
/// faer's kernels on both threads for factors of at least 2·10⁷ values), in the same call
/// as the figures above on the caller's pool (one thread under `RAYON_NUM_THREADS=1`).
fn bench_two_threads(
    group: &mut BenchmarkGroup<'_, WallTime>,
    c: &Case,
    asm: &mut Assembler,
    order: &[usize],
) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let sets = c.model.sets();
    let mut r = vec![0.0; asm.dofs().n_free()];
    group.bench_function(BenchmarkId::new("assembly_2t", c.cells), |b| {
        b.iter(|| {
            pool.install(|| {
                let (e, k) = asm.tangent(&sets, &c.x, 10.0, &mut r).unwrap();
                std::hint::black_box((e, k.compute_nnz()));
            })
        })
    });
    let mut linear = LinearSolver::new();
    group.bench_function(BenchmarkId::new("iteration_2t", c.cells), |b| {
        b.iter(|| pool.install(|| iteration(asm, &sets, &c.x, &mut r, &mut linear)))
    });
    let mut mixed = LinearSolver::with_ordering(Ordering::Custom(order.to_vec()));
    mixed.mixed_precision = true;
    group.bench_function(BenchmarkId::new("iteration_nd_mixed_2t", c.cells), |b| {
        b.iter(|| pool.install(|| iteration(asm, &sets, &c.x, &mut r, &mut mixed)))
    });
}

/// The iteration on a strained tissue of about `n` cells, whose indefinite tangent
/// sends the solver to its LU fallback.
fn bench_lu_fallback(group: &mut BenchmarkGroup<'_, WallTime>, n: usize) {
    let c = case(n, 5.0);
    split(&c);
    let sets = c.model.sets();
    let dofs = DofMap::with_fixed_nodes(c.lat.n_nodes(), &c.lat.boundary).unwrap();
    let mut asm = Assembler::new(dofs, &sets).unwrap();
    let mut r = vec![0.0; asm.dofs().n_free()];
    let mut linear = LinearSolver::new();
    group.sample_size(10);
    group.bench_function(BenchmarkId::new("iteration_lu_fallback", c.cells), |b| {
        b.iter(|| std::hint::black_box(iteration(&mut asm, &sets, &c.x, &mut r, &mut linear)))
    });
}

fn bench(cr: &mut Criterion) {
    faer::set_global_parallelism(faer::Par::Seq);
    let max: usize = std::env::var("EPIMECH_BENCH_MAX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let sizes: Vec<usize> = [1_000, 10_000, 100_000]
        .into_iter()
        .filter(|&n| n <= max)
        .collect();
    println!("rayon threads: {}", rayon::current_num_threads());
    let mut group = cr.benchmark_group("newton");
    for &n in &sizes {
        let t = Instant::now();
        let c = case(n, 0.2);
        println!("built {} cells in {:.3} s", c.cells, secs(t));
        let f = split(&c);
        set_sampling(&mut group, n);
        bench_iterations(&mut group, &c, f);
        if n <= 10_000 {
            bench_lu_fallback(&mut group, n);
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
