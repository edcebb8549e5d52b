//! Single-threaded random-action rollouts that measure environment steps per second (criterion bench and `l2e bench`).
//!
//! Actions are uniform in [-0.1, 0.1] per component, drawn from a ChaCha8
//! stream seeded with `seed`; the environment is reset every 250 steps (the
//! published episode length), and resets are part of the measured time.

use l2e_actor::env::scripted::pusher_action;
use l2e_actor::{Env, MazeEnv, PushEnv};
use l2e_core::Scenario;
use l2e_core::geometry::ACTION_LIMIT;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Runs `steps` random-action steps on `env` (resetting every episode) and
/// returns steps per second of wall-clock time.
pub fn rollout_steps_per_s<E: Env>(env: &mut E, steps: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dim = env.action_dim();
    let episode = env.scenario().episode_len();
    let mut action = vec![0.0f32; dim];
    let mut obs = vec![0.0f32; env.obs_dim()];
    let mut episode_seed = seed;
    let t0 = Instant::now();
    for t in 0..steps {
        if t % episode == 0 {
            env.reset(episode_seed);
            episode_seed = episode_seed.wrapping_add(1);
        }
        for a in action.iter_mut() {
            *a = rng.random_range(-ACTION_LIMIT..ACTION_LIMIT);
        }
        env.step(&action);
        env.observation(&mut obs);
        std::hint::black_box(&obs);
    }
    steps as f64 / t0.elapsed().as_secs_f64().max(1e-12)
}

/// Steps per second of [`pusher_action`] with uniform jitter in [-0.03,
/// 0.03] on `env` (resetting every episode): much more contact than random actions.
pub fn pusher_rollout_steps_per_s(env: &mut PushEnv, steps: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let episode = env.scenario().episode_len();
    let mut obs = [0.0f32; 10];
    let mut episode_seed = seed;
    let t0 = Instant::now();
    for t in 0..steps {
        if t % episode == 0 {
            env.reset(episode_seed);
            episode_seed = episode_seed.wrapping_add(1);
        }
        let jitter = [(); 3].map(|_| rng.random_range(-0.03f32..0.03));
        let a = pusher_action(env, jitter);
        env.step(&a);
        env.observation(&mut obs);
        std::hint::black_box(&obs);
    }
    steps as f64 / t0.elapsed().as_secs_f64().max(1e-12)
}

/// The published pushing environment of `scenario` ([`Scenario::PushObstacle`], or basic pushing for any other).
fn published_push(scenario: Scenario) -> PushEnv {
    let sc = if scenario == Scenario::PushObstacle {
        Scenario::PushObstacle
    } else {
        Scenario::PushBasic
    };
    PushEnv::published(sc).expect("published pushing config is valid")
}

/// Steps per second of the published pushing environment of `scenario`
/// (basic pushing for anything but [`Scenario::PushObstacle`]) under uniform
/// random actions, on the calling thread.
pub fn push_steps_per_s(scenario: Scenario, steps: usize, seed: u64) -> f64 {
    rollout_steps_per_s(&mut published_push(scenario), steps, seed)
}

/// Steps per second of the published pushing environment under the scripted
/// pusher ([`pusher_action`]): the contact-heavy case, on the calling thread.
pub fn pusher_steps_per_s(scenario: Scenario, steps: usize, seed: u64) -> f64 {
    pusher_rollout_steps_per_s(&mut published_push(scenario), steps, seed)
}

/// Steps per second of the published maze under uniform random actions, on the calling thread.
pub fn maze_steps_per_s(steps: usize, seed: u64) -> f64 {
    rollout_steps_per_s(&mut MazeEnv::published(), steps, seed)
}

/// Steps per second of any scenario's published environment under uniform random actions.
pub fn steps_per_s(scenario: Scenario, steps: usize, seed: u64) -> f64 {
    if scenario.is_push() {
        push_steps_per_s(scenario, steps, seed)
    } else {
        maze_steps_per_s(steps, seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_positive() {
        for sc in Scenario::ALL {
            let r = steps_per_s(sc, 300, 1);
            assert!(r.is_finite() && r > 0.0, "{sc}: {r}");
        }
        assert!(pusher_steps_per_s(Scenario::PushBasic, 30, 1) > 0.0);
    }
}
