//! Cost of the parts of one Newton iteration on the tyssue sheets (examples/data/tyssue,
//! set S, at the files' state): assembly of energy, residual and tangent, and one numeric
//! Cholesky factorisation with its solve (symbolic analysis cached, shift 1 so that the
//! matrix is positive definite: the cost does not depend on the values). docs/PERFORMANCE.md
//! combines these with the iteration counts of the example's relaxations.
//!
//! `cargo bench --bench vertex_model`

// The bench uses part of the example's model (no gradient norm).
#[allow(dead_code)]
#[path = "../examples/vertex_model/sheet.rs"]
mod sheet;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use epimech_core::assembly::Assembler;
use epimech_core::linsolve::{LinearSolve, LinearSolver};
use sheet::{Parameters, Sheet, VertexModel};
use std::path::Path;
use std::time::Duration;

fn bench(cr: &mut Criterion) {
    let mut group = cr.benchmark_group("vertex_model");
    group.sample_size(20);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(3));
    for cells in [95, 396, 1589] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("examples/data/tyssue/sheet_{cells}"));
        let sheet = Sheet::read(&dir).unwrap();
        let model =
            VertexModel::new(&sheet, &Parameters::from_sheet(&sheet, "S").unwrap()).unwrap();
        let sets = model.sets();
        let mut asm = Assembler::new(sheet.rigid_body_dofs().unwrap(), &sets).unwrap();
        let x = &sheet.vertices;
        let mut r = vec![0.0; asm.dofs().n_free()];
        group.bench_function(BenchmarkId::new("energy", cells), |b| {
            b.iter(|| std::hint::black_box(asm.energy(&sets, x, 0.0).unwrap()))
        });
        group.bench_function(BenchmarkId::new("residual", cells), |b| {
            b.iter(|| std::hint::black_box(asm.residual(&sets, x, 0.0, &mut r).unwrap()))
        });
        group.bench_function(BenchmarkId::new("tangent", cells), |b| {
            b.iter(|| {
                let (e, k) = asm.tangent(&sets, x, 0.0, &mut r).unwrap();
                std::hint::black_box((e, k.compute_nnz()))
            })
        });
        let pattern = asm.pattern_id();
        let (_, k) = asm.tangent(&sets, x, 0.0, &mut r).unwrap();
        let k = k.clone();
        let mut linear = LinearSolver::new();
        let mut rhs = r.clone();
        assert!(linear
            .solve_shifted(pattern, k.as_ref(), 1.0, &mut rhs)
            .unwrap());
        group.bench_function(BenchmarkId::new("cholesky", cells), |b| {
            b.iter(|| {
                rhs.copy_from_slice(&r);
                std::hint::black_box(
                    linear
                        .solve_shifted(pattern, k.as_ref(), 1.0, &mut rhs)
                        .unwrap(),
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
