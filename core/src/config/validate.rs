//! Validation of a resolved [`RunConfig`]: every range and cross-field check, each error naming the full key.

use super::RunConfig;
use super::sections::{
    Backend, CapacityCounts, Device, EntCoef, Fsync, HerReward, MAX_AGENTS, MAX_LEARNER_THREADS,
    Strategy, TargetEntropy,
};
use crate::encoder::encoding_dim;
use crate::error::{Error, Result};
use crate::reward::RewardFn;

fn finite(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(field, "not a finite number"))
    }
}

fn at_least(field: &str, v: u64, min: u64) -> Result<()> {
    if v < min {
        Err(Error::invalid(field, format!("must be >= {min}")))
    } else {
        Ok(())
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, "must be > 0"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<()> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, "must be >= 0"))
    }
}

/// Largest integer a TOML file (i64) can hold; every count stays below it so the config can be written.
const TOML_MAX: u64 = i64::MAX as u64;

fn fits_toml(field: &str, v: u64) -> Result<()> {
    if v > TOML_MAX {
        Err(Error::invalid(field, format!("must be <= {TOML_MAX}")))
    } else {
        Ok(())
    }
}

/// Every cross-field and range check, each naming the full key: one step per
/// section, in the order the file lists them.
pub(crate) fn validate(c: &RunConfig) -> Result<()> {
    validate_run(c)?;
    validate_env(c)?;
    validate_plan(c)?;
    // [reward]
    RewardFn::new(c.run.scenario, c.reward)?;
    validate_replay(c)?;
    validate_sac(c)?;
    validate_cluster(c)
}

/// `[run]`: seed, name, budgets and the agent group.
fn validate_run(c: &RunConfig) -> Result<()> {
    fits_toml("run.seed", c.run.seed)?;
    let name_ok = !c.run.name.is_empty()
        && !c.run.name.starts_with('.')
        && c.run
            .name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-'));
    if !name_ok {
        return Err(Error::invalid(
            "run.name",
            "must be non-empty, not start with '.', and use only letters, digits, '.', '_' and '-'",
        ));
    }
    if let Some(max) = c.run.max_env_steps {
        at_least("run.max_env_steps", max, 1)?;
    }
    at_least("run.eval_interval", c.run.eval_interval, 1)?;
    at_least("run.eval_episodes", c.run.eval_episodes as u64, 1)?;
    at_least("run.agents", c.run.agents as u64, 1)?;
    if c.run.agents > MAX_AGENTS {
        return Err(Error::invalid(
            "run.agents",
            format!("must be <= {MAX_AGENTS} (one learner holds every agent's networks)"),
        ));
    }
    if c.run.seed.saturating_add(c.run.agents as u64 - 1) > TOML_MAX {
        return Err(Error::invalid(
            "run.agents",
            format!("the last agent's seed, run.seed + run.agents - 1, must be <= {TOML_MAX}"),
        ));
    }
    Ok(())
}

/// `[env]`: noise, episode length, maze obstacles.
fn validate_env(c: &RunConfig) -> Result<()> {
    non_negative("env.action_noise", c.env.action_noise as f64)?;
    at_least("env.episode_len", c.env.episode_len as u64, 1)?;
    if c.env.maze_obstacles > 64 {
        return Err(Error::invalid("env.maze_obstacles", "must be <= 64"));
    }
    Ok(())
}

/// `[plan]`: length, keyframes and an encoding that fits them.
fn validate_plan(c: &RunConfig) -> Result<()> {
    let scenario = c.run.scenario;
    at_least("plan.length", c.plan.length as u64, 2)?;
    if !scenario.is_push() && c.plan.keyframes != 0 {
        return Err(Error::invalid(
            "plan.keyframes",
            "must be 0 for the maze (its RRT* planner has no keyframes)",
        ));
    }
    if c.plan.keyframes > 16 {
        return Err(Error::invalid("plan.keyframes", "must be <= 16"));
    }
    encoding_dim(
        c.plan.encoding,
        scenario,
        c.plan.length,
        c.plan.keyframes,
        c.env.random_finger_start,
    )?;
    Ok(())
}

