//! Criterion benchmarks of the shard: S^bias_{100,1000} inserts on one core and in-process sampling of 256-row batches.

use criterion::{Criterion, criterion_group, criterion_main};
use l2e_bench::replay::bench_shard;
use l2e_replay::load::synthetic_episode;
use l2e_replay::store::Batch;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn inserts(c: &mut Criterion) {
    let shard = bench_shard("bias:100:1000", 1_000_000, 0).unwrap();
    let run = shard.config().run.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut seq = 0;
    let mut g = c.benchmark_group("replay");
    g.sample_size(20);
    g.bench_function("insert_bias_100_1000", |b| {
        b.iter(|| {
            let ep = synthetic_episode(&mut rng, &run, "bench", seq).unwrap();
            seq += 1;
            shard.insert_blocking(ep).unwrap()
        })
    });
    g.finish();
}

fn sampling(c: &mut Criterion) {
    let shard = bench_shard("uni:100", 1_000_000, 0).unwrap();
    let run = shard.config().run.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for seq in 0..40 {
        shard
            .insert_blocking(synthetic_episode(&mut rng, &run, "fill", seq).unwrap())
            .unwrap();
    }
    let mut batch = Batch::default();
    c.bench_function("sample_batch_256", |b| {
        b.iter(|| {
            shard
                .sample_blocking(&mut rng, 256, &mut batch, false)
                .unwrap()
        })
    });
}

criterion_group!(benches, inserts, sampling);
criterion_main!(benches);
