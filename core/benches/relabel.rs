//! Criterion benches of the replay strategies on the numpy anchor's setup
//! (T = 250, L = 50, D = 6, pool of 10,000 plans, all uniform in [-1.3, 1.3]).

use criterion::{Criterion, criterion_group, criterion_main};
use l2e_core::relabel::bench::BenchSetup;
use l2e_core::relabel::{KernelKind, Relabeler, Strategy};
use std::hint::black_box;

fn strategies(c: &mut Criterion) {
    let mut setup = BenchSetup::new(0);
    let mut group = c.benchmark_group("relabel");
    group.sample_size(30);
    for (name, strategy) in [
        ("bias_100_1000", Strategy::Biased { n: 100, m: 1000 }),
        ("bias_10_100", Strategy::Biased { n: 10, m: 100 }),
        ("uni_1000", Strategy::Uniform { n: 1000 }),
    ] {
        group.bench_function(name, |b| b.iter(|| black_box(setup.run(strategy).unwrap())));
    }
    // the fallback kernel, for comparison
    if KernelKind::detect() != KernelKind::Portable {
        let rf = *setup.relabeler.reward_fn();
        setup.relabeler = Relabeler::with_kernel(rf, KernelKind::Portable).unwrap();
        let strategy = Strategy::Biased { n: 100, m: 1000 };
        group.bench_function("bias_100_1000_portable", |b| {
            b.iter(|| black_box(setup.run(strategy).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, strategies);
criterion_main!(benches);
