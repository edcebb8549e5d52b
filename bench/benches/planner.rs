//! Planner throughput on one thread: Manhattan plans (basic L = 50, obstacle L = 100) and RRT* maze plans (L = 20) on random problems.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use l2e_planning::sample::{random_maze_problem, random_push_problem};
use l2e_planning::{manhattan, rrt};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

const PROBLEMS: usize = 256;

fn planners(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let basic: Vec<_> = (0..PROBLEMS)
        .map(|_| random_push_problem(&mut rng))
        .collect();
    let obstacle: Vec<_> = std::iter::repeat_with(|| random_push_problem(&mut rng))
        .filter(|p| p.validate(true).is_ok())
        .take(PROBLEMS)
        .collect();
    let mazes: Vec<_> = (0..PROBLEMS)
        .map(|_| random_maze_problem(&mut rng))
        .collect();

    let mut g = c.benchmark_group("planner");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("manhattan-basic-L50", |b| {
        b.iter(|| {
            i += 1;
            let p = &basic[i % PROBLEMS];
            black_box(manhattan::plan(p, 50, 0, false, &mut rng).unwrap())
        })
    });
    g.bench_function("manhattan-obstacle-L100", |b| {
        b.iter(|| {
            i += 1;
            let p = &obstacle[i % PROBLEMS];
            black_box(manhattan::plan(p, 100, 1, true, &mut rng))
        })
    });
    g.bench_function("rrt-star-maze-L20", |b| {
        b.iter(|| {
            i += 1;
            let p = &mazes[i % PROBLEMS];
            black_box(rrt::plan(p, 20, &mut rng))
        })
    });
    g.finish();
}

criterion_group!(benches, planners);
criterion_main!(benches);
