//! Training data for the inverse dynamics model (reference section 7): random-action rollouts from random states of a pushing environment, written as safetensors (obs, next_obs, action).
//!
//! Each episode resets the environment to a random state and takes `steps`
//! actions: uniform in [-0.1, 0.1]^3, except that with probability
//! `toward_box` the action moves the finger straight toward the box. Two
//! variants ([`IdmVariant`]):
//!
//! - `published`, as the authors' data script (l2e `010.py`) collects it:
//!   the environment's own random start (finger x, y uniform in [-1, 1] at
//!   the nominal height 0.14; box uniform in [-1.3, 1.3]^2, separated from
//!   it); the toward-box action unscaled, box position minus finger minus
//!   (0, 0, 0.51) (it aims the finger at its nominal height beside the box
//!   centre, and is as long as that distance); the recorded action the one
//!   `env.step` leaves behind, perturbed in place and not clipped
//!   ([`PushEnv::perturbed_action`]): the executed, noisy, unclipped action;
//! - `described`, as the reference describes the baseline and this system
//!   collected it before: finger x, y uniform in (-1.5, 1.5) and relative z
//!   uniform in [0.1, 0.6), so that the plans' raised finger is covered; the
//!   toward-box action aimed at the box centre, scaled so its largest
//!   component is 0.1; the recorded action the commanded one (the
//!   environment's noise then acts on it as it does for every controller),
//!   so that the model learns to correct the drift.
//!
//! With the bar (obstacle pushing) both keep the finger clear of it. Episode
//! `e` draws from `env_seed(seed, e)`.
//!
//! The file is `l2e-idm-data-v1` (`l2e_core::formats::idm`, read by `l2e-train
//! idm`), with the collection's `episodes`, `steps`, `seed`, `toward_box`
//! and `variant` in its metadata.

use l2e_core::formats::idm::IdmData;
use l2e_core::geometry::{
    ACTION_LIMIT, BOX_SAMPLE_RANGE, FINGER_SAMPLE_RANGE, FINGER_Z_NOMINAL, FINGER_Z_ORIGIN,
    finger_box_separated, finger_touches_bar, obstacle_start_feasible,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::seed::env_seed;
use crate::env::{Env, PushEnv};
use crate::error::{Error, Result};

/// Range of the finger's random start x and y (`described`).
const FINGER_XY: f32 = 1.5;
/// Range of the finger's random relative height (`described`).
const FINGER_Z: (f32, f32) = (0.1, 0.6);
/// What the published toward-box action subtracts from the box's height
/// above the finger (its `finger_box_relative_z`): it aims at the finger's
/// nominal height, 0.65 - 0.51 = 0.14.
const PUBLISHED_BOX_DROP: f32 = 0.51;

/// Which inverse-model baseline the data (and its training) is for.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum IdmVariant {
    /// As the published data script collects it and its training script
    /// trains it (the default; see the module documentation).
    #[default]
    Published,
    /// As the reference describes it, this system's earlier baseline.
    Described,
}

impl IdmVariant {
    /// The name a manifest and the data file's metadata use.
    pub fn name(self) -> &'static str {
        match self {
            IdmVariant::Published => "published",
            IdmVariant::Described => "described",
        }
    }

    /// Hidden widths of the model this variant trains (`l2e-train idm
    /// --hidden`): the published script's [400, 200, 100, 50, 25], or
    /// `l2e-train`'s default [256, 256].
    pub fn hidden(self) -> &'static [usize] {
        match self {
            IdmVariant::Published => &[400, 200, 100, 50, 25],
            IdmVariant::Described => &[256, 256],
        }
    }

    /// Rows per minibatch (`l2e-train idm --batch-size`): the published 20, or 256.
    pub fn batch_size(self) -> usize {
        match self {
            IdmVariant::Published => 20,
            IdmVariant::Described => 256,
        }
    }
}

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
    /// Starts, toward-box actions and recorded actions as published or as described.
    pub variant: IdmVariant,
}

impl IdmCollectConfig {
    /// The published collection: 250-step episodes, 10 % toward the box,
    /// the published script's starts, actions and targets.
    pub fn published(episodes: usize, seed: u64) -> Self {
        IdmCollectConfig {
            episodes,
            steps: 250,
            toward_box: 0.1,
            seed,
            variant: IdmVariant::Published,
        }
    }

    /// The collection the reference describes (this system's earlier one):
    /// 250-step episodes, 10 % toward the box, commanded actions.
    pub fn described(episodes: usize, seed: u64) -> Self {
        IdmCollectConfig {
            variant: IdmVariant::Described,
            ..IdmCollectConfig::published(episodes, seed)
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
            ("variant", c.variant.name().to_string()),
        ];
        Ok(self.data.to_safetensors(self.scenario, &extra)?)
    }
}

