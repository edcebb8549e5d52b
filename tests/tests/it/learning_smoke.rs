//! Learning smoke test: with the project's real components wired together in one
//! process — the maze of `l2e-actor` configured by `deploy/configs/maze-smoke.toml`,
//! RRT* plans from `l2e-planner`, a `l2e-replay` shard that stores every episode and
//! relabels it with S^bias against its plan pool (rewards re-scored with FV-RS when
//! sampled), `l2e_learner::Sac` stepped on the shard's sampled byte columns, and the
//! actor's pure-Rust policy loaded from `policy_safetensors()` (gSDE exploration while
//! collecting, deterministic when evaluating) — the success rate of the
//! plan-conditioned policy on 30 held-out episodes with fresh plans rises far above
//! that of uniformly random actions on the same episodes. It prints the learning
//! curve (environment steps, success rate) at every evaluation and fails unless the
//! final success rate reaches `max(0.5, random + 0.3)`. Everything is seeded from
//! `run.seed`, and libtorch runs on one thread, so the run is deterministic.

use std::time::Instant;

use anyhow::{Context, Result, bail, ensure};
use l2e_actor::baseline::{Controller, EvalReport, evaluate};
use l2e_actor::env::seed::env_seed;
use l2e_actor::env::{Env, EnvBatch, EpisodeStart, MazeConfig, MazeEnv};
use l2e_actor::policy::{ExplorationMatrix, Policy};
use l2e_core::config::{ConfigSource, RunConfig};
use l2e_core::encoder::PlanEncoder;
use l2e_core::geometry::ACTION_LIMIT;
use l2e_core::{Plan, RewardFn, Scenario};
use l2e_learner::{Batch, BatchColumns, Sac, SacSettings};
use l2e_planning::rrt;
use l2e_proto::v1 as pb;
use l2e_replay::store::Batch as ReplayBatch;
use l2e_replay::{Outcome, Shard, ShardConfig};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Salts that keep the random streams of the test apart (all mixed with `run.seed`).
const TRAIN_EPISODES: u64 = 0x7472_6169_6e00_0000;
const EVAL_EPISODES: u64 = 0x6576_616c_0000_0000;
const ACTION_STREAM: u64 = 1;
const SAMPLE_STREAM: u64 = 2;
const RANDOM_STREAM: u64 = 3;
/// Most fresh draws of one training episode while RRT* finds no path.
const MAX_REDRAWS: usize = 100;

fn smoke_config() -> Result<RunConfig> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/configs/maze-smoke.toml"
    );
    let config = ConfigSource::load(path)?.build()?;
    ensure!(
        config.scenario() == Scenario::Maze,
        "maze-smoke.toml is not a maze run"
    );
    Ok(config)
}

/// The RRT* plan of a maze episode, its random stream seeded from the episode seed.
fn maze_plan(start: &EpisodeStart, seed: u64, len: usize) -> Result<Plan, String> {
    let EpisodeStart::Maze {
        start,
        goal,
        obstacles,
    } = start
    else {
        return Err("not a maze episode".into());
    };
    let problem = rrt::MazeProblem {
        start: *start,
        goal: *goal,
        obstacles: obstacles.clone(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rrt::plan(&problem, len, &mut rng)
        .map(|m| m.plan)
        .map_err(|e| e.to_string())
}

/// A standard normal (Box-Muller).
fn normal(rng: &mut impl RngCore) -> f32 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
    let u2 = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// The deterministic policy as an evaluation controller. In the maze the
/// observation is the position, which is also the achieved goal the evaluation
/// loop hands over; the policy sees it followed by the plan's encoding.
struct Deterministic<'a> {
    policy: &'a mut Policy,
    encoder: PlanEncoder,
    input: Vec<f32>,
    out: Vec<f32>,
}

impl Controller for Deterministic<'_> {
    fn act(&mut self, plan: &Plan, achieved: &[f32], action: &mut [f32]) {
        self.input.clear();
        self.input.extend_from_slice(achieved);
        self.encoder
            .encode(plan, &mut self.input)
            .expect("plans of the run's length");
        self.policy
            .deterministic_action(&self.input, &mut self.out)
            .expect("input of the policy's width");
        for (a, o) in action.iter_mut().zip(&self.out) {
            *a = o * ACTION_LIMIT;
        }
    }
}

