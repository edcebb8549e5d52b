//! The resolved sections of a run configuration: plain fields, every default filled in for the scenario.

use crate::encoder::Encoding;
pub use crate::relabel::{HerGoals, Strategy};
use crate::scenario::Scenario;

/// Most agents one run may train (`run.agents`): one learner holds all their networks.
pub const MAX_AGENTS: usize = 64;
/// The most compute threads a learner may be given (`sac.threads`).
pub const MAX_LEARNER_THREADS: usize = 256;

/// `[run]`: what this run is.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Seed of everything random in the run (default 0).
    pub seed: u64,
    /// The task (default push-basic).
    pub scenario: Scenario,
    /// Name of the run, used for its directory (default: the scenario's name).
    /// Letters, digits, `.`, `_` and `-` only.
    pub name: String,
    /// Stop after this many environment transitions (default: run until stopped).
    pub max_env_steps: Option<u64>,
    /// Environment transitions between evaluations (default: 50,000 basic and
    /// maze, 250,000 obstacle; reference section 7).
    pub eval_interval: u64,
    /// Test episodes per evaluation, deterministic policy (default 30).
    pub eval_episodes: usize,
    /// Independent agents G the run trains (default 1), agent `g` with seed
    /// `seed + g`: separate parameters, optimiser state, exploration, replay
    /// tables and evaluation; one learner updates all of them at once.
    pub agents: usize,
}

impl RunSettings {
    /// The seed of agent `agent`: `seed + agent` (agent 0 is the run's own seed).
    pub fn agent_seed(&self, agent: usize) -> u64 {
        self.seed + agent as u64
    }
}

/// `[env]`: the environment (reference section 4).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvConfig {
    /// Action uncertainty u (pushing: 0.1 basic, 0.5 obstacle) or, for the maze,
    /// the half-width of the additive uniform action noise (0.01).
    pub action_noise: f32,
    /// Whether the pushing perturbation is the one-sided drift (true for basic
    /// pushing, false for obstacle pushing; ignored by the maze).
    pub drift: bool,
    /// Whether a pushing step clips the action to [-0.1, 0.1] before it
    /// perturbs it (default false: the published environment perturbs the
    /// action as it comes, with noise in proportion to its norm, and clips
    /// only the result; true: clip, perturb, clip, this system's earlier
    /// reading). The two differ only for actions outside [-0.1, 0.1], which
    /// the SAC actors never send (their actions are clipped to the action
    /// space first) but the baselines' controllers and the inverse model's
    /// data may. Ignored by the maze.
    pub clip_before_perturb: bool,
    /// Draw the finger's start uniformly in [-1, 1]^2 instead of fixing it at
    /// (0, 0) (default false: the L2E runs fix it). Pushing only; it adds the
    /// finger start to the analytical encoding.
    pub random_finger_start: bool,
    /// Steps per episode (default 250; whether the last transition is stored
    /// as terminal is `replay.time_limit_done`).
    pub episode_len: usize,
    /// Obstacles drawn per maze episode (default 3; ignored by pushing).
    pub maze_obstacles: usize,
}

/// `[plan]`: the plans the planner produces and how the policy sees them (reference sections 2, 5, 6).
///
/// Plan density: the reference finds that 50, 12 or 3 plan states make little
/// difference (3 starts a little slower), so `length` can be lowered to cut the
/// relabelling cost (it is linear in L); with `encoding = "none"` it also sets
/// the size of the policy input (L * D).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanConfig {
    /// Plan length L (default 50 basic, 100 obstacle, 20 maze; >= 2).
    pub length: usize,
    /// Intermediate box keyframes of the Manhattan planner (default 0 basic,
    /// 1 obstacle; must be 0 for the maze).
    pub keyframes: usize,
    /// What the policy sees of the plan (default analytical for pushing, none
    /// for the maze, whose moving obstacles leave no analytical summary).
    pub encoding: Encoding,
    /// The planned-subgoals baseline (reference section 7): a goal-conditioned
    /// agent (a HER strategy) is given subgoals along the plan's box path
    /// ([`crate::goal::Subgoals`]) instead of the final goal (default false).
    pub subgoals: bool,
}

