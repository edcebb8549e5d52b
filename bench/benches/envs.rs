//! Environment throughput on one thread: push-basic, push-obstacle and maze steps with uniform random actions, and push-basic under a scripted pusher (contact-heavy).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use l2e_actor::{Env, MazeEnv, PushEnv};
use l2e_bench::envs::{pusher_rollout_steps_per_s, rollout_steps_per_s};
use l2e_core::Scenario;
use std::time::Duration;

/// Steps per measured iteration (one full episode for pushing, many for the maze).
const PUSH_STEPS: usize = 250;
const MAZE_STEPS: usize = 25_000;

fn push(c: &mut Criterion, scenario: Scenario) {
    let mut env = PushEnv::published(scenario).expect("pushing scenario");
    let mut g = c.benchmark_group("envs");
    g.throughput(Throughput::Elements(PUSH_STEPS as u64));
    g.measurement_time(Duration::from_secs(8));
    let mut seed = 0u64;
    g.bench_function(format!("{scenario}-episode"), |b| {
        b.iter(|| {
            seed += 1;
            rollout_steps_per_s(&mut env, PUSH_STEPS, seed)
        })
    });
    g.finish();
    let s = env.stats();
    println!(
        "{scenario}: simulated {} / skipped {} physics sub-steps over {} steps",
        s.simulated_substeps, s.skipped_substeps, s.steps
    );
}

/// The contact-heavy case: the scripted pusher keeps the box awake much of the time.
fn pusher(c: &mut Criterion, scenario: Scenario) {
    let mut env = PushEnv::published(scenario).expect("pushing scenario");
    let mut g = c.benchmark_group("envs");
    g.throughput(Throughput::Elements(PUSH_STEPS as u64));
    g.measurement_time(Duration::from_secs(8));
    let mut seed = 0u64;
    g.bench_function(format!("{scenario}-pusher-episode"), |b| {
        b.iter(|| {
            seed += 1;
            pusher_rollout_steps_per_s(&mut env, PUSH_STEPS, seed)
        })
    });
    g.finish();
    let s = env.stats();
    println!(
        "{scenario} pusher: simulated {} / skipped {} physics sub-steps over {} steps",
        s.simulated_substeps, s.skipped_substeps, s.steps
    );
}

fn maze(c: &mut Criterion) {
    let mut env = MazeEnv::published();
    let mut g = c.benchmark_group("envs");
    g.throughput(Throughput::Elements(MAZE_STEPS as u64));
    let mut seed = 0u64;
    g.bench_function("maze-100-episodes", |b| {
        b.iter(|| {
            seed += 1;
            rollout_steps_per_s(&mut env, MAZE_STEPS, seed)
        })
    });
    g.finish();
    assert_eq!(env.scenario(), Scenario::Maze);
}

fn benches(c: &mut Criterion) {
    push(c, Scenario::PushBasic);
    push(c, Scenario::PushObstacle);
    pusher(c, Scenario::PushBasic);
    maze(c);
}

criterion_group! {
    name = envs;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_secs(1));
    targets = benches
}
criterion_main!(envs);
