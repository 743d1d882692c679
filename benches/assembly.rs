//! The assembly's calls on the default run's own tissue (≈ 400 cells), 30 steps after
//! ablation: residual, tangent, energy alone and the element bound's model errors, each
//! one call as a Newton iteration makes it. The default run makes about 1 500 tangents
//! and as many evaluations again of the other three, so these figures times the counts
//! are most of its time (docs/PERFORMANCE.md, session 17).
//!
//! `RAYON_NUM_THREADS=1 cargo bench --workspace --bench assembly`.

use criterion::{criterion_group, criterion_main, Criterion};
use epimech::assembly::Assembler;
use epimech::config::Config;
use epimech::elements::Vector2;
use epimech::newton::System;
use epimech::protocol::protocol_of;
use epimech::stepping::Evolving;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let config = Config::default();
    let cancel = AtomicBool::new(false);
    let mut p = protocol_of(&config, &cancel)
        .expect("the default tissue")
        .expect("not cancelled");
    let w = &config.wound;
    p.ablate(Vector2::new(w.centre[0], w.centre[1]), w.radius)
        .expect("the default wound");
    p.elastic_response().expect("the elastic response");
    let mut t = 0.0;
    for _ in 0..30 {
        t = p.scheduled_step(t).expect("a recoil step").record.time_s;
    }
    let (mut system, u) = p.tissue.step_system(10.0).expect("a step system");
    let mut r = vec![0.0; system.dim()];
    let points: usize = system
        .sets
        .iter()
        .map(|s| (0..s.len()).map(|i| s.stencil(i).n_points()).sum::<usize>())
        .sum();
    println!(
        "default tissue at t = {t} s after ablation: {} unknowns, {} elements, {} local points",
        system.dim(),
        system.parts(),
        points
    );
    let du: Vec<f64> = {
        let (_, k) = system.tangent(&u, &mut r).expect("a tangent");
        std::hint::black_box(k.compute_nnz());
        r.iter().map(|v| -1e-3 * v).collect()
    };
    let mut errors = vec![0.0; system.parts()];
    let mut g = c.benchmark_group("assembly_default");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    g.bench_function("residual", |b| {
        b.iter(|| std::hint::black_box(system.residual(&u, &mut r).unwrap()))
    });
    g.bench_function("energy_only", |b| {
        b.iter(|| std::hint::black_box(system.energy_only(&u).unwrap().unwrap()))
    });
    g.bench_function("tangent", |b| {
        b.iter(|| {
            let (e, k) = system.tangent(&u, &mut r).unwrap();
            std::hint::black_box((e, k.val()[0]))
        })
    });
    g.bench_function("part_model_errors", |b| {
        b.iter(|| {
            system.part_model_errors(&u, &du, &mut errors).unwrap();
            std::hint::black_box(errors[0])
        })
    });
    // Each set alone (nodal bars, vertex bars, cells, drags, supports, cut loads in the
    // model's order), to tell the elements' shares apart.
    let x = system.positions.clone();
    for (k, set) in system.sets.iter().enumerate() {
        let dofs = system.assembler.dofs().clone();
        let mut one = Assembler::new(dofs, &[*set]).expect("one set");
        g.bench_function(format!("tangent_set{k}_{}", set.len()), |b| {
            b.iter(|| {
                let (e, k) = one.tangent(&[*set], &x, 10.0, &mut r).unwrap();
                std::hint::black_box((e, k.val().len()))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
