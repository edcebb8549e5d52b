//! `l2e eval --policy`: the evaluator's protocol on a trained policy file; its episodes are those the run's evaluator runs (the shared protocol with the planner service), episode for episode.

use crate::common::l2e;
use l2e_actor::env::{EnvBatch, MazeConfig, MazeEnv};
use l2e_actor::evaluation::{
    PolicyAgent, ServicePlanner, TestEpisode, TestProtocol, episode_seed, run_test_episodes,
};
use l2e_actor::policy::{Policy, maze_goal_seeker, synthetic_export};
use l2e_actor::runtime::planner::PlannerClient;
use l2e_actor::runtime::{Counters, Stop};
use l2e_core::config::RunConfig;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

/// A maze run like the smoke run's evaluation, with obstacles: 50-step episodes, plans given whole.
const MAZE: &str = r#"
[run]
scenario = "maze"
name = "eval-test"
seed = 3
eval_episodes = 16

[env]
episode_len = 50
maze_obstacles = 3

[cluster]
envs_per_actor = 4
"#;

/// A planner service on its own runtime (as the evaluator's), until the sender is dropped.
fn planner(
    run: &RunConfig,
) -> (
    String,
    tokio::runtime::Runtime,
    tokio::sync::oneshot::Sender<()>,
) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let listener = rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let config = l2e_planner::PlannerConfig::new(run.clone());
    rt.spawn(async move {
        let _ = l2e_planner::run(config, listener, async move {
            let _ = rx.await;
        })
        .await;
    });
    (addr, rt, tx)
}

/// The evaluator's episodes: the shared protocol in `envs` environments with plans from the planner service.
fn evaluator_episodes(
    run: &RunConfig,
    policy: &[u8],
    rt: &tokio::runtime::Runtime,
    planner: &str,
    envs: usize,
    protocol: TestProtocol,
) -> Vec<TestEpisode> {
    let env = run.env();
    let cfg = MazeConfig {
        obstacles: env.maze_obstacles,
        action_noise: env.action_noise,
    };
    let mut batch = EnvBatch::new((0..envs).map(|_| MazeEnv::new(cfg).unwrap()).collect()).unwrap();
    let mut policy = Policy::from_safetensors(policy).unwrap();
    let mut agent = PolicyAgent::new(&mut policy, run).unwrap();
    let mut client = PlannerClient::new(planner, Duration::from_secs(10));
    let (stop, counters, encoder) = (Stop::new(), Counters::default(), run.plan_encoder());
    let mut plans = ServicePlanner {
        client: &mut client,
        handle: rt.handle(),
        stop: &stop,
        counters: &counters,
        encoder: &encoder,
        scenario: run.scenario(),
        length: run.plan().length,
        keyframes: run.plan().keyframes,
    };
    run_test_episodes(
        &mut batch,
        &mut agent,
        &mut plans,
        &run.reward_fn(),
        &protocol,
        &stop,
    )
    .unwrap()
}

/// `l2e eval ARGS`: its JSON, or the failure's exit code and stderr.
fn eval(args: &[&str]) -> Result<Value, (Option<i32>, String)> {
    let out = l2e().arg("eval").args(args).output().unwrap();
    if out.status.success() {
        Ok(serde_json::from_slice(&out.stdout).expect("JSON on stdout"))
    } else {
        Err((
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        ))
    }
}

fn episodes_of(report: &Value) -> Vec<TestEpisode> {
    serde_json::from_value(report["test_episodes"].clone()).unwrap()
}

