//! The `l2e reward`, `l2e relabel` and `l2e bench` contracts, checked by running the real binary.

use serde_json::{Value, json};
use std::io::Write;
use std::process::{Command, Output, Stdio};

fn l2e(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_l2e"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("l2e starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn ok_json(args: &[&str], stdin: &str) -> Value {
    let out = l2e(args, stdin);
    assert!(
        out.status.success(),
        "l2e {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// The relaxed reward computed independently in f64 (reference section 2).
fn relaxed_f64(plan: &[Vec<f64>], g: &[f64], c: f64, w: f64, o: f64, push: bool) -> (f64, bool) {
    let last = plan.last().unwrap();
    let (a, b) = if push { (3, 5) } else { (0, 2) };
    let tol = if push { 0.1 } else { 0.05 };
    let dist: f64 = (a..b).map(|i| (g[i] - last[i]).powi(2)).sum::<f64>().sqrt();
    if dist < tol {
        return (1.0, true);
    }
    let mut best = (f64::INFINITY, 0usize);
    for (k, p) in plan.iter().enumerate() {
        let d: f64 = p
            .iter()
            .zip(g)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt();
        if d < best.0 {
            best = (d, k);
        }
    }
    let l = plan.len() as f64;
    (
        c * (-best.0 * best.0 / (2.0 * w * w)).exp() * (o + best.1 as f64 / l),
        false,
    )
}

#[test]
fn reward_matches_the_reference_formula_for_pushing() {
    let plan: Vec<Vec<f64>> = (0..50)
        .map(|k| {
            let s = k as f64 / 49.0;
            vec![-0.5 + 0.8 * s, 0.1, 0.14, -0.3 + 0.8 * s, 0.1, 0.65]
        })
        .collect();
    let achieved: Vec<Vec<f64>> = (0..40)
        .map(|t| {
            let s = t as f64 / 39.0;
            vec![
                -0.6 + s,
                0.3 * s,
                0.2,
                -0.35 + 0.85 * s,
                0.05 + 0.1 * s,
                0.65,
            ]
        })
        .collect();
    let out = ok_json(
        &["reward", "--input", "-"],
        &json!({"scenario": "push-basic", "plan": plan, "achieved": achieved}).to_string(),
    );
    let rewards = out["rewards"].as_array().unwrap();
    let success = out["success"].as_array().unwrap();
    assert_eq!(rewards.len(), 40);
    assert_eq!(success.len(), 40);
    let mut any_success = false;
    for (t, g) in achieved.iter().enumerate() {
        let (r, s) = relaxed_f64(&plan, g, 0.5, 0.5, 0.0, true);
        let got = rewards[t].as_f64().unwrap();
        assert!((got - r).abs() < 1e-5, "step {t}: {got} vs {r}");
        assert_eq!(success[t].as_bool().unwrap(), s, "step {t}");
        if s {
            assert_eq!(got, 1.0);
        } else {
            assert!(got < 1.0);
        }
        any_success |= s;
    }
    assert!(any_success, "the trajectory ends at the goal");
}

#[test]
fn reward_uses_the_maze_parameters() {
    let plan = json!([[0.1, 0.1], [0.3, 0.2], [0.5, 0.5], [0.8, 0.9]]);
    let achieved = vec![
        vec![0.12, 0.1],
        vec![0.31, 0.25],
        vec![0.6, 0.6],
        vec![0.79, 0.88],
    ];
    let out = ok_json(
        &["reward"],
        &json!({"scenario": "maze", "plan": plan, "achieved": achieved}).to_string(),
    );
    let planf: Vec<Vec<f64>> = serde_json::from_value(plan).unwrap();
    for (t, g) in achieved.iter().enumerate() {
        let (r, s) = relaxed_f64(&planf, g, 0.5, 0.05, 0.9, false);
        assert!(
            (out["rewards"][t].as_f64().unwrap() - r).abs() < 1e-5,
            "step {t}"
        );
        assert_eq!(out["success"][t].as_bool().unwrap(), s);
    }
    assert_eq!(out["success"][3], json!(true));
}

fn assert_rejected(args: &[&str], input: &str, field: &str) {
    let out = l2e(args, input);
    assert_eq!(out.status.code(), Some(2), "exit code for {input}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(field), "stderr {err:?} should name {field}");
    assert!(out.stdout.is_empty(), "nothing on stdout");
}

#[test]
fn malformed_reward_input_names_the_field_and_exits_2() {
    let r = ["reward", "--input", "-"];
    assert_rejected(
        &r,
        r#"{"scenario": "push-basic", "plan": [[0,0,0,0,0,0],[1,1,1,1,1,1]]}"#,
        "achieved",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "pushing", "plan": [[0,0],[1,1]], "achieved": []}"#,
        "scenario",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "maze", "plan": [[0,0],[1]], "achieved": []}"#,
        "plan[1]",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "maze", "plan": [[0,0],[1,"a"]], "achieved": []}"#,
        "plan[1][1]",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "maze", "plan": [[0,0],[1,1]], "achieved": [[0.5]]}"#,
        "achieved[0]",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "maze", "plan": [[0,0]], "achieved": []}"#,
        "at least 2",
    );
    assert_rejected(
        &r,
        r#"{"scenario": "maze", "plan": [[0,0],[1,1]], "achieved": [], "x": 1}"#,
        "x",
    );
    assert_rejected(&r, "not json", "invalid input");
    let out = l2e(&["reward", "--input", "/nonexistent/file.json"], "");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/file.json"));
}

