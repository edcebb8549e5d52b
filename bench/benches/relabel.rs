//! Criterion benches of the replay strategies on the numpy anchor's setup
//! (T = 250, L = 50, D = 6, pool of 10,000 plans, all uniform in [-1.3, 1.3]).
//!
//! `L2E_QUICK=N cargo bench -p l2e-bench --bench relabel` skips criterion and
//! times S^bias_{100,1000} with every available kernel instead, the kernels
//! taking turns episode by episode (N rounds), and prints the minimum and the
//! median per kernel: on a shared machine that compares kernels fairly.

use criterion::{Criterion, criterion_group};
use l2e_bench::relabel::BenchSetup;
use l2e_core::relabel::{KernelKind, Relabeler, Strategy};
use std::hint::black_box;
use std::time::Instant;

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
    // every kernel this CPU runs, for comparison (the detected one is also timed above)
    let rf = *setup.relabeler.reward_fn();
    for kind in KernelKind::available() {
        setup.relabeler = Relabeler::with_kernel(rf, kind).unwrap();
        let strategy = Strategy::Biased { n: 100, m: 1000 };
        group.bench_function(format!("bias_100_1000_{}", kind.name()), |b| {
            b.iter(|| black_box(setup.run(strategy).unwrap()))
        });
    }
    group.finish();
}

/// Min / median ms per episode of S^bias_{100,1000} for every available kernel, interleaved.
fn quick(rounds: usize) {
    let strategy = Strategy::Biased { n: 100, m: 1000 };
    let mut setups: Vec<(KernelKind, BenchSetup, Vec<f64>)> = KernelKind::available()
        .map(|kind| {
            let mut s = BenchSetup::new(0);
            let rf = *s.relabeler.reward_fn();
            s.relabeler = Relabeler::with_kernel(rf, kind).unwrap();
            black_box(s.run(strategy).unwrap());
            (kind, s, Vec::new())
        })
        .collect();
    for round in 0..rounds {
        for (kind, s, times) in &mut setups {
            // the portable kernel (a libm fma call per term on x86-64) is timed less often
            if *kind == KernelKind::Portable && round % 10 != 0 {
                continue;
            }
            let start = Instant::now();
            black_box(s.run(strategy).unwrap());
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    for (kind, _, mut times) in setups {
        times.sort_by(f64::total_cmp);
        println!(
            "bias_100_1000 {:>8}: min {:7.3} ms, median {:7.3} ms ({} episodes)",
            kind.name(),
            times[0],
            times[times.len() / 2],
            times.len()
        );
    }
}

criterion_group!(benches, strategies);

fn main() {
    if let Some(rounds) = std::env::var("L2E_QUICK").ok().and_then(|v| v.parse().ok()) {
        quick(rounds);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