/// What `replay.capacity` counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CapacityCounts {
    /// Real plus relabelled transitions, as the reference's single buffer does
    /// (with S^bias_{100,1000} one episode then takes 101 * 250 of the 1e6 slots).
    All,
    /// Real transitions only; relabelled copies are evicted with their episode.
    Real,
}

/// What a HER-relabelled transition is rewarded for (`replay.her_reward`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HerReward {
    /// Reaching the relabelled goal (hindsight experience replay as published
    /// by Andrychowicz et al., and the reference's section 3): the default.
    Relabelled,
    /// Reaching the episode's real goal, whatever goal the copy is given: what
    /// the authors' published maze environment computes (its `compute_reward`
    /// returns the stored `is_success`, measured against the real goal), kept
    /// to reproduce their HER baseline; not hindsight.
    RealGoal,
}

/// Which stored copies of an episode that ran out of time end in a terminal
/// transition (`replay.time_limit_done`): the environments have no terminal
/// state, so every stored episode ends at the time limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeLimitDone {
    /// The real copy's last transition is terminal (done = 1), the relabelled
    /// copies' are not: what the published code stores (its Stable-Baselines3
    /// 0.11 takes the time-limit wrapper's `done` as terminal, and its HER
    /// stores relabelled transitions with done = 0). The default.
    Real,
    /// None is: the time limit is a truncation and every transition
    /// bootstraps (the correct reading when the state holds no time; this
    /// system's earlier behaviour).
    None,
}

/// When an episode's own plan joins the plan pool (`replay.own_plan_joins_pool`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OwnPlanJoins {
    /// Before the episode is relabelled, so that its own plan is one of the
    /// candidates the relabelling draws from (the published code stores the
    /// episode's desired goal in its pool at the episode's last step, then
    /// relabels). The default.
    Before,
    /// After the episode is relabelled: the candidates are past episodes'
    /// plans only (this system's earlier behaviour).
    After,
}

/// When a replay shard's write-ahead log is flushed to disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fsync {
    /// Never fsync (the OS flushes when it likes).
    Never,
    /// Fsync before acknowledging every insert.
    Always,
    /// Fsync every `fsync_interval_ms`.
    Interval,
}

/// `[replay]`: the replay shards (reference sections 3 and 7; architecture data flow 3 and 5).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayConfig {
    /// Relabelling strategy (default S^bias_{100,1000}).
    pub strategy: Strategy,
    /// Transitions kept, over all shards (default 1,000,000).
    pub capacity: usize,
    /// Whether `capacity` counts relabelled copies too (default all, as the reference).
    pub capacity_counts: CapacityCounts,
    /// What HER copies are rewarded for (default relabelled; HER strategies only).
    pub her_reward: HerReward,
    /// Which copies of an episode end in a terminal transition at the time
    /// limit (default real: the real copy only, as published).
    pub time_limit_done: TimeLimitDone,
    /// Real transitions stored before sampling starts (default: `sac.learning_starts`).
    pub min_size: usize,
    /// Transitions per sampled batch (default: `sac.batch_size`).
    pub batch_size: usize,
    /// Plans kept in the plan pool, one per episode (default 100,000).
    pub pool_capacity: usize,
    /// When an episode's own plan joins the pool: before it is relabelled
    /// (default, as published) or after.
    pub own_plan_joins_pool: OwnPlanJoins,
    /// Sampled batches per inserted real transition the rate limiter holds
    /// (default: `sac.gradient_steps_per_env_step`, 1.0 = the reference's one
    /// gradient step of batch 256 per environment step).
    pub samples_per_insert: f64,
    /// How many batches sampling may run ahead of or behind the target ratio
    /// before the limiter blocks the faster side (default 10,000; keep it above
    /// actors * envs_per_actor * episode_len * samples_per_insert, one wave of episodes).
    pub rate_tolerance: f64,
    /// Whether the rate limiter is on (default true).
    pub rate_limiter: bool,
    /// Write-ahead-log fsync policy (default interval).
    pub fsync: Fsync,
    /// Milliseconds between fsyncs with `fsync = "interval"` (default 1000).
    pub fsync_interval_ms: u64,
    /// Seconds between snapshots of a shard; 0 disables them (default 600).
    pub snapshot_interval_s: u64,
}

/// Target entropy of the automatic entropy tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetEntropy {
    /// `-dim(action)` (the reference).
    Auto,
    /// A fixed value.
    Value(f64),
}