fn maze_plan_through(points: &[[f64; 2]]) -> Value {
    json!(points)
}

#[test]
fn relabel_keeps_the_largest_distinct_returns() {
    let achieved = json!([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]);
    // c0 follows the trajectory exactly; c1 = c0 (same return); c2 is off a bit; c3 far away; c4 ends at the goal.
    let c0 = maze_plan_through(&[[0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.9, 0.9]]);
    let c2 = maze_plan_through(&[[0.1, 0.12], [0.2, 0.22], [0.3, 0.32], [0.9, 0.9]]);
    let c3 = maze_plan_through(&[[0.9, 0.1], [0.9, 0.2], [0.9, 0.3], [0.9, 0.4]]);
    let c4 = maze_plan_through(&[[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.31]]);
    let input = |n: usize| {
        json!({"scenario": "maze", "n": n, "achieved": achieved,
               "candidates": [c0, c0, c2, c3, c4]})
        .to_string()
    };
    let out = ok_json(&["relabel"], &input(3));
    let returns: Vec<f64> = serde_json::from_value(out["returns"].clone()).unwrap();
    assert_eq!(returns.len(), 5);
    assert_eq!(returns[0], returns[1]);
    assert!(
        returns[4] > returns[0],
        "reaching the goal counts 1: {returns:?}"
    );
    assert!(
        returns[0] > returns[2] && returns[2] > returns[3],
        "{returns:?}"
    );
    // The three largest distinct values: c4, c0 (first occurrence, not c1), c2.
    assert_eq!(out["kept"], json!([0, 2, 4]));
    // Five candidates, four distinct values: n = 5 falls back to the five largest (all).
    let out = ok_json(&["relabel"], &input(5));
    assert_eq!(out["kept"], json!([0, 1, 2, 3, 4]));
    // n = 4 takes the four distinct values.
    let out = ok_json(&["relabel"], &input(4));
    assert_eq!(out["kept"], json!([0, 2, 3, 4]));
}