/// Uniformly random actions, the baseline.
struct Random(ChaCha8Rng);

impl Controller for Random {
    fn act(&mut self, _plan: &Plan, _achieved: &[f32], action: &mut [f32]) {
        for a in action.iter_mut() {
            *a = self.0.random_range(-ACTION_LIMIT..ACTION_LIMIT);
        }
    }
}

/// Everything an evaluation needs: the held-out episodes are the same every time.
struct Evaluator {
    env: MazeEnv,
    reward: RewardFn,
    encoder: PlanEncoder,
    episodes: usize,
    steps: usize,
    seed: u64,
    plan_len: usize,
}

impl Evaluator {
    fn run(&mut self, controller: &mut impl Controller) -> Result<EvalReport> {
        let len = self.plan_len;
        Ok(evaluate(
            &mut self.env,
            controller,
            &self.reward,
            self.episodes,
            self.steps,
            self.seed,
            |start, seed| maze_plan(start, seed, len),
        )?)
    }

    fn policy(&mut self, policy: &mut Policy) -> Result<EvalReport> {
        let mut c = Deterministic {
            encoder: self.encoder.clone(),
            input: Vec::with_capacity(policy.input_dim()),
            out: vec![0.0; policy.action_dim()],
            policy,
        };
        self.run(&mut c)
    }
}

/// One environment's episode in progress.
struct Slot {
    plan: Plan,
    encoding: Vec<f32>,
    matrix: Option<ExplorationMatrix>,
    observations: Vec<f32>,
    actions: Vec<f32>,
    achieved: Vec<f32>,
    episode_return: f32,
}