/// The same episodes: equal seeds, draws, steps and successes, and measures equal but for
/// the last bit that JSON's decimal round trip may change.
fn assert_same(got: &[TestEpisode], want: &[TestEpisode], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        let discrete = |e: &TestEpisode| {
            (
                e.index,
                e.seed,
                e.env_seed,
                e.draws,
                e.steps,
                e.success,
                e.progress.started_solved,
            )
        };
        assert_eq!(discrete(g), discrete(w), "{what}: {g:?} vs {w:?}");
        let numbers = |e: &TestEpisode| {
            [
                e.episode_return,
                e.final_reward,
                e.progress.plan_progress,
                e.progress.box_displacement,
                e.progress.final_distance,
            ]
        };
        for (a, b) in numbers(g).into_iter().zip(numbers(w)) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "{what}: {g:?} vs {w:?}"
            );
        }
    }
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn l2e_eval_runs_the_evaluators_episodes_on_a_policy_file() {
    let dir = tempfile::tempdir().unwrap();
    // a run directory as l2e up leaves it: config.toml and checkpoints/policy.safetensors
    let run_dir = dir.path().join("run");
    std::fs::create_dir_all(run_dir.join("checkpoints")).unwrap();
    let config = run_dir.join("config.toml");
    std::fs::write(&config, MAZE).unwrap();
    let run = RunConfig::load(&config).unwrap();
    let policy = maze_goal_seeker(run.plan().length, 5.0, 12).unwrap();
    let policy_path = run_dir.join("checkpoints/policy.safetensors");
    std::fs::write(&policy_path, &policy).unwrap();
    let seed: u64 = 0xDEC0_DE00_1234_5678;
    let protocol = TestProtocol {
        episodes: 16,
        steps: 50,
        seed,
    };

    let (addr, rt, _stop) = planner(&run);
    let want = evaluator_episodes(&run, &policy, &rt, &addr, 4, protocol);
    let successes = want.iter().filter(|e| e.success).count();
    assert!(
        successes > 0 && successes < want.len(),
        "the goal seeker reaches some goals and stalls behind obstacles at others: {successes}"
    );
    assert!(
        want.iter()
            .enumerate()
            .all(|(i, e)| e.seed == episode_seed(seed, i))
    );

    // the run's configuration, found beside the policy (RUN/config.toml), one or three environments
    let seed_flag = seed.to_string();
    let common = ["--seed", seed_flag.as_str(), "--episodes", "16"];
    let got = eval(&[&["--policy", path(&policy_path)], &common[..]].concat()).unwrap();
    assert_same(&episodes_of(&got), &want, "l2e eval against the evaluator");
    let rate = got["success_rate"].as_f64().unwrap();
    assert_eq!(rate, successes as f64 / 16.0);
    for key in [
        "success_rate_unsolved",
        "started_solved",
        "mean_plan_progress",
        "mean_box_displacement",
        "mean_final_distance",
        "mean_return",
    ] {
        assert!(got[key].is_number() || got[key].is_null(), "{key}: {got}");
    }
    assert!(got["mean_plan_progress"].as_f64().unwrap() > 0.0);
    let three = eval(
        &[
            &["--policy", path(&policy_path), "--envs", "3"],
            &common[..],
            &["--config", path(&config)],
        ]
        .concat(),
    )
    .unwrap();
    assert_same(&episodes_of(&three), &want, "three environments");

    // another configuration is another task: the published maze's 250 steps
    let longer = eval(
        &[
            &["--policy", path(&policy_path)],
            &common[..],
            &["--set", "env.episode_len=250"],
        ]
        .concat(),
    )
    .unwrap();
    let longer = episodes_of(&longer);
    assert!(longer.iter().zip(&want).all(|(l, w)| l.seed == w.seed));
    assert!(longer.iter().zip(&want).any(|(l, w)| l.steps != w.steps));
}

#[test]
fn l2e_eval_names_the_flag_a_bad_policy_evaluation_is_wrong_in() {
    let dir = tempfile::tempdir().unwrap();
    let policy = dir.path().join("p.safetensors");
    // a pushing policy (14 inputs) given the maze
    std::fs::write(&policy, synthetic_export(14, 3, &[8], -3.0, 1, 0).unwrap()).unwrap();
    let (code, err) = eval(&["--policy", path(&policy), "--scenario", "maze"]).unwrap_err();
    assert_eq!(code, Some(2));
    assert!(err.contains("--policy") && err.contains("42"), "{err}");
    let (code, err) = eval(&["--policy", path(&policy), "--controller", "plan"]).unwrap_err();
    assert_eq!(code, Some(2));
    assert!(err.contains("--controller"), "{err}");
    let (code, err) = eval(&["--policy", path(&dir.path().join("absent"))]).unwrap_err();
    assert_eq!(code, Some(2));
    assert!(err.contains("--policy"), "{err}");
    let (_, err) = eval(&["--set", "env.episode_len"]).unwrap_err();
    assert!(err.contains("--set"), "{err}");
    let (_, err) = eval(&["--episodes", "0"]).unwrap_err();
    assert!(err.contains("--episodes"), "{err}");

    // the pushing policy on pushing: every measure, per episode and averaged
    let report = eval(&["--policy", path(&policy), "--episodes", "3", "--steps", "5"]).unwrap();
    let eps = episodes_of(&report);
    assert_eq!(eps.len(), 3);
    assert!(eps.iter().all(|e| e.steps == 5 || e.success));
    let mean = eps.iter().map(|e| e.progress.final_distance).sum::<f64>() / 3.0;
    assert!((report["mean_final_distance"].as_f64().unwrap() - mean).abs() < 1e-12);
}
