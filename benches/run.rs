//! The default wound run (issue target: ≤ 3 s wall in release), without file outputs so that
//! the figure is the simulation's.

use criterion::{criterion_group, criterion_main, Criterion};
use epimech::config::Config;
use epimech::protocol::{run, RecordLog};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

fn default_run(c: &mut Criterion) {
    let config = Config::default();
    let cancel = AtomicBool::new(false);
    let mut g = c.benchmark_group("wound");
    g.sample_size(10).measurement_time(Duration::from_secs(40));
    g.bench_function("default_run", |b| {
        b.iter(|| {
            let mut sink = RecordLog::default();
            let s = run(&config, &mut sink, &cancel).expect("default run");
            assert!(s.closed, "the default run closes: {}", s.stop_reason);
        })
    });
    g.finish();
}

criterion_group!(benches, default_run);
criterion_main!(benches);
