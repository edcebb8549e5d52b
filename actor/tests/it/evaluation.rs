//! The run's evaluator and the shared evaluation protocol agree episode for episode: the real `l2e-actor --evaluate` binary's curve row against `run_test_episodes` in process on the same policy file, planner and evaluation seed.

use crate::cluster::*;

use anyhow::Result;
use l2e_actor::env::{EnvBatch, MazeConfig, MazeEnv};
use l2e_actor::evaluation::{
    EvalReport, PolicyAgent, ServicePlanner, TestEpisode, TestProtocol, run_test_episodes,
};
use l2e_actor::policy::{Policy, maze_goal_seeker};
use l2e_actor::runtime::keys::{Seeds, Stream};
use l2e_actor::runtime::planner::PlannerClient;
use l2e_actor::runtime::{Counters, Stop};
use l2e_core::config::RunConfig;
use l2e_core::curve::read_rows;
use std::time::Duration;

/// The test episodes of `protocol` under `run` with the policy in `policy`, in
/// `envs` maze environments, planned by the planner at `planner` (as the evaluator plans them).
async fn in_process(
    run: &RunConfig,
    policy: &[u8],
    planner: &str,
    envs: usize,
    protocol: TestProtocol,
) -> Result<Vec<TestEpisode>> {
    let (run, policy, planner) = (run.clone(), policy.to_vec(), planner.to_owned());
    let handle = tokio::runtime::Handle::current();
    // the evaluator blocks on the runtime from its own thread, so this does too
    tokio::task::spawn_blocking(move || -> Result<Vec<TestEpisode>> {
        let env = run.env();
        let cfg = MazeConfig {
            obstacles: env.maze_obstacles,
            action_noise: env.action_noise,
        };
        let mut batch = EnvBatch::new(
            (0..envs)
                .map(|_| MazeEnv::new(cfg))
                .collect::<l2e_actor::Result<Vec<_>>>()?,
        )?;
        let mut policy = Policy::from_safetensors(&policy)?;
        let mut agent = PolicyAgent::new(&mut policy, &run)?;
        let mut client = PlannerClient::new(planner, Duration::from_secs(10));
        let (stop, counters, encoder) = (Stop::new(), Counters::default(), run.plan_encoder());
        let plan = run.plan();
        let mut plans = ServicePlanner {
            client: &mut client,
            handle: &handle,
            stop: &stop,
            counters: &counters,
            encoder: &encoder,
            scenario: run.scenario(),
            length: plan.length,
            keyframes: plan.keyframes,
        };
        let reward = run.reward_fn();
        Ok(run_test_episodes(
            &mut batch, &mut agent, &mut plans, &reward, &protocol, &stop,
        )?)
    })
    .await?
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_evaluator_runs_the_shared_protocol_episode_for_episode() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (config, mut run) = write_config(dir.path(), &config_text(&unique_name("eval"), 1, ""))?;
    run.apply_override("run.eval_episodes", "16")?;
    let plan_len = run.plan().length;
    let policy = maze_goal_seeker(plan_len, 5.0, 9)?;
    let policy_path = dir.path().join("policy.safetensors");
    std::fs::write(&policy_path, &policy)?;
    let (planner, _planner_stop) = start_planner(&run).await?;
    let data = dir.path().join("s0");
    std::fs::create_dir_all(&data)?;
    let shard = spawn_replay(&config, 0, &data, "127.0.0.1:0")?;
    let curve = dir.path().join("curve.csv");
    // one evaluation at the shards' 0 steps, with the policy file's weights, then exit
    let mut evaluator = spawn_actor(
        &[
            "--id",
            "eval-0",
            "--planner",
            &planner,
            "--replay",
            &shard.addr,
            "--config",
            config.to_str().unwrap(),
            "--set",
            "run.eval_episodes=16",
            "--weights",
            &format!("file:{}", policy_path.display()),
            "--evaluate",
            "--curve",
            curve.to_str().unwrap(),
            "--max-env-steps",
            "0",
        ],
        "evaluator",
    )?;
    assert!(evaluator.wait(Duration::from_secs(60))?.success());
    let rows = read_rows(&curve)?;
    assert_eq!(rows.len(), 1, "{rows:?}");
    let row = rows[0];
    assert_eq!((row.env_steps, row.weight_version), (0, 9));
    // the evaluation's seed: evaluation 0 of the evaluator's EvalEpisodes stream
    let seed = Seeds::new(run.run().agent_seed(0), "eval-0").seed(Stream::EvalEpisodes, 0);
    assert_eq!(row.eval_seed, Some(seed));

    let protocol = TestProtocol {
        episodes: 16,
        steps: run.env().episode_len,
        seed,
    };
    let four = in_process(&run, &policy, &planner, 4, protocol).await?;
    let one = in_process(&run, &policy, &planner, 1, protocol).await?;
    assert_eq!(four, one, "the episodes depend on the batch");
    let report = EvalReport::of(seed, four)?;
    let successes = report.test_episodes.iter().filter(|e| e.success).count();
    assert!(
        successes > 0 && successes < 16,
        "the goal seeker should reach some goals and stall behind obstacles at others: {successes} of 16"
    );
    // the curve row is the shared protocol's means (to the curve's 6 decimals)
    let six = |v: f64| (v * 1e6).round() / 1e6;
    assert_eq!(row.success_rate, six(report.success_rate));
    assert_eq!(row.mean_return, six(report.mean_return));
    assert_eq!(row.plan_progress, Some(six(report.mean_plan_progress)));
    assert_eq!(row.final_distance, Some(six(report.mean_final_distance)));
    assert_eq!(
        row.box_displacement,
        Some(six(report.mean_box_displacement))
    );
    assert_eq!(row.started_solved, Some(six(report.started_solved)));
    assert_eq!(
        row.success_rate_unsolved,
        report.success_rate_unsolved.map(six)
    );
    drop(shard);
    Ok(())
}
