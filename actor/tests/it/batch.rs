//! Batches: seeds per environment, flat buffers, determinism sequential and parallel.

use crate::common;

use l2e_actor::env::seed::env_seed;
use l2e_actor::{Env, EnvBatch, MazeEnv, PushEnv};
use l2e_core::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn push_batch(m: usize, scenario: Scenario) -> EnvBatch<PushEnv> {
    EnvBatch::new(
        (0..m)
            .map(|_| PushEnv::published(scenario).unwrap())
            .collect(),
    )
    .unwrap()
}

/// Observations of a batch episode driven by the scripted pusher.
fn push_run(batch: &mut EnvBatch<PushEnv>, seed: u64, steps: usize) -> Vec<u32> {
    batch.reset(seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out: Vec<u32> = batch.observations().iter().map(|x| x.to_bits()).collect();
    for _ in 0..steps {
        let actions: Vec<f32> = batch
            .envs()
            .iter()
            .flat_map(|e| common::chase_action(e, &mut rng))
            .collect();
        batch.step(&actions).unwrap();
        out.extend(batch.observations().iter().map(|x| x.to_bits()));
        out.extend(batch.achieved_goals().iter().map(|x| x.to_bits()));
    }
    out
}

#[test]
fn two_runs_from_one_seed_are_bitwise_equal_sequential_and_parallel() {
    for scenario in [Scenario::PushBasic, Scenario::PushObstacle] {
        let mut a = push_batch(4, scenario);
        let mut b = push_batch(4, scenario);
        b.set_parallel(true);
        let _ = push_run(&mut a, 1, 30);
        let ra = push_run(&mut a, 2, 120);
        let rb = push_run(&mut b, 2, 120);
        common::assert_same_run(&ra, &rb, 1, &format!("{scenario} batch"));
    }
    let mut a = EnvBatch::new((0..8).map(|_| MazeEnv::published()).collect()).unwrap();
    let mut b = EnvBatch::new((0..8).map(|_| MazeEnv::published()).collect()).unwrap();
    b.set_parallel(true);
    for batch in [&mut a, &mut b] {
        batch.reset(3);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..250 {
            let actions = common::random_action(&mut rng, 16);
            batch.step(&actions).unwrap();
        }
    }
    assert_eq!(a.observations(), b.observations());
    assert_eq!(a.successes(), b.successes());
}

#[test]
fn env_i_gets_the_mixed_seed_and_buffers_are_row_major() {
    let mut batch = push_batch(3, Scenario::PushBasic);
    batch.reset(42);
    let mut single = PushEnv::published(Scenario::PushBasic).unwrap();
    let mut starts = Vec::new();
    for i in 0..3 {
        single.reset(env_seed(42, i));
        assert_eq!(batch.env(i).start(), single.start());
        let mut obs = [0.0f32; 10];
        single.observation(&mut obs);
        assert_eq!(&batch.observations()[i * 10..(i + 1) * 10], &obs);
        let mut g = [0.0f32; 6];
        single.achieved_goal(&mut g);
        assert_eq!(&batch.achieved_goals()[i * 6..(i + 1) * 6], &g);
        starts.push(batch.env(i).start().clone());
    }
    assert_ne!(starts[0], starts[1], "environments get different episodes");
    // One step with distinct actions per row moves each finger by its own row.
    let actions = [0.05, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.05];
    batch.step(&actions).unwrap();
    for i in 0..3 {
        let f = &batch.observations()[i * 10..i * 10 + 3];
        assert!(
            f[i] > 0.03 || (i == 2 && f[2] > 0.14 + 0.03),
            "env {i} finger {f:?}"
        );
    }
    assert_eq!(batch.successes().len(), 3);
    assert_eq!(batch.success(0), batch.env(0).success());
    // Resetting one environment leaves the others alone.
    let before = batch.observations()[10..].to_vec();
    batch.reset_one(0, 7);
    assert_eq!(&batch.observations()[10..], &before[..]);
    single.reset(7);
    assert_eq!(batch.env(0).start(), single.start());
}

#[test]
fn bad_batches_and_bad_action_buffers_are_rejected() {
    assert!(EnvBatch::<MazeEnv>::new(vec![]).is_err());
    let mixed = vec![
        PushEnv::published(Scenario::PushBasic).unwrap(),
        PushEnv::published(Scenario::PushObstacle).unwrap(),
    ];
    assert!(
        EnvBatch::new(mixed)
            .unwrap_err()
            .to_string()
            .contains("mixed scenarios")
    );
    let mut batch = EnvBatch::new(vec![MazeEnv::published(), MazeEnv::published()]).unwrap();
    let err = batch.step(&[0.0; 3]).unwrap_err();
    assert!(err.to_string().contains("expected 4"), "{err}");
    assert_eq!(batch.scenario(), Scenario::Maze);
    assert_eq!(batch.len(), 2);
}