/// `[replay]`: the strategy's parameters, sizes and the capacity an episode with its copies needs.
fn validate_replay(c: &RunConfig) -> Result<()> {
    let r = &c.replay;
    match r.strategy {
        Strategy::None => {}
        Strategy::Uniform { n } => at_least("replay.n", n as u64, 1)?,
        Strategy::Biased { n, m } => {
            at_least("replay.n", n as u64, 1)?;
            at_least("replay.m", m as u64, 1)?;
            if n > m {
                return Err(Error::invalid(
                    "replay.n",
                    format!("must be <= replay.m ({m}): the n best of m drawn plans are kept"),
                ));
            }
        }
        Strategy::Her { k, .. } => at_least("replay.k", k as u64, 1)?,
    }
    if c.plan.subgoals && !matches!(r.strategy, Strategy::Her { .. }) {
        return Err(Error::invalid(
            "plan.subgoals",
            format!(
                "subgoals are given to a goal-conditioned agent: set replay.strategy to \
                 her-future, her-episode or her-final (it is {:?})",
                r.strategy.config_name()
            ),
        ));
    }
    at_least("replay.batch_size", r.batch_size as u64, 1)?;
    at_least("replay.pool_capacity", r.pool_capacity as u64, 1)?;
    if r.min_size < r.batch_size {
        return Err(Error::invalid(
            "replay.min_size",
            format!("must be >= replay.batch_size ({})", r.batch_size),
        ));
    }
    if r.capacity < r.min_size {
        return Err(Error::invalid(
            "replay.capacity",
            format!("must be >= replay.min_size ({})", r.min_size),
        ));
    }
    if r.her_reward == HerReward::RealGoal && !matches!(r.strategy, Strategy::Her { .. }) {
        return Err(Error::invalid(
            "replay.her_reward",
            "real-goal applies to HER strategies only",
        ));
    }
    let per_episode = match r.capacity_counts {
        CapacityCounts::All => c
            .env
            .episode_len
            .saturating_mul(1 + r.strategy.copies_per_transition()),
        CapacityCounts::Real => c.env.episode_len,
    };
    if r.capacity < per_episode {
        return Err(Error::invalid(
            "replay.capacity",
            format!(
                "must hold at least one episode with its relabelled copies ({per_episode} transitions)"
            ),
        ));
    }
    positive("replay.samples_per_insert", r.samples_per_insert)?;
    positive("replay.rate_tolerance", r.rate_tolerance)?;
    if r.fsync == Fsync::Interval {
        at_least("replay.fsync_interval_ms", r.fsync_interval_ms, 1)?;
    }
    for (field, v) in [
        ("replay.capacity", r.capacity as u64),
        ("replay.fsync_interval_ms", r.fsync_interval_ms),
        ("replay.snapshot_interval_s", r.snapshot_interval_s),
    ] {
        fits_toml(field, v)?;
    }
    Ok(())
}

/// `[sac]`: optimiser, discount, entropy, networks and exploration.
fn validate_sac(c: &RunConfig) -> Result<()> {
    let s = &c.sac;
    positive("sac.learning_rate", s.learning_rate)?;
    at_least("sac.batch_size", s.batch_size as u64, 1)?;
    finite("sac.gamma", s.gamma)?;
    if !(0.0..1.0).contains(&s.gamma) {
        return Err(Error::invalid("sac.gamma", "must be in [0, 1)"));
    }
    finite("sac.tau", s.tau)?;
    if !(s.tau > 0.0 && s.tau <= 1.0) {
        return Err(Error::invalid("sac.tau", "must be in (0, 1]"));
    }
    fits_toml("sac.learning_starts", s.learning_starts)?;
    positive(
        "sac.gradient_steps_per_env_step",
        s.gradient_steps_per_env_step,
    )?;
    if let TargetEntropy::Value(v) = s.target_entropy {
        finite("sac.target_entropy", v)?;
    }
    match s.ent_coef {
        EntCoef::Auto { init } => positive("sac.ent_coef_init", init)?,
        EntCoef::Fixed(v) => non_negative("sac.ent_coef", v)?,
    }
    if s.net_arch.is_empty() {
        return Err(Error::invalid("sac.net_arch", "must not be empty"));
    }
    if let Some(i) = s.net_arch.iter().position(|&w| w == 0) {
        return Err(Error::invalid(format!("sac.net_arch[{i}]"), "must be >= 1"));
    }
    finite("sac.log_std_init", s.log_std_init)?;
    if s.sde_sample_freq != -1 && s.sde_sample_freq < 1 {
        return Err(Error::invalid(
            "sac.sde_sample_freq",
            "must be -1 (once per episode) or >= 1",
        ));
    }
    non_negative("sac.action_noise_sigma", s.action_noise_sigma)?;
    fits_toml("sac.publish_every", s.publish_every.get())?;
    fits_toml("sac.weight_refresh_steps", s.weight_refresh_steps)?;
    fits_toml("sac.checkpoint_every", s.checkpoint_every)?;
    if s.threads > MAX_LEARNER_THREADS {
        return Err(Error::invalid(
            "sac.threads",
            format!("must be <= {MAX_LEARNER_THREADS} (0: one per available core)"),
        ));
    }
    if s.backend == Backend::Native && s.device == Device::Cuda {
        return Err(Error::invalid(
            "sac.backend",
            "native computes on the cpu; device cuda needs backend tch or auto",
        ));
    }
    Ok(())
}

/// `[cluster]`: process counts and the host.
fn validate_cluster(c: &RunConfig) -> Result<()> {
    let k = &c.cluster;
    at_least("cluster.replay_shards", k.replay_shards as u64, 1)?;
    at_least("cluster.actors", k.actors as u64, 1)?;
    at_least("cluster.envs_per_actor", k.envs_per_actor as u64, 1)?;
    at_least("cluster.planner_workers", k.planner_workers as u64, 1)?;
    if k.host.is_empty() || k.host.chars().any(char::is_whitespace) {
        return Err(Error::invalid(
            "cluster.host",
            "must be a non-empty host name or address without spaces",
        ));
    }
    Ok(())
}
