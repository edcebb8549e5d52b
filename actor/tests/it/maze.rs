//! Maze rules: determinism, reset draws, walls and obstacles block moves, noise and clipping.

use crate::common;

use l2e_actor::{Env, EpisodeStart, MazeConfig, MazeEnv};
use l2e_core::geometry::{Rect, maze_point_free};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn run(env: &mut MazeEnv, seed: u64, steps: usize) -> Vec<u32> {
    env.reset(seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let mut out = Vec::new();
    let mut obs = [0.0f32; 2];
    for _ in 0..steps {
        let a = common::random_action(&mut rng, 2);
        env.step(&a);
        env.observation(&mut obs);
        out.extend(obs.map(f32::to_bits));
    }
    out
}

#[test]
fn same_seed_same_actions_bitwise_equal() {
    let mut a = MazeEnv::published();
    let mut b = MazeEnv::published();
    let _ = run(&mut a, 5, 100);
    let ra = run(&mut a, 6, 250);
    let rb = run(&mut b, 6, 250);
    common::assert_same_run(&ra, &rb, 2, "maze seed 6");
    assert_ne!(run(&mut b, 7, 250), ra);
}

#[test]
fn reset_draws_obey_the_rules() {
    let mut env = MazeEnv::published();
    for seed in 0..500u64 {
        env.reset(seed);
        let EpisodeStart::Maze {
            start,
            goal,
            obstacles,
        } = env.start().clone()
        else {
            panic!("maze start expected");
        };
        assert_eq!(obstacles.len(), 3);
        for r in &obstacles {
            assert!(
                r.x0 >= 0.0 && r.y0 >= 0.0 && r.x1 <= 1.0 && r.y1 <= 1.0,
                "{r:?}"
            );
            assert!(r.x1 - r.x0 >= 0.1 && r.y1 - r.y0 >= 0.1, "{r:?}");
        }
        assert!(maze_point_free(start, &obstacles) && maze_point_free(goal, &obstacles));
        assert_eq!(env.position(), start);
        assert_eq!(env.obstacles(), &obstacles[..]);
        let mut g = [0.0f32; 2];
        env.achieved_goal(&mut g);
        assert_eq!(g, start);
    }
}

/// A maze without noise.
fn exact() -> MazeEnv {
    MazeEnv::new(MazeConfig {
        obstacles: 3,
        action_noise: 0.0,
    })
    .unwrap()
}

#[test]
fn walls_block_moves() {
    let mut env = exact();
    env.reset_to(0, vec![], [0.95, 0.5], [0.5, 0.5]).unwrap();
    env.step(&[0.1, 0.0]);
    assert_eq!(
        env.position(),
        [0.95, 0.5],
        "a move out of the world does nothing"
    );
    env.step(&[0.05, 0.0]);
    assert_eq!(env.position(), [1.0, 0.5], "the boundary itself is inside");
    env.step(&[0.01, 0.05]);
    assert_eq!(env.position(), [1.0, 0.5]);
    env.reset_to(0, vec![], [0.02, 0.02], [0.5, 0.5]).unwrap();
    env.step(&[-0.05, 0.05]);
    assert_eq!(env.position(), [0.02, 0.02]);
}

#[test]
fn obstacles_block_moves() {
    let mut env = exact();
    let wall = Rect::from_corners([0.4, 0.0], [0.5, 0.8]);
    env.reset_to(0, vec![wall], [0.35, 0.5], [0.9, 0.5])
        .unwrap();
    env.step(&[0.1, 0.0]);
    assert_eq!(
        env.position(),
        [0.35, 0.5],
        "a move into an obstacle leaves the position unchanged"
    );
    // A shorter move that stays free is applied.
    env.step(&[0.04, 0.0]);
    assert!((env.position()[0] - 0.39).abs() < 1e-6);
    // Walking around it: up past its top, across, down.
    let mut noisy = MazeEnv::new(MazeConfig {
        obstacles: 3,
        action_noise: 0.01,
    })
    .unwrap();
    noisy
        .reset_to(3, vec![wall], [0.35, 0.5], [0.9, 0.5])
        .unwrap();
    for _ in 0..200 {
        let p = noisy.position();
        let a = if p[0] < 0.55 && p[1] < 0.9 {
            [0.0, 0.1]
        } else if p[0] < 0.6 {
            [0.1, 0.0]
        } else {
            [0.0, -0.1]
        };
        noisy.step(&a);
        assert!(
            maze_point_free(noisy.position(), &[wall]),
            "walked into the wall: {:?}",
            noisy.position()
        );
    }
    assert!(
        noisy.position()[0] > 0.5,
        "got around the wall: {:?}",
        noisy.position()
    );
}

#[test]
fn actions_are_clipped_and_noise_is_bounded() {
    let mut env = MazeEnv::published();
    env.reset_to(1, vec![], [0.5, 0.5], [0.9, 0.9]).unwrap();
    let mut prev = env.position();
    let mut sum = [0.0f64; 2];
    let n = 2000;
    for t in 0..n {
        let a = if t % 2 == 0 { [3.0, -3.0] } else { [-3.0, 3.0] };
        env.step(&a);
        let p = env.position();
        let d = [p[0] - prev[0], p[1] - prev[1]];
        for i in 0..2 {
            assert!(d[i].abs() <= 0.1 + 1e-6, "step {d:?}");
            assert!(d[i].abs() >= 0.09 - 1e-6, "noise at most 0.01: {d:?}");
            sum[i] += (d[i].abs() - 0.095) as f64;
        }
        prev = p;
    }
    // Clipped to 0.1 after noise: |d| = 0.1 - |noise| half the time... mean of |d| is 0.0975.
    for s in sum {
        let mean = s / n as f64 + 0.095;
        assert!((mean - 0.0975).abs() < 0.0005, "mean step {mean}");
    }
}

#[test]
fn success_within_tolerance() {
    let mut env = exact();
    env.reset_to(0, vec![], [0.5, 0.5], [0.53, 0.53]).unwrap();
    assert!(env.success());
    env.reset_to(0, vec![], [0.5, 0.5], [0.54, 0.54]).unwrap();
    assert!(!env.success());
    env.step(&[0.04, 0.04]);
    assert!(env.success());
}

#[test]
fn bad_configs_and_starts_are_rejected() {
    assert!(
        MazeEnv::new(MazeConfig {
            obstacles: 3,
            action_noise: f32::NAN
        })
        .is_err()
    );
    assert!(
        MazeEnv::new(MazeConfig {
            obstacles: 1000,
            action_noise: 0.01
        })
        .is_err()
    );
    let mut env = exact();
    let wall = Rect::from_corners([0.4, 0.0], [0.5, 0.8]);
    assert!(
        env.reset_to(0, vec![wall], [0.45, 0.5], [0.9, 0.9])
            .is_err()
    );
    assert!(env.reset_to(0, vec![], [0.5, 0.5], [1.1, 0.9]).is_err());
    assert_eq!(
        MazeConfig::published(),
        MazeConfig {
            obstacles: 3,
            action_noise: 0.01
        }
    );
}