#[test]
fn malformed_relabel_input_names_the_field_and_exits_2() {
    let r = ["relabel"];
    let plan = "[[0.1,0.1],[0.2,0.2]]";
    assert_rejected(
        &r,
        &format!(r#"{{"scenario":"maze","n":0,"achieved":[[0.1,0.1]],"candidates":[{plan}]}}"#),
        "n",
    );
    assert_rejected(
        &r,
        &format!(r#"{{"scenario":"maze","n":-1,"achieved":[[0.1,0.1]],"candidates":[{plan}]}}"#),
        "n",
    );
    assert_rejected(
        &r,
        r#"{"scenario":"maze","n":1,"achieved":[[0.1,0.1]],"candidates":[]}"#,
        "candidates",
    );
    assert_rejected(
        &r,
        &format!(
            r#"{{"scenario":"maze","n":1,"achieved":[[0.1,0.1]],"candidates":[{plan},[[0.1,0.1],[0.2,0.2],[0.3,0.3]]]}}"#
        ),
        "candidates[1]",
    );
    assert_rejected(
        &r,
        &format!(r#"{{"scenario":"maze","n":1,"achieved":[[0.1]],"candidates":[{plan}]}}"#),
        "achieved[0]",
    );
    assert_rejected(
        &r,
        &format!(r#"{{"scenario":"maze","n":1,"candidates":[{plan}]}}"#),
        "achieved",
    );
}

#[test]
fn bench_json_has_the_contract_keys() {
    // the portable kernel runs on every CPU; the flag makes the run time it
    let out = ok_json(
        &["bench", "--json", "--quick", "--relabel-kernel", "portable"],
        "",
    );
    assert_eq!(out["relabel_kernel"], "portable");
    for key in [
        "relabel_bias_100_1000_ms",
        "push_env_steps_per_s",
        "maze_env_steps_per_s",
        "sac_updates_per_s_paper_nets",
        "weights_shm_latency_us",
        "weights_grpc_latency_ms",
        "actor_push_steps_per_s",
        "actor_maze_steps_per_s",
    ] {
        let v = out[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing in {out}"));
        assert!(v.is_finite() && v > 0.0, "{key} = {v}");
    }
}

#[test]
fn an_unknown_relabel_kernel_exits_2_naming_the_flag() {
    let o = l2e(&["bench", "--relabel-kernel", "avx1024"], "");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--relabel-kernel") && err.contains("avx1024"),
        "{err}"
    );
}

#[test]
fn plan_local_returns_plans_in_order_with_encodings() {
    let input = json!([
        {"scenario": "push-basic", "finger": [0.0, 0.0], "box": [0.5, -0.4], "goal": [-0.8, 0.9],
         "length": 50, "keyframes": 0, "seed": 0},
        {"scenario": "maze", "start": [0.1, 0.1], "goal": [0.9, 0.9],
         "obstacles": [[0.4, 0.0, 0.5, 0.6]], "length": 20, "seed": 3},
        {"scenario": "push-obstacle", "finger": [0.0, 1.0], "box": [0.5, -0.6], "goal": [-0.5, 1.0],
         "seed": 1}
    ]);
    let out = ok_json(&["plan", "--local", "--input", "-"], &input.to_string());
    let plans = out.as_array().unwrap();
    assert_eq!(plans.len(), 3);
    let push: Vec<Vec<f64>> = serde_json::from_value(plans[0]["plan"].clone()).unwrap();
    assert_eq!(push.len(), 50);
    assert!(push.iter().all(|s| s.len() == 6));
    let close = |a: f64, b: f64| (a - b).abs() < 1e-5;
    assert!(
        close(push[0][0], 0.0) && close(push[0][2], 0.14),
        "finger start {:?}",
        push[0]
    );
    assert!(close(push[0][3], 0.5) && close(push[0][4], -0.4) && close(push[0][5], 0.65));
    let last = push.last().unwrap();
    assert!(
        close(last[3], -0.8) && close(last[4], 0.9),
        "box ends at the goal: {last:?}"
    );
    let enc: Vec<f64> = serde_json::from_value(plans[0]["encoding"].clone()).unwrap();
    assert_eq!(enc.len(), 4);
    assert!(close(enc[0], 0.5) && close(enc[1], -0.4) && close(enc[2], -0.8) && close(enc[3], 0.9));

    let maze: Vec<Vec<f64>> = serde_json::from_value(plans[1]["plan"].clone()).unwrap();
    assert_eq!(maze.len(), 20);
    assert!(close(maze[0][0], 0.1) && close(maze[0][1], 0.1));
    assert!(close(maze[19][0], 0.9) && close(maze[19][1], 0.9));
    assert!(
        maze.iter()
            .all(|p| !(p[0] >= 0.4 && p[0] <= 0.5 && p[1] <= 0.6)),
        "avoids the wall"
    );
    assert_eq!(
        plans[1]["encoding"].as_array().unwrap().len(),
        40,
        "maze: the flattened plan"
    );

    let obstacle: Vec<Vec<f64>> = serde_json::from_value(plans[2]["plan"].clone()).unwrap();
    assert_eq!(obstacle.len(), 100);
    assert_eq!(
        plans[2]["encoding"].as_array().unwrap().len(),
        6,
        "box start, goal, keyframe"
    );

    // The same input gives the same plans.
    assert_eq!(ok_json(&["plan", "--local"], &input.to_string()), out);
}

#[test]
fn malformed_plan_input_names_the_field_and_exits_2() {
    let p = ["plan", "--local"];
    assert_rejected(
        &p,
        r#"[{"scenario": "push-basic", "box": [0.5, 0.5], "goal": [0, 0]}]"#,
        "finger",
    );
    assert_rejected(
        &p,
        r#"[{"scenario": "push-basic", "finger": [0, 0], "box": [2.5, 0.5], "goal": [0, 0]}]"#,
        "box",
    );
    assert_rejected(
        &p,
        r#"[{"scenario": "maze", "start": [0.1, 0.1], "goal": [1.5, 0.9]}]"#,
        "goal",
    );
    assert_rejected(
        &p,
        r#"[{"scenario": "maze", "start": [0.45, 0.3], "goal": [0.9, 0.9], "obstacles": [[0.4, 0.0, 0.5, 0.6]]}]"#,
        "start",
    );
    assert_rejected(
        &p,
        r#"[{"scenario": "maze", "start": [0.1, 0.1], "goal": [0.9, 0.9], "length": 1}]"#,
        "length",
    );
    assert_rejected(
        &p,
        r#"[{"scenario": "cube", "goal": [0.9, 0.9]}]"#,
        "scenario",
    );
    assert_rejected(&p, r#"{"scenario": "maze"}"#, "invalid input");
}

#[test]
fn plan_execution_shows_the_premise_of_the_paper() {
    let eval = |noise: &str| {
        ok_json(
            &[
                "eval",
                "--controller",
                "plan",
                "--scenario",
                "push-basic",
                "--episodes",
                "20",
                "--steps",
                "250",
                "--noise",
                noise,
                "--seed",
                "7",
            ],
            "",
        )
    };
    let clean = eval("0");
    let noisy = eval("0.1");
    let rate = |v: &Value| v["success_rate"].as_f64().unwrap();
    assert!(
        rate(&clean) > 0.5,
        "without noise most executions reach the goal: {clean}"
    );
    assert!(
        rate(&noisy) < 0.5,
        "with the basic task's drift most fail: {noisy}"
    );
    assert!(
        clean["mean_final_reward"].as_f64().unwrap() > noisy["mean_final_reward"].as_f64().unwrap()
    );
    let out = l2e(&["eval", "--controller", "magic"], "");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--controller"));
}

#[test]
fn maze_plan_execution_redraws_episodes_without_a_path() {
    // Seed 0 with 30 episodes meets mazes where RRT* finds no path: they are redrawn, not fatal.
    let out = ok_json(
        &[
            "eval",
            "--scenario",
            "maze",
            "--episodes",
            "30",
            "--seed",
            "0",
        ],
        "",
    );
    assert_eq!(out["episodes"], json!(30));
    assert!(out["success_rate"].as_f64().unwrap() > 0.5, "{out}");
}

/// A real gRPC server (planner or replay shard) on 127.0.0.1:0 in this test
/// process, on its own runtime thread; dropped, it shuts down.
struct Server {
    addr: std::net::SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

type Stop = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send>>;

impl Server {
    fn start<F, Fut>(serve: F) -> Server
    where
        F: FnOnce(tokio::net::TcpListener, Stop) -> Fut + Send + 'static,
        Fut: std::future::Future<Output = ()>,
    {
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                addr_tx.send(listener.local_addr().unwrap()).unwrap();
                serve(
                    listener,
                    Box::pin(async {
                        let _ = stopped.await;
                    }),
                )
                .await;
            });
        });
        Server {
            addr: addr_rx.recv().unwrap(),
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    fn planner() -> Server {
        Server::start(|listener, stop| async move {
            let config = l2e_planner::PlannerConfig::new(l2e_core::config::RunConfig::default_for(
                l2e_core::Scenario::PushBasic,
            ));
            l2e_planner::run(config, listener, stop).await.unwrap();
        })
    }

    fn replay(run: l2e_core::config::RunConfig) -> Server {
        Server::start(|listener, stop| async move {
            let config = l2e_replay::ShardConfig::new(run, 0);
            l2e_replay::run(config, listener, stop).await.unwrap();
        })
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.stop.take().unwrap().send(());
        let _ = self.thread.take().unwrap().join();
    }
}

#[test]
fn plan_endpoint_asks_a_running_planner() {
    let planner = Server::planner();
    let addr = planner.addr.to_string();
    let input = json!([
        {"scenario": "push-basic", "finger": [0.0, 0.0], "box": [0.5, -0.4], "goal": [-0.8, 0.9], "seed": 4},
        {"scenario": "maze", "start": [0.1, 0.1], "goal": [0.9, 0.9], "obstacles": [[0.4, 0.0, 0.5, 0.6]], "seed": 3}
    ])
    .to_string();
    let remote = ok_json(&["plan", "--endpoint", &addr, "--input", "-"], &input);
    let local = ok_json(&["plan", "--local"], &input);
    assert_eq!(
        remote, local,
        "the service plans exactly what --local plans"
    );
    assert_eq!(remote[0]["plan"].as_array().unwrap().len(), 50);
    // A bad problem is refused by the server with the field named; the server keeps serving.
    assert_rejected(
        &["plan", "--endpoint", &addr],
        r#"[{"scenario": "push-basic", "finger": [0, 0], "box": [0.5, 0.5], "goal": [0, 0], "length": 1}]"#,
        "length",
    );
    assert_eq!(ok_json(&["plan", "--endpoint", &addr], &input), remote);
    // No planner there: a failure, not an input error.
    drop(planner);
    let out = l2e(&["plan", "--endpoint", &addr], &input);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn load_then_status_reports_what_the_shard_stored() {
    let mut run = l2e_core::config::RunConfig::default_for(l2e_core::Scenario::Maze);
    run.apply_override("replay.rate_limiter", "false").unwrap();
    run.apply_override("replay.strategy", "bias").unwrap();
    run.apply_override("replay.n", "3").unwrap();
    run.apply_override("replay.m", "10").unwrap();
    let shard = Server::replay(run);
    let planner = Server::planner();
    let (r, p) = (shard.addr.to_string(), planner.addr.to_string());
    let load = ok_json(
        &[
            "load",
            "--replay",
            &r,
            "--episodes",
            "12",
            "--actors",
            "3",
            "--scenario",
            "maze",
            "--json",
        ],
        "",
    );
    assert_eq!(load["acked"], json!(12), "{load}");
    assert_eq!(load["rejected"], json!(0));
    assert!(load["episodes_per_s"].as_f64().unwrap() > 0.0);

    let rows = ok_json(
        &["status", "--endpoint", &r, "--endpoint", &p, "--json"],
        "",
    );
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let shard_row = &rows[0];
    assert_eq!(shard_row["role"], json!("replay"));
    assert_eq!(shard_row["address"], json!(r));
    assert_eq!(shard_row["health"], json!("SERVING"));
    assert_eq!(shard_row["episodes"], json!(12));
    assert_eq!(shard_row["transitions"], json!(12 * 250));
    // An episode's own plan joins the pool before it is relabelled (as
    // published), so even the first one keeps 3 copies.
    assert_eq!(shard_row["relabelled"], json!(12 * 3 * 250), "{shard_row}");
    assert_eq!(rows[1]["role"], json!("planner"));

    // The table form names both services; a dead endpoint makes the command fail.
    let out = l2e(
        &["status", "--endpoint", &r, "--endpoint", "127.0.0.1:1"],
        "",
    );
    assert_eq!(out.status.code(), Some(1));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("replay") && table.contains("UNREACHABLE"),
        "{table}"
    );
}
