//! Resolution of the file form into a [`RunConfig`] (scenario defaults filled in) and its inverse.

use super::RunConfig;
use super::raw::{
    AutoOr, RawCluster, RawConfig, RawEnv, RawPlan, RawReplay, RawReward, RawRun, RawSac,
    StrategyName,
};
use super::sections::{
    Backend, CapacityCounts, ClusterConfig, Device, EntCoef, EnvConfig, Fsync, HerGoals, HerReward,
    OwnPlanJoins, PlanConfig, ReplayConfig, RunSettings, SacConfig, Strategy, TargetEntropy,
    TimeLimitDone,
};
use crate::encoder::Encoding;
use crate::error::{Error, Result};
use crate::reward::RewardParams;
use crate::scenario::Scenario;

/// The only config version this build reads and writes.
pub const CONFIG_VERSION: i64 = 1;

/// f64 from the file into an f32 field, rejecting what f32 cannot hold.
fn to_f32(field: &str, v: f64) -> Result<f32> {
    let x = v as f32;
    if !v.is_finite() || !x.is_finite() {
        return Err(Error::invalid(field, "not a finite number"));
    }
    Ok(x)
}

/// An f32 as the f64 its shortest decimal form denotes (0.1f32 -> 0.1), so the
/// written file shows what was meant and reads back as the same f32.
fn pretty_f64(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

fn strategy(raw: &RawReplay) -> Result<Strategy> {
    let name = raw.strategy.unwrap_or(StrategyName::Bias);
    let allowed: &[&str] = match name {
        StrategyName::None => &[],
        StrategyName::Uniform => &["n"],
        StrategyName::Bias => &["n", "m"],
        StrategyName::HerFuture | StrategyName::HerEpisode | StrategyName::HerFinal => &["k"],
    };
    let mut s = match name {
        StrategyName::None => Strategy::None,
        StrategyName::Uniform => Strategy::Uniform {
            n: raw.n.unwrap_or(1000),
        },
        StrategyName::Bias => Strategy::Biased {
            n: raw.n.unwrap_or(100),
            m: raw.m.unwrap_or(1000),
        },
        StrategyName::HerFuture => Strategy::Her {
            goals: HerGoals::Future,
            k: 5,
        },
        StrategyName::HerEpisode => Strategy::Her {
            goals: HerGoals::Episode,
            k: 5,
        },
        StrategyName::HerFinal => Strategy::Her {
            goals: HerGoals::Final,
            k: 5,
        },
    };
    if let Strategy::Her { k, .. } = &mut s {
        *k = raw.k.unwrap_or(*k);
    }
    for (key, given) in [
        ("n", raw.n.is_some()),
        ("m", raw.m.is_some()),
        ("k", raw.k.is_some()),
    ] {
        if given && !allowed.contains(&key) {
            return Err(Error::invalid(
                format!("replay.{key}"),
                format!("is not used by strategy {:?}", s.config_name()),
            ));
        }
    }
    Ok(s)
}

/// Fills every missing key with the published value for the chosen scenario, then validates.
pub(crate) fn resolve(raw: RawConfig) -> Result<RunConfig> {
    if let Some(v) = raw.version
        && v != CONFIG_VERSION
    {
        return Err(Error::invalid(
            "version",
            format!("unsupported config version {v} (this build reads version {CONFIG_VERSION})"),
        ));
    }
    let RawConfig {
        run,
        env,
        plan,
        reward,
        replay,
        sac,
        cluster,
        ..
    } = raw;
    let scenario = resolve_scenario(&run)?;
    let sac = resolve_sac(sac, scenario)?;
    let cfg = RunConfig {
        run: resolve_run(run, scenario),
        env: resolve_env(env, scenario)?,
        plan: resolve_plan(plan, scenario),
        reward: resolve_reward(reward, scenario, &sac)?,
        replay: resolve_replay(replay, &sac)?,
        sac,
        cluster: resolve_cluster(cluster),
    };
    super::validate::validate(&cfg)?;
    Ok(cfg)
}

/// `run.scenario` (push-basic when unset): every other default follows from it.
fn resolve_scenario(run: &RawRun) -> Result<Scenario> {
    let scenario = match &run.scenario {
        None => Scenario::PushBasic,
        Some(s) => s.parse::<Scenario>().map_err(|_| {
            Error::invalid(
                "run.scenario",
                format!("unknown scenario {s:?} (expected push-basic, push-obstacle or maze)"),
            )
        })?,
    };
    Ok(scenario)
}

/// `[run]` with its defaults.
fn resolve_run(run: RawRun, scenario: Scenario) -> RunSettings {
    RunSettings {
        seed: run.seed.unwrap_or(0),
        scenario,
        name: run.name.unwrap_or_else(|| scenario.name().to_owned()),
        max_env_steps: run.max_env_steps,
        eval_interval: run
            .eval_interval
            .unwrap_or(scenario.default_eval_interval()),
        eval_episodes: run.eval_episodes.unwrap_or(30),
        agents: run.agents.unwrap_or(1),
    }
}

/// `[env]` with the scenario's published noise and episode length.
fn resolve_env(env: RawEnv, scenario: Scenario) -> Result<EnvConfig> {
    Ok(EnvConfig {
        action_noise: match env.action_noise {
            Some(v) => to_f32("env.action_noise", v)?,
            None => scenario.default_action_noise(),
        },
        drift: env.drift.unwrap_or(scenario.default_drift()),
        clip_before_perturb: env.clip_before_perturb.unwrap_or(false),
        random_finger_start: env.random_finger_start.unwrap_or(false),
        episode_len: env.episode_len.unwrap_or(scenario.episode_len()),
        maze_obstacles: env
            .maze_obstacles
            .unwrap_or(crate::geometry::MAZE_OBSTACLES),
    })
}

/// `[plan]` with the scenario's published length, keyframes and encoding.
fn resolve_plan(plan: RawPlan, scenario: Scenario) -> PlanConfig {
    PlanConfig {
        length: plan.length.unwrap_or(scenario.default_plan_len()),
        keyframes: plan.keyframes.unwrap_or(scenario.default_keyframes()),
        encoding: plan.encoding.unwrap_or(Encoding::default_for(scenario)),
        subgoals: plan.subgoals.unwrap_or(false),
    }
}

/// `[sac]` with the published settings (the scenario's discount and networks).
fn resolve_sac(sac: RawSac, scenario: Scenario) -> Result<SacConfig> {
    let ent_coef = match (sac.ent_coef, sac.ent_coef_init) {
        (None | Some(AutoOr::Auto), init) => EntCoef::Auto {
            init: init.unwrap_or(1.0),
        },
        (Some(AutoOr::Value(v)), None) => EntCoef::Fixed(v),
        (Some(AutoOr::Value(_)), Some(_)) => {
            return Err(Error::invalid(
                "sac.ent_coef_init",
                "is only used with ent_coef = \"auto\"",
            ));
        }
    };
    Ok(SacConfig {
        learning_rate: sac.learning_rate.unwrap_or(3e-4),
        batch_size: sac.batch_size.unwrap_or(256),
        gamma: sac.gamma.unwrap_or(scenario.default_gamma()),
        tau: sac.tau.unwrap_or(0.005),
        learning_starts: sac.learning_starts.unwrap_or(5000),
        gradient_steps_per_env_step: sac.gradient_steps_per_env_step.unwrap_or(1.0),
        target_entropy: match sac.target_entropy {
            None | Some(AutoOr::Auto) => TargetEntropy::Auto,
            Some(AutoOr::Value(v)) => TargetEntropy::Value(v),
        },
        ent_coef,
        net_arch: sac.net_arch.unwrap_or_else(|| scenario.default_net_arch()),
        use_sde: sac.use_sde.unwrap_or(true),
        log_std_init: sac.log_std_init.unwrap_or(-3.0),
        sde_sample_freq: sac.sde_sample_freq.unwrap_or(1),
        action_noise_sigma: sac.action_noise_sigma.unwrap_or(0.1),
        warmup_action_noise: sac.warmup_action_noise.unwrap_or(true),
        device: sac.device.unwrap_or(Device::Auto),
        backend: sac.backend.unwrap_or(Backend::Auto),
        threads: sac.threads.unwrap_or(0),
        publish_every: std::num::NonZeroU64::new(sac.publish_every.unwrap_or(100))
            .ok_or_else(|| Error::invalid("sac.publish_every", "must be >= 1"))?,
        weight_refresh_steps: sac.weight_refresh_steps.unwrap_or(1),
        checkpoint_every: sac.checkpoint_every.unwrap_or(100_000),
    })
}

/// `[reward]`: the scenario's published FV-RS parameters, the discount the RL one.
fn resolve_reward(reward: RawReward, scenario: Scenario, sac: &SacConfig) -> Result<RewardParams> {
    let published = RewardParams::published(scenario);
    let f = |field: &str, v: Option<f64>, default: f32| v.map_or(Ok(default), |v| to_f32(field, v));
    Ok(RewardParams {
        shaping: reward.shaping.unwrap_or(published.shaping),
        scale: f("reward.scale", reward.scale, published.scale)?,
        width: f("reward.width", reward.width, published.width)?,
        offset: f("reward.offset", reward.offset, published.offset)?,
        cutoff: f("reward.cutoff", reward.cutoff, published.cutoff)?,
        // Potential-based shaping keeps the optimal policy only with the RL discount.
        gamma: f("reward.gamma", reward.gamma, sac.gamma as f32)?,
    })
}

/// `[replay]`: the strategy and sizes, warm-up and batch following `[sac]`.
fn resolve_replay(replay: RawReplay, sac: &SacConfig) -> Result<ReplayConfig> {
    Ok(ReplayConfig {
        strategy: strategy(&replay)?,
        capacity: replay.capacity.unwrap_or(1_000_000),
        capacity_counts: replay.capacity_counts.unwrap_or(CapacityCounts::All),
        her_reward: replay.her_reward.unwrap_or(HerReward::Relabelled),
        time_limit_done: replay.time_limit_done.unwrap_or(TimeLimitDone::Real),
        min_size: replay
            .min_size
            .unwrap_or(usize::try_from(sac.learning_starts).unwrap_or(usize::MAX)),
        batch_size: replay.batch_size.unwrap_or(sac.batch_size),
        pool_capacity: replay.pool_capacity.unwrap_or(100_000),
        own_plan_joins_pool: replay.own_plan_joins_pool.unwrap_or(OwnPlanJoins::Before),
        samples_per_insert: replay
            .samples_per_insert
            .unwrap_or(sac.gradient_steps_per_env_step),
        rate_tolerance: replay.rate_tolerance.unwrap_or(10_000.0),
        rate_limiter: replay.rate_limiter.unwrap_or(true),
        fsync: replay.fsync.unwrap_or(Fsync::Interval),
        fsync_interval_ms: replay.fsync_interval_ms.unwrap_or(1000),
        snapshot_interval_s: replay.snapshot_interval_s.unwrap_or(600),
    })
}

/// `[cluster]` with its defaults.
fn resolve_cluster(cluster: RawCluster) -> ClusterConfig {
    ClusterConfig {
        replay_shards: cluster.replay_shards.unwrap_or(1),
        actors: cluster.actors.unwrap_or(2),
        envs_per_actor: cluster.envs_per_actor.unwrap_or(8),
        planner_workers: cluster.planner_workers.unwrap_or(2),
        evaluator: cluster.evaluator.unwrap_or(true),
        host: cluster.host.unwrap_or_else(|| "127.0.0.1".to_owned()),
    }
}

/// The file form with every key written out.
pub(crate) fn to_raw(c: &RunConfig) -> RawConfig {
    RawConfig {
        version: Some(CONFIG_VERSION),
        run: raw_run(&c.run),
        env: raw_env(&c.env),
        plan: raw_plan(&c.plan),
        reward: raw_reward(&c.reward),
        replay: raw_replay(&c.replay),
        sac: raw_sac(&c.sac),
        cluster: raw_cluster(&c.cluster),
    }
}

fn raw_run(run: &RunSettings) -> RawRun {
    RawRun {
        seed: Some(run.seed),
        scenario: Some(run.scenario.name().to_owned()),
        name: Some(run.name.clone()),
        max_env_steps: run.max_env_steps,
        eval_interval: Some(run.eval_interval),
        eval_episodes: Some(run.eval_episodes),
        // written only when set, so a one-agent run's file and digest stay as they were
        agents: (run.agents != 1).then_some(run.agents),
    }
}

fn raw_env(env: &EnvConfig) -> RawEnv {
    RawEnv {
        action_noise: Some(pretty_f64(env.action_noise)),
        drift: Some(env.drift),
        clip_before_perturb: Some(env.clip_before_perturb),
        random_finger_start: Some(env.random_finger_start),
        episode_len: Some(env.episode_len),
        maze_obstacles: Some(env.maze_obstacles),
    }
}

fn raw_plan(plan: &PlanConfig) -> RawPlan {
    RawPlan {
        length: Some(plan.length),
        keyframes: Some(plan.keyframes),
        encoding: Some(plan.encoding),
        subgoals: Some(plan.subgoals),
    }
}

fn raw_reward(r: &RewardParams) -> RawReward {
    RawReward {
        shaping: Some(r.shaping),
        scale: Some(pretty_f64(r.scale)),
        width: Some(pretty_f64(r.width)),
        offset: Some(pretty_f64(r.offset)),
        cutoff: Some(pretty_f64(r.cutoff)),
        gamma: Some(pretty_f64(r.gamma)),
    }
}

/// The strategy as the file names it, with its parameters (n, m, k).
fn raw_strategy(strategy: Strategy) -> (StrategyName, Option<usize>, Option<usize>, Option<usize>) {
    match strategy {
        Strategy::None => (StrategyName::None, None, None, None),
        Strategy::Uniform { n } => (StrategyName::Uniform, Some(n), None, None),
        Strategy::Biased { n, m } => (StrategyName::Bias, Some(n), Some(m), None),
        Strategy::Her { goals, k } => {
            let name = match goals {
                HerGoals::Future => StrategyName::HerFuture,
                HerGoals::Episode => StrategyName::HerEpisode,
                HerGoals::Final => StrategyName::HerFinal,
            };
            (name, None, None, Some(k))
        }
    }
}

fn raw_replay(replay: &ReplayConfig) -> RawReplay {
    let (strategy, n, m, k) = raw_strategy(replay.strategy);
    RawReplay {
        strategy: Some(strategy),
        n,
        m,
        k,
        capacity: Some(replay.capacity),
        capacity_counts: Some(replay.capacity_counts),
        her_reward: Some(replay.her_reward),
        time_limit_done: Some(replay.time_limit_done),
        min_size: Some(replay.min_size),
        batch_size: Some(replay.batch_size),
        pool_capacity: Some(replay.pool_capacity),
        own_plan_joins_pool: Some(replay.own_plan_joins_pool),
        samples_per_insert: Some(replay.samples_per_insert),
        rate_tolerance: Some(replay.rate_tolerance),
        rate_limiter: Some(replay.rate_limiter),
        fsync: Some(replay.fsync),
        fsync_interval_ms: Some(replay.fsync_interval_ms),
        snapshot_interval_s: Some(replay.snapshot_interval_s),
    }
}

fn raw_sac(sac: &SacConfig) -> RawSac {
    let (ent_coef, ent_coef_init) = match sac.ent_coef {
        EntCoef::Auto { init } => (AutoOr::Auto, Some(init)),
        EntCoef::Fixed(v) => (AutoOr::Value(v), None),
    };
    RawSac {
        learning_rate: Some(sac.learning_rate),
        batch_size: Some(sac.batch_size),
        gamma: Some(sac.gamma),
        tau: Some(sac.tau),
        learning_starts: Some(sac.learning_starts),
        gradient_steps_per_env_step: Some(sac.gradient_steps_per_env_step),
        target_entropy: Some(match sac.target_entropy {
            TargetEntropy::Auto => AutoOr::Auto,
            TargetEntropy::Value(v) => AutoOr::Value(v),
        }),
        ent_coef: Some(ent_coef),
        ent_coef_init,
        net_arch: Some(sac.net_arch.clone()),
        use_sde: Some(sac.use_sde),
        log_std_init: Some(sac.log_std_init),
        sde_sample_freq: Some(sac.sde_sample_freq),
        action_noise_sigma: Some(sac.action_noise_sigma),
        warmup_action_noise: Some(sac.warmup_action_noise),
        device: Some(sac.device),
        backend: Some(sac.backend),
        threads: Some(sac.threads),
        publish_every: Some(sac.publish_every.get()),
        weight_refresh_steps: Some(sac.weight_refresh_steps),
        checkpoint_every: Some(sac.checkpoint_every),
    }
}

fn raw_cluster(cluster: &ClusterConfig) -> RawCluster {
    RawCluster {
        replay_shards: Some(cluster.replay_shards),
        actors: Some(cluster.actors),
        envs_per_actor: Some(cluster.envs_per_actor),
        planner_workers: Some(cluster.planner_workers),
        evaluator: Some(cluster.evaluator),
        host: Some(cluster.host.clone()),
    }
}