/// A random start of `variant`: finger (x, y, relative z) and box (x, y).
fn random_state(rng: &mut ChaCha8Rng, obstacle: bool, variant: IdmVariant) -> ([f32; 3], [f32; 2]) {
    loop {
        let finger = match variant {
            IdmVariant::Published => [
                rng.random_range(-FINGER_SAMPLE_RANGE..FINGER_SAMPLE_RANGE),
                rng.random_range(-FINGER_SAMPLE_RANGE..FINGER_SAMPLE_RANGE),
                FINGER_Z_NOMINAL,
            ],
            IdmVariant::Described => [
                rng.random_range(-FINGER_XY..FINGER_XY),
                rng.random_range(-FINGER_XY..FINGER_XY),
                rng.random_range(FINGER_Z.0..FINGER_Z.1),
            ],
        };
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

/// The published toward-box action: box minus finger minus (0, 0, 0.51), unscaled.
fn toward_box_published(finger: [f32; 3], box_pos: [f32; 3]) -> [f32; 3] {
    [
        box_pos[0] - finger[0],
        box_pos[1] - finger[1],
        box_pos[2] - finger[2] - PUBLISHED_BOX_DROP,
    ]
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
    let variant = config.variant;
    for e in 0..config.episodes {
        let seed = env_seed(config.seed, e);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (finger, box_xy) = random_state(&mut rng, obstacle, variant);
        env.reset_to(seed ^ 0x1d4, finger, box_xy, box_xy)?;
        env.observation(&mut cur);
        for _ in 0..config.steps {
            let act = if rng.random_bool(config.toward_box) {
                let (box_pos, _) = env.box_pose();
                match variant {
                    IdmVariant::Published => toward_box_published(env.finger(), box_pos),
                    IdmVariant::Described => toward_box(env.finger(), box_pos),
                }
            } else {
                [0; 3].map(|_: i32| rng.random_range(-ACTION_LIMIT..=ACTION_LIMIT))
            };
            obs.extend_from_slice(&cur);
            env.step(&act);
            let recorded = match variant {
                IdmVariant::Published => env.perturbed_action(),
                IdmVariant::Described => act,
            };
            actions.extend_from_slice(&recorded);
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

    /// A short collection of `variant` on basic pushing with the published noise.
    fn collect(variant: IdmVariant) -> IdmTransitions {
        let mut env = PushEnv::published(l2e_core::Scenario::PushBasic).unwrap();
        let config = IdmCollectConfig {
            steps: 40,
            toward_box: 0.3,
            ..IdmCollectConfig {
                variant,
                ..IdmCollectConfig::published(30, 5)
            }
        };
        collect_idm(&mut env, &config).unwrap()
    }

    #[test]
    fn published_targets_are_the_perturbed_unclipped_actions() {
        let (published, described) = (
            collect(IdmVariant::Published),
            collect(IdmVariant::Described),
        );
        let longest = |t: &IdmTransitions| t.data.action.iter().fold(0.0f32, |m, a| m.max(a.abs()));
        // the unscaled toward-box actions reach far past the bound; the
        // described ones (and the uniform ones) stay within it
        assert!(longest(&published) > 0.5, "{}", longest(&published));
        assert!(longest(&described) <= ACTION_LIMIT + 1e-6);
        // with drift every perturbed component lies below the commanded one:
        // uniform draws in [-0.1, 0.1] recorded perturbed leave the bound's
        // lower side, never its upper one
        let uniform_low = published
            .data
            .action
            .iter()
            .filter(|&&a| a < -ACTION_LIMIT)
            .count();
        assert!(uniform_low > 0, "no drift past -0.1 recorded");
        // the finger starts at its nominal height in the published data only
        let z0 = |t: &IdmTransitions| -> Vec<f32> {
            (0..t.config.episodes)
                .map(|e| t.data.obs[e * t.config.steps * 10 + 2])
                .collect()
        };
        assert!(z0(&published).iter().all(|&z| z == FINGER_Z_NOMINAL));
        assert!(
            z0(&described)
                .iter()
                .any(|&z| (z - FINGER_Z_NOMINAL).abs() > 0.05)
        );
    }

    #[test]
    fn published_targets_replay_the_step_they_came_from() {
        // the recorded action, executed clipped, moves the finger as the step did
        let t = collect(IdmVariant::Published);
        let d = &t.data;
        let mut moved = 0;
        for r in 0..d.len() {
            let (s, n, a) = (
                &d.obs[r * 10..r * 10 + 3],
                &d.next_obs[r * 10..r * 10 + 3],
                &d.action[r * 3..r * 3 + 3],
            );
            // x and y: within the table a step moves by the clipped action
            for i in 0..2 {
                let executed = a[i].clamp(-ACTION_LIMIT, ACTION_LIMIT);
                if (s[i] + executed).abs() < 1.6 {
                    assert!((n[i] - s[i] - executed).abs() < 1e-4, "row {r} axis {i}");
                    moved += 1;
                }
            }
        }
        assert!(moved > d.len(), "{moved}");
    }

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
