//! Pushing environment rules: determinism, reset draws, finger limits, the bar, the exact shortcut.

use crate::common;

use common::{chase_action, chase_episode};
use l2e_actor::{Env, EpisodeStart, PushConfig, PushEnv};
use l2e_core::Scenario;
use l2e_core::geometry::{
    BOX_REST_Z, FINGER_XY_LIMIT, FINGER_Z_NOMINAL, FINGER_Z_RANGE, finger_box_separated,
    finger_touches_bar, obstacle_start_feasible,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn same_seed_same_actions_bitwise_equal_even_after_another_episode() {
    for scenario in [Scenario::PushBasic, Scenario::PushObstacle] {
        let mut a = PushEnv::published(scenario).unwrap();
        let mut b = PushEnv::published(scenario).unwrap();
        // a has history: another episode first.
        let _ = chase_episode(&mut a, 99, 120);
        let ra = chase_episode(&mut a, 7, 250);
        let rb = chase_episode(&mut b, 7, 250);
        common::assert_same_run(&ra, &rb, 10, &format!("{scenario} seed 7"));
        assert!(a.stats().simulated_substeps > 0);
        // The box really moved (the trajectory exercises contact).
        let moved = {
            let s = a.start().state();
            let (p, _) = a.box_pose();
            ((p[0] - s[3]).powi(2) + (p[1] - s[4]).powi(2)).sqrt()
        };
        assert!(moved > 0.1, "{scenario}: box moved only {moved}");
        // A different seed gives a different episode.
        assert_ne!(chase_episode(&mut b, 8, 10), rb[..110].to_vec());
    }
}

#[test]
fn shortcut_matches_full_simulation() {
    for scenario in [Scenario::PushBasic, Scenario::PushObstacle] {
        let mut fast = PushEnv::published(scenario).unwrap();
        let mut full = PushEnv::published(scenario).unwrap();
        full.set_shortcut(false);
        for seed in 0..12u64 {
            let rf = chase_episode(&mut fast, seed, 250);
            let rs = chase_episode(&mut full, seed, 250);
            common::assert_same_run(
                &rf,
                &rs,
                10,
                &format!("{scenario} seed {seed}: shortcut vs full"),
            );
        }
        assert!(fast.stats().skipped_substeps > 0, "the shortcut was used");
        assert_eq!(full.stats().skipped_substeps, 0);
    }
}

#[test]
fn reset_draws_obey_the_rules() {
    for (scenario, random_finger) in [
        (Scenario::PushBasic, false),
        (Scenario::PushBasic, true),
        (Scenario::PushObstacle, false),
        (Scenario::PushObstacle, true),
    ] {
        let mut env = PushEnv::new(PushConfig {
            random_finger_start: random_finger,
            ..PushConfig::published(scenario)
        })
        .unwrap();
        let mut finger_spread = 0.0f32;
        for seed in 0..300u64 {
            env.reset(seed);
            let EpisodeStart::Push {
                finger,
                box_pos,
                goal,
            } = env.start().clone()
            else {
                panic!("push start expected");
            };
            if random_finger {
                assert!(
                    finger[0].abs() <= 1.0 && finger[1].abs() <= 1.0,
                    "{finger:?}"
                );
                finger_spread = finger_spread.max(finger[0].abs()).max(finger[1].abs());
            } else {
                assert_eq!([finger[0], finger[1]], [0.0, 0.0]);
            }
            assert_eq!(finger[2], FINGER_Z_NOMINAL);
            for v in [box_pos[0], box_pos[1], goal[0], goal[1]] {
                assert!(v.abs() <= 1.3, "{box_pos:?} {goal:?}");
            }
            assert_eq!(box_pos[2], BOX_REST_Z);
            assert!(finger_box_separated(
                [finger[0], finger[1]],
                [box_pos[0], box_pos[1]]
            ));
            if scenario == Scenario::PushObstacle {
                assert!(obstacle_start_feasible(
                    finger,
                    [box_pos[0], box_pos[1]],
                    goal
                ));
            }
            // The observation is the start.
            let mut obs = [0.0f32; 10];
            env.observation(&mut obs);
            assert_eq!(&obs[..3], &finger);
            assert_eq!(&obs[3..6], &box_pos);
            assert_eq!(&obs[6..], &[1.0, 0.0, 0.0, 0.0]);
            let mut g = [0.0f32; 6];
            env.achieved_goal(&mut g);
            assert_eq!(g.to_vec(), env.start().state());
            assert_eq!(env.steps(), 0);
        }
        if random_finger {
            assert!(finger_spread > 0.9, "finger starts cover [-1, 1]^2");
        }
    }
}

fn noisy(obstacle: bool) -> PushEnv {
    PushEnv::new(PushConfig {
        obstacle,
        action_noise: 0.5,
        drift: false,
        clip_before_perturb: false,
        random_finger_start: false,
    })
    .unwrap()
}

#[test]
fn finger_limits_hold() {
    let mut env = noisy(false);
    let pushes: [[f32; 3]; 6] = [
        [0.1, 0.0, 0.0],
        [-0.1, 0.0, 0.0],
        [0.0, 0.1, 0.0],
        [0.0, -0.1, 0.0],
        [0.0, 0.0, 0.1],
        [0.0, 0.0, -0.1],
    ];
    for (k, a) in pushes.iter().enumerate() {
        // Box out of the way in a far corner.
        let box_xy = if k == 0 || k == 2 {
            [-1.2, -1.2]
        } else {
            [1.2, 1.2]
        };
        env.reset_to(k as u64, [0.0, 0.0, FINGER_Z_NOMINAL], box_xy, [0.0, 0.0])
            .unwrap();
        let mut extreme = f32::NEG_INFINITY;
        for _ in 0..60 {
            env.step(a);
            let f = env.finger();
            assert!(
                f[0].abs() < FINGER_XY_LIMIT && f[1].abs() < FINGER_XY_LIMIT,
                "{f:?}"
            );
            assert!(f[2] > FINGER_Z_RANGE.0 && f[2] < FINGER_Z_RANGE.1, "{f:?}");
            let body = env.finger_body();
            for i in 0..3 {
                assert!(
                    (body[i] - f[i]).abs() < 1e-6,
                    "the kinematic body follows the finger: {body:?} {f:?}"
                );
            }
            let axis = a.iter().position(|v| *v != 0.0).unwrap();
            extreme = extreme.max(f[axis] * a[axis].signum());
        }
        // It got right up to the limit.
        let limit = match k {
            0..=3 => FINGER_XY_LIMIT,
            4 => FINGER_Z_RANGE.1,
            _ => -FINGER_Z_RANGE.0,
        };
        assert!(
            (extreme - limit).abs() < 0.01,
            "push {a:?} reached {extreme}, limit {limit}"
        );
    }
}

#[test]
fn the_bar_stops_the_finger() {
    let mut env = noisy(true);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Into the long side from below and above, into both ends, down onto the top.
    let cases: [([f32; 3], [f32; 3]); 6] = [
        ([0.0, -0.3, FINGER_Z_NOMINAL], [0.0, 0.1, 0.0]),
        ([0.3, 0.7, FINGER_Z_NOMINAL], [0.0, -0.1, 0.0]),
        ([-1.2, 0.2, FINGER_Z_NOMINAL], [0.1, 0.0, 0.0]),
        ([1.2, 0.2, 0.2], [-0.1, 0.0, 0.0]),
        ([0.2, 0.2, 0.6], [0.0, 0.0, -0.1]),
        ([0.5, -0.2, 0.5], [0.0, 0.1, -0.1]),
    ];
    for (f0, a) in cases {
        env.reset_to(1, f0, [-1.2, -1.2], [1.2, 1.2]).unwrap();
        let mut closest = f32::INFINITY;
        for _ in 0..40 {
            let jitter = common::random_action(&mut rng, 3);
            env.step(&[
                a[0] + jitter[0] * 0.2,
                a[1] + jitter[1] * 0.2,
                a[2] + jitter[2] * 0.2,
            ]);
            let f = env.finger();
            assert!(!finger_touches_bar(f), "finger {f:?} touches the bar");
            let d = bar_distance(f);
            closest = closest.min(d);
        }
        assert!(
            closest < 0.01,
            "from {f0:?} the finger got only within {closest} of the bar"
        );
    }
}

/// Gap between the finger sphere and the bar.
fn bar_distance(f: [f32; 3]) -> f32 {
    use l2e_core::geometry::{BAR_CENTER, BAR_HALF_EXTENTS, FINGER_RADIUS, FINGER_Z_ORIGIN};
    let p = [f[0], f[1], f[2] + FINGER_Z_ORIGIN];
    let mut s = 0.0f32;
    for i in 0..3 {
        let d = ((p[i] - BAR_CENTER[i]).abs() - BAR_HALF_EXTENTS[i]).max(0.0);
        s += d * d;
    }
    s.sqrt() - FINGER_RADIUS
}

#[test]
fn the_bar_blocks_the_box() {
    // The finger pushes the box into the bar's long side, 0.04 past contact, then backs off.
    // (Squeezed much further, the kinematic finger would force the box over the
    // bar, as any kinematic pusher does.)
    let config = PushConfig {
        action_noise: 0.0,
        ..PushConfig::published(Scenario::PushObstacle)
    };
    let mut env = PushEnv::new(config).unwrap();
    env.reset_to(2, [0.0, -0.87, FINGER_Z_NOMINAL], [0.0, -0.6], [0.0, 1.0])
        .unwrap();
    for _ in 0..6 {
        env.step(&[0.0, 0.1, 0.0]);
    }
    // Without the bar the box would be at y = -0.01 (front face at 0.19).
    let bar_face = 0.2 - 0.05;
    let (p, _) = env.box_pose();
    assert!(
        p[1] + 0.2 < bar_face + 0.005,
        "box front at {} went into the bar",
        p[1] + 0.2
    );
    for _ in 0..2 {
        env.step(&[0.0, -0.1, 0.0]);
    }
    let (p, q) = env.box_pose();
    assert!(
        p[1] + 0.2 < bar_face + 0.002 && p[1] + 0.2 > bar_face - 0.01,
        "box at {p:?}"
    );
    assert!(
        (p[2] - BOX_REST_Z).abs() < 0.005 && q[0].abs() > 0.999,
        "box flat on the table: {p:?} {q:?}"
    );
}

#[test]
fn success_is_box_within_tolerance_of_the_goal() {
    let mut env = PushEnv::new(PushConfig {
        action_noise: 0.0,
        ..PushConfig::published(Scenario::PushBasic)
    })
    .unwrap();
    env.reset_to(0, [-0.3, 0.0, FINGER_Z_NOMINAL], [0.0, 0.0], [0.0, 0.05])
        .unwrap();
    assert!(env.success());
    env.reset_to(0, [-0.3, 0.0, FINGER_Z_NOMINAL], [0.0, 0.0], [0.5, 0.0])
        .unwrap();
    assert!(!env.success());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut reached = false;
    for _ in 0..30 {
        let a = chase_action(&env, &mut rng);
        env.step(&a);
        let (p, _) = env.box_pose();
        let d = ((p[0] - 0.5).powi(2) + p[1].powi(2)).sqrt();
        assert_eq!(env.success(), d < 0.1);
        reached |= env.success();
    }
    assert!(reached, "the scripted pusher passes through the goal");
}

#[test]
fn bad_config_and_bad_starts_are_rejected() {
    let bad = PushConfig {
        action_noise: -1.0,
        ..PushConfig::published(Scenario::PushBasic)
    };
    assert!(
        PushEnv::new(bad)
            .unwrap_err()
            .to_string()
            .contains("push.action_noise")
    );
    assert!(PushEnv::published(Scenario::Maze).is_err());
    let mut env = PushEnv::published(Scenario::PushBasic).unwrap();
    assert!(
        env.reset_to(0, [0.0, 0.0, 0.05], [1.0, 1.0], [0.0, 0.0])
            .is_err()
    );
    assert!(
        env.reset_to(0, [0.0, 0.0, 0.14], [1.6, 1.0], [0.0, 0.0])
            .is_err()
    );
    assert_eq!(
        PushConfig::published(Scenario::PushObstacle).action_noise,
        0.5
    );
    assert!(!PushConfig::published(Scenario::PushObstacle).drift);
    assert!(PushConfig::published(Scenario::PushBasic).drift);
}

#[test]
fn drift_slows_the_finger_and_centred_noise_does_not() {
    let a = [0.05f32, 0.05, 0.0];
    let norm = (2.0f32 * 0.05 * 0.05).sqrt();
    for (drift, u) in [(true, 0.1f32), (false, 0.5)] {
        let mut env = PushEnv::new(PushConfig {
            obstacle: false,
            action_noise: u,
            drift,
            clip_before_perturb: false,
            random_finger_start: false,
        })
        .unwrap();
        let (mut sum, mut n) = (0.0f64, 0usize);
        for seed in 0..40u64 {
            env.reset_to(
                seed,
                [-1.0, -1.0, FINGER_Z_NOMINAL],
                [1.2, -1.2],
                [0.0, 0.0],
            )
            .unwrap();
            for _ in 0..20 {
                let before = env.finger();
                env.step(&a);
                let after = env.finger();
                sum += (after[0] - before[0]) as f64 - a[0] as f64;
                n += 1;
            }
        }
        let mean = sum / n as f64;
        if drift {
            // Expected -u * ||a||.
            let expect = -(u * norm) as f64;
            assert!(
                (mean - expect).abs() < 0.1 * expect.abs(),
                "drift mean {mean}, expected {expect}"
            );
        } else {
            assert!(mean.abs() < 0.1 * (u * norm) as f64, "centred mean {mean}");
        }
    }
}
