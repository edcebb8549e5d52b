//! `l2e eval`: evaluate a baseline controller over fresh episodes and print JSON (`--controller plan`: plan execution; `--controller idm --idm-model F`: plan execution with an inverse dynamics model).

use anyhow::{Context, Result, bail};
use l2e_actor::baseline::{
    Controller, EvalReport, IdmController, InverseDynamics, PlanExecution, evaluate,
};
use l2e_actor::env::{EpisodeStart, MazeConfig, MazeEnv, PushConfig, PushEnv};
use l2e_core::{Plan, RewardFn, Scenario};
use l2e_planning::{manhattan, rrt};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Flags of `l2e eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// The controller (reference section 7): `plan` (plan execution) or
    /// `idm` (plan execution with an inverse dynamics model, `--idm-model`).
    #[arg(long, default_value = "plan")]
    controller: String,
    /// The inverse dynamics model (`l2e-train idm --out F`) for `--controller idm`.
    #[arg(long)]
    idm_model: Option<std::path::PathBuf>,
    /// push-basic, push-obstacle or maze.
    #[arg(long, default_value = "push-basic")]
    scenario: String,
    /// Number of episodes.
    #[arg(long, default_value_t = 30)]
    episodes: usize,
    /// Step limit per episode (an episode also ends at the goal).
    #[arg(long, default_value_t = 250)]
    steps: usize,
    /// Action uncertainty u (default: the scenario's; drift as the scenario defines it).
    #[arg(long)]
    noise: Option<f32>,
    /// Seed of the episodes and plans.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Runs the evaluation.
pub fn run(args: &EvalArgs) -> Result<EvalReport> {
    let scenario: Scenario = args
        .scenario
        .parse()
        .map_err(|e| anyhow::anyhow!("invalid --scenario: {e}"))?;
    let mut controller: Box<dyn Controller> = match (args.controller.as_str(), &args.idm_model) {
        ("plan", None) => Box::new(PlanExecution),
        ("plan", Some(_)) => bail!("invalid --idm-model: only --controller idm uses a model"),
        ("idm", None) => bail!("invalid --idm-model: --controller idm needs the model file"),
        ("idm", Some(path)) => {
            if !scenario.is_push() {
                bail!(
                    "invalid --scenario: the inverse dynamics baseline is defined for pushing only"
                );
            }
            let bytes = std::fs::read(path)
                .with_context(|| format!("invalid --idm-model: reading {}", path.display()))?;
            let model = InverseDynamics::from_safetensors(&bytes)
                .map_err(|e| anyhow::anyhow!("invalid --idm-model: {}: {e}", path.display()))?;
            Box::new(
                IdmController::new(model, scenario)
                    .map_err(|e| anyhow::anyhow!("invalid --idm-model: {e}"))?,
            )
        }
        (other, _) => bail!(
            "invalid --controller: {other:?} is not a known controller (expected plan or idm)"
        ),
    };
    let noise = args.noise.unwrap_or(scenario.default_action_noise());
    if !noise.is_finite() || noise < 0.0 {
        bail!("invalid --noise: must be a finite number >= 0, got {noise}");
    }
    let protocol = Protocol {
        scenario,
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
        push: PushConfig {
            action_noise: noise,
            ..PushConfig::published(scenario)
        },
        maze: MazeConfig {
            action_noise: noise,
            ..MazeConfig::published()
        },
    };
    evaluate_with(controller.as_mut(), &protocol)
}

/// An evaluation protocol: the episodes, their step limit and seed, and the
/// environment (the pushing or the maze configuration, by scenario).
#[derive(Debug, Clone)]
pub struct Protocol {
    /// The task.
    pub scenario: Scenario,
    /// Number of fresh episodes.
    pub episodes: usize,
    /// Step limit per episode.
    pub steps: usize,
    /// Seed of the episodes and plans.
    pub seed: u64,
    /// The pushing environment (pushing scenarios).
    pub push: PushConfig,
    /// The maze (the maze scenario).
    pub maze: MazeConfig,
}

/// Runs `controller` under `protocol` with the scenario's published reward and plans.
pub fn evaluate_with(controller: &mut dyn Controller, protocol: &Protocol) -> Result<EvalReport> {
    let scenario = protocol.scenario;
    let reward = RewardFn::published(scenario);
    let len = scenario.default_plan_len();
    let keyframes = scenario.default_keyframes();
    let obstacle = scenario == Scenario::PushObstacle;
    let plan_for = |start: &EpisodeStart, seed: u64| match start {
        EpisodeStart::Push { .. } => push_plan(start, seed, len, keyframes, obstacle),
        EpisodeStart::Maze { .. } => maze_plan(start, seed, len),
    };
    let (episodes, steps, seed) = (protocol.episodes, protocol.steps, protocol.seed);
    let report = if scenario.is_push() {
        let mut env = PushEnv::new(protocol.push).context("building the pushing environment")?;
        evaluate(
            &mut env, controller, &reward, episodes, steps, seed, plan_for,
        )?
    } else {
        let mut env = MazeEnv::new(protocol.maze).context("building the maze")?;
        evaluate(
            &mut env, controller, &reward, episodes, steps, seed, plan_for,
        )?
    };
    Ok(report)
}

fn push_plan(
    start: &EpisodeStart,
    seed: u64,
    len: usize,
    keyframes: usize,
    obstacle: bool,
) -> Result<Plan, String> {
    let EpisodeStart::Push {
        finger,
        box_pos,
        goal,
    } = start
    else {
        return Err("not a pushing episode".into());
    };
    let problem = manhattan::PushProblem::new(*finger, [box_pos[0], box_pos[1]], *goal);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    manhattan::plan(&problem, len, keyframes, obstacle, &mut rng)
        .map(|m| m.plan)
        .map_err(|e| e.to_string())
}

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