impl TargetEntropy {
    /// The number to use for an action space of `action_dim` components.
    pub fn value(&self, action_dim: usize) -> f64 {
        match *self {
            TargetEntropy::Auto => -(action_dim as f64),
            TargetEntropy::Value(v) => v,
        }
    }
}

/// Entropy coefficient alpha.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EntCoef {
    /// Tuned automatically from `init` (the reference: init 1.0).
    Auto {
        /// Initial value.
        init: f64,
    },
    /// Fixed.
    Fixed(f64),
}

/// Where the learner computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Device {
    /// CUDA when available, otherwise CPU.
    Auto,
    /// CPU.
    Cpu,
    /// CUDA (an error when not available).
    Cuda,
}

/// What computes the learner's updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The faster one for the device and the networks: tch on CUDA, the
    /// native backend on the CPU (it is faster there at every measured size).
    Auto,
    /// libtorch through tch (CPU or CUDA; the reference the native one is tested against).
    Tch,
    /// This project's own CPU implementation over flat buffers.
    Native,
}

/// `[sac]`: the learner (reference section 7).
#[derive(Debug, Clone, PartialEq)]
pub struct SacConfig {
    /// Adam learning rate of actor, critics and entropy coefficient (3e-4).
    pub learning_rate: f64,
    /// Batch size of a gradient step (256).
    pub batch_size: usize,
    /// Discount (0.9 pushing, 0.8 maze).
    pub gamma: f64,
    /// Target smoothing coefficient (0.005).
    pub tau: f64,
    /// Environment transitions before the first gradient step (5000).
    pub learning_starts: u64,
    /// Gradient steps per environment transition (1.0).
    pub gradient_steps_per_env_step: f64,
    /// Target entropy (auto: -dim(action)).
    pub target_entropy: TargetEntropy,
    /// Entropy coefficient (auto from 1.0).
    pub ent_coef: EntCoef,
    /// Hidden layers of the policy and of each of the two critics
    /// ([1024, 512, 256, 128, 64, 32] basic, [512, 512, 512] obstacle,
    /// [512, 256, 128, 64, 32] maze).
    pub net_arch: Vec<usize>,
    /// Generalised state-dependent exploration (true).
    pub use_sde: bool,
    /// Initial log standard deviation of gSDE (-3.0).
    pub log_std_init: f64,
    /// Steps between redraws of each environment's gSDE exploration matrix;
    /// -1 = once per episode (1: every step, as the published code redraws
    /// it at every `collect_rollouts` call, one per step).
    pub sde_sample_freq: i64,
    /// Standard deviation of the added Gaussian action noise (0.1).
    pub action_noise_sigma: f64,
    /// Whether the warm-up's uniform actions (before the first weights) get
    /// the Gaussian action noise too, then are clipped to [-1, 1] (true, as
    /// Stable-Baselines3 adds it to every action; false: uniform actions only).
    pub warmup_action_noise: bool,
    /// Compute device (auto).
    pub device: Device,
    /// What computes the updates (auto).
    pub backend: Backend,
    /// The learner's compute threads (0: one per available core; `l2e up`
    /// sets it for the machine and prints its split).
    pub threads: usize,
    /// Gradient steps between weight publications to the actors (100; at
    /// least 1, which the type keeps so no consumer checks it again).
    pub publish_every: std::num::NonZeroU64,
    /// Steps of an actor's environments between its checks for new weights,
    /// taking the newest (1: every step, so the actors act with the newest
    /// published policy as Stable-Baselines3 acts with its current one);
    /// 0 = only when a wave of episodes starts (this system's earlier
    /// behaviour). The evaluator keeps one policy through an evaluation.
    pub weight_refresh_steps: u64,
    /// Gradient steps between checkpoints; 0 disables them (100,000).
    pub checkpoint_every: u64,
}

/// `[cluster]`: process counts and addresses (architecture: deployment).
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterConfig {
    /// Replay shards (1).
    pub replay_shards: usize,
    /// Actor processes (2).
    pub actors: usize,
    /// Environments M stepped by each actor (8).
    pub envs_per_actor: usize,
    /// Planner worker threads (2).
    pub planner_workers: usize,
    /// Whether an evaluator runs the evaluation protocol (true).
    pub evaluator: bool,
    /// Host the services listen on (127.0.0.1).
    pub host: String,
}
