//! The file form of a run configuration: every key optional, unknown keys rejected at every level.
//!
//! Floats are f64 here whatever their resolved type, so that a resolved f32
//! (written through its shortest decimal form) reads back as the same f32.

use super::sections::{
    Backend, CapacityCounts, Device, Fsync, HerReward, OwnPlanJoins, TimeLimitDone,
};
use crate::encoder::Encoding;
use crate::reward::Shaping;
use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// The whole file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub version: Option<i64>,
    pub run: RawRun,
    pub env: RawEnv,
    pub plan: RawPlan,
    pub reward: RawReward,
    pub replay: RawReplay,
    pub sac: RawSac,
    pub cluster: RawCluster,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawRun {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// A string, so that an unknown name gets the scenario's own message.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_env_steps: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_interval: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_episodes: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agents: Option<usize>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawEnv {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_noise: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clip_before_perturb: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_finger_start: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episode_len: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub maze_obstacles: Option<usize>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawPlan {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keyframes: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoding: Option<Encoding>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subgoals: Option<bool>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawReward {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shaping: Option<Shaping>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cutoff: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
}

/// The `strategy` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum StrategyName {
    None,
    Uniform,
    Bias,
    HerFuture,
    HerEpisode,
    HerFinal,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawReplay {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strategy: Option<StrategyName>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capacity: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capacity_counts: Option<CapacityCounts>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub her_reward: Option<HerReward>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_limit_done: Option<TimeLimitDone>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_size: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pool_capacity: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub own_plan_joins_pool: Option<OwnPlanJoins>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples_per_insert: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_tolerance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_limiter: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fsync: Option<Fsync>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fsync_interval_ms: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub snapshot_interval_s: Option<u64>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawSac {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_starts: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gradient_steps_per_env_step: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_entropy: Option<AutoOr>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ent_coef: Option<AutoOr>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ent_coef_init: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub net_arch: Option<Vec<usize>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub use_sde: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_std_init: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sde_sample_freq: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_noise_sigma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warmup_action_noise: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<Device>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<Backend>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub publish_every: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weight_refresh_steps: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<u64>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct RawCluster {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replay_shards: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actors: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub envs_per_actor: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planner_workers: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub evaluator: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

/// A value that is either the string `"auto"` or a number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum AutoOr {
    Auto,
    Value(f64),
}

impl Serialize for AutoOr {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            AutoOr::Auto => s.serialize_str("auto"),
            AutoOr::Value(v) => s.serialize_f64(v),
        }
    }
}

impl<'de> Deserialize<'de> for AutoOr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = AutoOr;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("\"auto\" or a number")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<AutoOr, E> {
                if v == "auto" {
                    Ok(AutoOr::Auto)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<AutoOr, E> {
                Ok(AutoOr::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<AutoOr, E> {
                Ok(AutoOr::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<AutoOr, E> {
                Ok(AutoOr::Value(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}
