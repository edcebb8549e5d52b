//! Training data for the inverse dynamics model (reference section 7): random-action rollouts from random states of a pushing environment, written as safetensors (obs, next_obs, action).
//!
//! Each episode resets the environment to a random state (finger x, y
//! uniform in (-1.5, 1.5), relative z uniform in [0.1, 0.6) so that the plans'
//! raised finger is covered; box uniform in [-1.3, 1.3]^2, separated from the
//! finger and, with the bar, clear of it) and takes `steps` actions: uniform
//! in [-0.1, 0.1]^3, except that with probability `toward_box` the action moves
//! the finger straight toward the box centre (scaled so its largest component
//! is 0.1). The recorded action is the commanded one; the environment's action
//! noise acts as it does for every controller. Episode `e` draws from
//! `env_seed(seed, e)`.
//!
//! The file is `l2e-idm-data-v1` (`l2e_core::formats::idm`, read by `l2e-train
//! idm`), with the collection's `episodes`, `steps`, `seed` and `toward_box`
//! in its metadata.

use l2e_core::formats::idm::IdmData;
use l2e_core::geometry::{
    ACTION_LIMIT, BOX_SAMPLE_RANGE, FINGER_Z_ORIGIN, finger_box_separated, finger_touches_bar,
    obstacle_start_feasible,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::seed::env_seed;
use crate::env::{Env, PushEnv};
use crate::error::{Error, Result};

/// Range of the finger's random start x and y.
const FINGER_XY: f32 = 1.5;
/// Range of the finger's random relative height.
const FINGER_Z: (f32, f32) = (0.1, 0.6);

/// How IDM data is collected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdmCollectConfig {
    /// Episodes (each from a fresh random state).
    pub episodes: usize,
    /// Steps per episode (250 published).
    pub steps: usize,
    /// Probability of an action straight toward the box (0.1 published).
    pub toward_box: f64,
    /// Seed of every draw.
    pub seed: u64,
}

impl IdmCollectConfig {
    /// The published collection (250-step episodes, 10 % toward the box).
    pub fn published(episodes: usize, seed: u64) -> Self {
        IdmCollectConfig {
            episodes,
            steps: 250,
            toward_box: 0.1,
            seed,
        }
    }
}

/// Recorded transitions, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct IdmTransitions {
    /// The scenario they come from.
    pub scenario: l2e_core::Scenario,
    /// The transitions, as the data file holds them.
    pub data: IdmData,
    /// The configuration that produced them.
    pub config: IdmCollectConfig,
}

impl IdmTransitions {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The data file's bytes, with the collection's settings in its metadata.
    pub fn to_safetensors(&self) -> Result<Vec<u8>> {
        let c = &self.config;
        let extra = [
            ("episodes", c.episodes.to_string()),
            ("steps", c.steps.to_string()),
            ("seed", c.seed.to_string()),
            ("toward_box", c.toward_box.to_string()),
        ];
        Ok(self.data.to_safetensors(self.scenario, &extra)?)
    }
}

/// A random start: finger (x, y, relative z) and box (x, y).
fn random_state(rng: &mut ChaCha8Rng, obstacle: bool) -> ([f32; 3], [f32; 2]) {
    loop {
        let finger = [
            rng.random_range(-FINGER_XY..FINGER_XY),
            rng.random_range(-FINGER_XY..FINGER_XY),
            rng.random_range(FINGER_Z.0..FINGER_Z.1),
        ];
        let r = BOX_SAMPLE_RANGE;
        let box_xy = [rng.random_range(-r..r), rng.random_range(-r..r)];
        if !finger_box_separated([finger[0], finger[1]], box_xy) {
            continue;
        }
        if obstacle
            && (finger_touches_bar(finger) || !obstacle_start_feasible(finger, box_xy, box_xy))
        {
            continue;
        }
        return (finger, box_xy);
    }
}

/// The action moving the finger straight toward the box centre, largest component 0.1.
fn toward_box(finger: [f32; 3], box_pos: [f32; 3]) -> [f32; 3] {
    let box_rel_z = box_pos[2] - FINGER_Z_ORIGIN;
    let d = [
        box_pos[0] - finger[0],
        box_pos[1] - finger[1],
        box_rel_z - finger[2],
    ];
    let m = d.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if m < 1e-9 {
        return [0.0; 3];
    }
    d.map(|v| v / m * ACTION_LIMIT)
}

/// Runs the collection on `env` (its scenario and noise as configured).
pub fn collect_idm(env: &mut PushEnv, config: &IdmCollectConfig) -> Result<IdmTransitions> {
    if config.episodes == 0 || config.steps == 0 {
        return Err(Error::invalid(
            "episodes",
            "episodes and steps must be >= 1",
        ));
    }
    if !(0.0..=1.0).contains(&config.toward_box) {
        return Err(Error::invalid("toward_box", "must be in [0, 1]"));
    }
    let scenario = env.scenario();
    let (o, a) = (env.obs_dim(), env.action_dim());
    let n = config.episodes * config.steps;
    let mut obs = Vec::with_capacity(n * o);
    let mut next_obs = Vec::with_capacity(n * o);
    let mut actions = Vec::with_capacity(n * a);
    let mut cur = vec![0.0f32; o];
    let obstacle = env.config().obstacle;
    for e in 0..config.episodes {
        let seed = env_seed(config.seed, e);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (finger, box_xy) = random_state(&mut rng, obstacle);
        env.reset_to(seed ^ 0x1d4, finger, box_xy, box_xy)?;
        env.observation(&mut cur);
        for _ in 0..config.steps {
            let act = if rng.random_bool(config.toward_box) {
                let (box_pos, _) = env.box_pose();
                toward_box(env.finger(), box_pos)
            } else {
                [0; 3].map(|_: i32| rng.random_range(-ACTION_LIMIT..=ACTION_LIMIT))
            };
            obs.extend_from_slice(&cur);
            actions.extend_from_slice(&act);
            env.step(&act);
            env.observation(&mut cur);
            next_obs.extend_from_slice(&cur);
        }
    }
    Ok(IdmTransitions {
        scenario,
        data: IdmData {
            obs_dim: o,
            action_dim: a,
            obs,
            next_obs,
            action: actions,
        },
        config: *config,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::geometry::BOX_REST_Z;

    #[test]
    fn toward_box_points_at_the_box_with_a_full_step() {
        let a = toward_box([0.0, 0.0, 0.15], [0.5, -0.25, BOX_REST_Z]);
        assert!(
            (a[0] - 0.1).abs() < 1e-6 && (a[1] + 0.05).abs() < 1e-6,
            "{a:?}"
        );
        assert!(a[2].abs() < 1e-6, "{a:?}");
    }
}