#[test]
fn plan_conditioned_policy_learns_the_maze() -> Result<()> {
    let started = Instant::now();
    let config = smoke_config()?;
    // One libtorch thread: deterministic and no slower for networks this small.
    tch::set_num_threads(1);
    let seed = config.run().seed;
    let (sac_cfg, replay_cfg, env_cfg) = (config.sac(), config.replay(), config.env());
    let scenario = config.scenario();
    let (od, ad, gd) = (
        scenario.obs_dim(),
        scenario.action_dim(),
        scenario.state_dim(),
    );
    let plan_len = config.plan().length;
    let encoder = config.plan_encoder();
    let reward = config.reward_fn();
    let episode_len = env_cfg.episode_len;
    let max_env_steps = config.run().max_env_steps.context("run.max_env_steps")?;
    let maze = MazeConfig {
        obstacles: env_cfg.maze_obstacles,
        action_noise: env_cfg.action_noise,
    };

    let shard = Shard::open(ShardConfig::new(config.clone(), 0))?;
    let mut sac = Sac::new(SacSettings::from_config(&config)?)?;
    let device = sac.settings().device;
    let mut policy = Policy::from_safetensors(&sac.policy_safetensors()?)?;
    ensure!(policy.input_dim() == od + encoder.dim());

    let mut evaluator = Evaluator {
        env: MazeEnv::new(maze)?,
        reward,
        encoder: encoder.clone(),
        episodes: config.run().eval_episodes,
        steps: episode_len,
        seed: env_seed(seed, EVAL_EPISODES as usize),
        plan_len,
    };
    let random = evaluator.run(&mut Random(ChaCha8Rng::seed_from_u64(env_seed(
        seed,
        RANDOM_STREAM as usize,
    ))))?;
    eprintln!(
        "learning_smoke: random actions: success {:.3} over {} episodes (mean final distance {:.3})",
        random.success_rate, random.episodes, random.mean_final_distance
    );

    let m = config.cluster().envs_per_actor.max(1);
    let mut envs = EnvBatch::new(
        (0..m)
            .map(|_| MazeEnv::new(maze))
            .collect::<Result<Vec<_>, _>>()?,
    )?;
    let mut act_rng = ChaCha8Rng::seed_from_u64(env_seed(seed, ACTION_STREAM as usize));
    let mut sample_rng = ChaCha8Rng::seed_from_u64(env_seed(seed, SAMPLE_STREAM as usize));
    let mut next_episode = 0u64;
    let mut sequence = 0u64;

    // Resets environment i to a fresh episode with an RRT* plan (redrawn while none is found).
    let mut fresh = |envs: &mut EnvBatch<MazeEnv>,
                     i: usize,
                     policy: &Policy,
                     rng: &mut ChaCha8Rng|
     -> Result<Slot> {
        for _ in 0..MAX_REDRAWS {
            let episode_seed = env_seed(seed ^ TRAIN_EPISODES, next_episode as usize);
            next_episode += 1;
            envs.reset_one(i, episode_seed);
            let Ok(plan) = maze_plan(envs.env(i).start(), episode_seed, plan_len) else {
                continue;
            };
            let mut encoding = Vec::with_capacity(encoder.dim());
            encoder.encode(&plan, &mut encoding)?;
            let mut observations = Vec::with_capacity((episode_len + 1) * od);
            observations.extend_from_slice(&envs.observations()[i * od..(i + 1) * od]);
            return Ok(Slot {
                plan,
                encoding,
                matrix: Some(ExplorationMatrix::sample(policy, rng)?),
                observations,
                actions: Vec::with_capacity(episode_len * ad),
                achieved: Vec::with_capacity(episode_len * gd),
                episode_return: 0.0,
            });
        }
        bail!("no RRT* plan in {MAX_REDRAWS} draws")
    };
    let mut slots = (0..m)
        .map(|i| fresh(&mut envs, i, &policy, &mut act_rng))
        .collect::<Result<Vec<_>>>()?;

    let ratio = sac_cfg.gradient_steps_per_env_step;
    let sigma = sac_cfg.action_noise_sigma as f32;
    let mut replay_batch = ReplayBatch::default();
    let (mut env_steps, mut grad_debt, mut next_eval) = (0u64, 0.0f64, 0u64);
    let (mut episodes, mut train_successes, mut relabelled_rows, mut sampled_rows) =
        (0u64, 0u64, 0u64, 0u64);
    let mut last_losses = None;
    let mut curve: Vec<(u64, f64)> = Vec::new();
    let mut input = vec![0.0f32; od + encoder.dim()];
    let mut actions = vec![0.0f32; m * ad];
    let mut out = vec![0.0f32; ad];

    loop {
        if env_steps >= next_eval {
            policy = Policy::from_safetensors(&sac.policy_safetensors()?)?;
            let report = evaluator.policy(&mut policy)?;
            eprintln!(
                "learning_smoke: env_steps {env_steps:6} success {:.3} (final distance {:.3}, steps {:.0}) \
                 grad_steps {} episodes {episodes} train_success {:.2} relabelled {:.2} ent_coef {:.4} losses {:?} [{:.0} s]",
                report.success_rate,
                report.mean_final_distance,
                report.mean_steps,
                sac.steps(),
                train_successes as f64 / episodes.max(1) as f64,
                relabelled_rows as f64 / sampled_rows.max(1) as f64,
                sac.ent_coef(),
                last_losses.map(|l: l2e_learner::Losses| (l.critic, l.actor, l.q_mean)),
                started.elapsed().as_secs_f64(),
            );
            curve.push((env_steps, report.success_rate));
            next_eval += config.run().eval_interval;
        }
        if env_steps >= max_env_steps {
            break;
        }

        // Act: uniform random actions before learning starts, then gSDE plus
        // Gaussian action noise on the policy's [-1, 1] output.
        let warmup = env_steps < sac_cfg.learning_starts;
        for (i, slot) in slots.iter_mut().enumerate() {
            let row = &mut actions[i * ad..(i + 1) * ad];
            if warmup {
                row.iter_mut()
                    .for_each(|a| *a = act_rng.random_range(-1.0..1.0));
            } else {
                input[..od].copy_from_slice(&envs.observations()[i * od..(i + 1) * od]);
                input[od..].copy_from_slice(&slot.encoding);
                let matrix = slot.matrix.as_ref().expect("drawn at reset");
                policy.explore_action(&input, matrix, &mut out)?;
                for (a, o) in row.iter_mut().zip(&out) {
                    *a = (o + sigma * normal(&mut act_rng)).clamp(-1.0, 1.0);
                }
            }
            slot.actions.extend_from_slice(row);
        }
        let scaled: Vec<f32> = actions.iter().map(|a| a * ACTION_LIMIT).collect();
        envs.step(&scaled)?;
        env_steps += m as u64;

        let mut finished = false;
        for (i, slot) in slots.iter_mut().enumerate() {
            let prev = slot
                .achieved
                .len()
                .checked_sub(gd)
                .map(|k| slot.achieved[k..].to_vec());
            let g = &envs.achieved_goals()[i * gd..(i + 1) * gd];
            slot.episode_return += reward.reward(slot.plan.as_slice(), prev.as_deref(), g);
            slot.achieved.extend_from_slice(g);
            slot.observations
                .extend_from_slice(&envs.observations()[i * od..(i + 1) * od]);
            finished |= slot.actions.len() == episode_len * ad;
        }
        if finished {
            // Every environment started together, so all episodes end together.
            for (i, current) in slots.iter_mut().enumerate().take(m) {
                let slot = std::mem::replace(current, fresh(&mut envs, i, &policy, &mut act_rng)?);
                let success = slot
                    .achieved
                    .chunks(gd)
                    .any(|g| reward.is_success(g, slot.plan.last()));
                train_successes += u64::from(success);
                episodes += 1;
                let episode = pb::Episode {
                    actor_id: "learning-smoke".into(),
                    sequence,
                    scenario: pb::Scenario::Maze as i32,
                    plan: Some(pb::Plan {
                        length: plan_len as u32,
                        dim: gd as u32,
                        states: slot.plan.as_slice().to_vec(),
                        encoding: slot.encoding,
                        ..Default::default()
                    }),
                    steps: episode_len as u32,
                    obs_dim: od as u32,
                    observations: slot.observations,
                    action_dim: ad as u32,
                    actions: slot.actions,
                    goal_dim: gd as u32,
                    achieved_goals: slot.achieved,
                    weights_version: policy.version(),
                    episode_return: slot.episode_return,
                    success,
                    env_steps,
                    terminated: false,
                    agent: 0,
                };
                sequence += 1;
                let result = shard.insert_blocking(episode)?;
                match result.outcome {
                    Outcome::Stored(_) => {}
                    other => bail!("episode not stored: {other:?}"),
                }
            }
        }

        // Learn: `gradient_steps_per_env_step` SAC steps per environment step once
        // learning has started and the shard holds `replay.min_size` transitions.
        if !warmup && shard.stored_real() >= replay_cfg.min_size as u64 {
            grad_debt += m as f64 * ratio;
            while grad_debt >= 1.0 {
                grad_debt -= 1.0;
                shard.sample_blocking(
                    &mut sample_rng,
                    sac_cfg.batch_size,
                    &mut replay_batch,
                    false,
                )?;
                relabelled_rows += replay_batch.relabelled as u64;
                sampled_rows += replay_batch.rows as u64;
                let batch = Batch::from_columns(
                    &BatchColumns {
                        batch_size: replay_batch.rows,
                        obs_dim: replay_batch.obs_dim,
                        action_dim: replay_batch.action_dim,
                        obs: &replay_batch.obs,
                        action: &replay_batch.action,
                        reward: &replay_batch.reward,
                        next_obs: &replay_batch.next_obs,
                        done: &replay_batch.done,
                    },
                    device,
                )?;
                last_losses = Some(sac.update(&batch)?);
                if sac.steps() % sac_cfg.publish_every.get() == 0 {
                    policy = Policy::from_safetensors(&sac.policy_safetensors()?)?;
                }
            }
        }
    }

    let final_success = curve.last().context("no evaluation")?.1;
    let curve_text: Vec<String> = curve.iter().map(|(s, r)| format!("{s}:{r:.2}")).collect();
    eprintln!(
        "learning_smoke: curve {} | random {:.3} | final {:.3} | {} env steps, {} gradient steps, {:.1} s",
        curve_text.join(" "),
        random.success_rate,
        final_success,
        env_steps,
        sac.steps(),
        started.elapsed().as_secs_f64()
    );
    let want = (random.success_rate + 0.3).max(0.5);
    ensure!(
        final_success >= want,
        "final success {final_success:.3} < {want:.3} (random actions {:.3})",
        random.success_rate
    );
    Ok(())
}
