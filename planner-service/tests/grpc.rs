//! End-to-end tests of the real `l2e-planner` binary on port 0: mixed batches, determinism, health, reflection, rejected requests, status and SIGTERM.

use l2e_proto::v1 as pb;
use l2e_proto::v1::plan_problem::Problem;
use l2e_proto::v1::planner_client::PlannerClient;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tonic::Code;
use tonic::transport::Channel;

/// The running binary; killed when dropped.
struct Server {
    child: Child,
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    fn start() -> Server {
        Server::start_with(&[])
    }

    fn start_with(extra: &[&str]) -> Server {
        Server::start_env(extra, &[])
    }

    /// Started with `extra` flags and `env` variables (the `L2E_*` of the test
    /// process itself are removed, so that only these apply).
    fn start_env(extra: &[&str], env: &[(&str, &str)]) -> Server {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_l2e-planner"));
        for (k, _) in std::env::vars().filter(|(k, _)| k.starts_with("L2E_")) {
            cmd.env_remove(k);
        }
        let mut child = cmd
            .envs(env.iter().copied())
            .args(["--listen", "127.0.0.1:0", "--log-format", "json"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start l2e-planner");
        let addr = l2e_tests::listening_addr(&mut child);
        Server { child, addr }
    }

    fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    async fn client(&self) -> PlannerClient<Channel> {
        PlannerClient::connect(self.url())
            .await
            .expect("connect")
            .max_decoding_message_size(64 << 20)
    }
}

fn push(scenario: pb::Scenario, b: [f32; 2], g: [f32; 2], seed: u64) -> pb::PlanProblem {
    pb::PlanProblem {
        scenario: scenario as i32,
        problem: Some(Problem::Push(pb::PushProblem {
            finger_x: 0.0,
            finger_y: 0.0,
            finger_z: 0.14,
            box_x: b[0],
            box_y: b[1],
            box_z: 0.65,
            goal_x: g[0],
            goal_y: g[1],
        })),
        length: 0,
        intermediate_keyframes: 0,
        seed,
    }
}

fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> pb::Rect {
    pb::Rect { x0, y0, x1, y1 }
}

fn maze(s: [f32; 2], g: [f32; 2], obstacles: Vec<pb::Rect>, seed: u64) -> pb::PlanProblem {
    pb::PlanProblem {
        scenario: pb::Scenario::Maze as i32,
        problem: Some(Problem::Maze(pb::MazeProblem {
            start_x: s[0],
            start_y: s[1],
            goal_x: g[0],
            goal_y: g[1],
            obstacles,
        })),
        length: 0,
        intermediate_keyframes: 0,
        seed,
    }
}

fn obstacles() -> Vec<pb::Rect> {
    vec![
        rect(0.4, 0.0, 0.5, 0.6),
        rect(0.6, 0.7, 0.8, 0.8),
        rect(0.1, 0.7, 0.2, 0.9),
    ]
}

/// A goal walled in on all four sides.
fn enclosed() -> Vec<pb::Rect> {
    vec![
        rect(0.6, 0.6, 1.0, 0.65),
        rect(0.6, 0.95, 1.0, 1.0),
        rect(0.6, 0.6, 0.65, 1.0),
        rect(0.95, 0.6, 1.0, 1.0),
    ]
}

fn plan_of(r: &pb::PlanResult) -> &pb::Plan {
    match &r.result {
        Some(pb::plan_result::Result::Plan(p)) => p,
        other => panic!("expected a plan, got {other:?}"),
    }
}

fn assert_close(a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() < 1e-6, "{a:?} != {b:?}");
    }
}

#[tokio::test]
async fn mixed_batch_is_planned_in_order_and_deterministically() {
    let server = Server::start();
    let mut client = server.client().await;
    let problems = vec![
        push(pb::Scenario::PushBasic, [0.5, -0.3], [-0.7, 0.4], 1),
        maze([0.1, 0.1], [0.9, 0.9], obstacles(), 2),
        push(pb::Scenario::PushObstacle, [0.6, -0.6], [-0.5, 1.0], 3),
        maze([0.1, 0.1], [0.8, 0.8], enclosed(), 4),
        push(pb::Scenario::PushObstacle, [-1.0, 1.0], [1.0, -1.0], 5),
        push(pb::Scenario::PushBasic, [-1.2, 0.9], [1.1, 1.2], 6),
        maze([0.9, 0.2], [0.2, 0.5], obstacles(), 7),
    ];
    let request = pb::PlanBatchRequest {
        problems: problems.clone(),
    };
    let results = client
        .plan_batch(request.clone())
        .await
        .expect("batch")
        .into_inner()
        .results;
    assert_eq!(results.len(), problems.len());
    for (i, (p, r)) in problems.iter().zip(&results).enumerate() {
        match (&p.problem, p.scenario()) {
            (_, pb::Scenario::Maze) if i == 3 => match &r.result {
                Some(pb::plan_result::Result::Error(e)) => {
                    assert!(e.contains("draw a new episode"), "{e}")
                }
                other => panic!("enclosed goal: expected an error, got {other:?}"),
            },
            (Some(Problem::Push(q)), scenario) => {
                let plan = plan_of(r);
                let (l, kf) = if scenario == pb::Scenario::PushBasic {
                    (50, 3)
                } else {
                    (100, 4)
                };
                assert_eq!((plan.length, plan.dim), (l, 6), "problem {i}");
                assert_eq!(plan.states.len(), l as usize * 6);
                let start = [
                    q.finger_x, q.finger_y, q.finger_z, q.box_x, q.box_y, q.box_z,
                ];
                assert_close(&plan.states[..6], &start);
                let last = plan.state(l as usize - 1).unwrap();
                assert_close(&last[3..5], &[q.goal_x, q.goal_y]);
                assert_eq!(plan.keyframes.len(), 2 * kf, "problem {i}");
                assert_close(&plan.keyframes[..2], &[q.box_x, q.box_y]);
                // Analytical encoding: box start, box goal, intermediate keyframes.
                let mut want = vec![q.box_x, q.box_y, q.goal_x, q.goal_y];
                want.extend_from_slice(&plan.keyframes[2..2 * kf - 4]);
                assert_eq!(plan.encoding, want, "problem {i}");
            }
            (Some(Problem::Maze(q)), _) => {
                let plan = plan_of(r);
                assert_eq!((plan.length, plan.dim), (20, 2), "problem {i}");
                assert_eq!(&plan.states[..2], &[q.start_x, q.start_y]);
                assert_eq!(&plan.states[38..], &[q.goal_x, q.goal_y]);
                assert_eq!(
                    plan.encoding, plan.states,
                    "maze: no encoding, the whole plan"
                );
                assert!(plan.keyframes.is_empty());
            }
            other => panic!("unexpected problem {other:?}"),
        }
    }
    // Same request, same plans.
    let again = client
        .plan_batch(request)
        .await
        .unwrap()
        .into_inner()
        .results;
    assert_eq!(again, results);
    // A single Plan call with the same problem and seed gives the same plan.
    let one = client
        .plan(pb::PlanRequest {
            problem: Some(problems[2].clone()),
        })
        .await
        .unwrap()
        .into_inner()
        .plan
        .unwrap();
    assert_eq!(&one, plan_of(&results[2]));
    // Without a path the single call fails with FAILED_PRECONDITION.
    let e = client
        .plan(pb::PlanRequest {
            problem: Some(problems[3].clone()),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition, "{e:?}");
    assert!(
        e.message().contains("draw a new episode"),
        "{}",
        e.message()
    );
}

#[tokio::test]
async fn health_and_reflection() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

    let server = Server::start();
    let channel = Channel::from_shared(server.url())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = HealthClient::new(channel.clone());
    for service in ["l2e.v1.Planner", ""] {
        let status = health
            .check(HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        assert_eq!(status, ServingStatus::Serving as i32, "service {service:?}");
    }
    let mut reflection = ServerReflectionClient::new(channel);
    let request = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut responses = reflection
        .server_reflection_info(tokio_stream::iter([request]))
        .await
        .unwrap()
        .into_inner();
    let response = responses.message().await.unwrap().expect("one response");
    let Some(MessageResponse::ListServicesResponse(list)) = response.message_response else {
        panic!("unexpected reflection response {response:?}");
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    assert!(names.iter().any(|n| n == "l2e.v1.Planner"), "{names:?}");
    assert!(
        names.iter().any(|n| n == "grpc.health.v1.Health"),
        "{names:?}"
    );
    assert!(
        !names.iter().any(|n| n == "l2e.v1.Replay"),
        "only served services: {names:?}"
    );
}

#[tokio::test]
async fn bad_requests_are_rejected_naming_the_field() {
    let server = Server::start();
    let mut client = server.client().await;
    let good = push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, -0.5], 0);
    let with_push = |f: fn(&mut pb::PushProblem)| {
        let mut p = good.clone();
        if let Some(Problem::Push(q)) = &mut p.problem {
            f(q);
        }
        p
    };
    let mut short = good.clone();
    short.length = 1;
    let mut unknown = good.clone();
    unknown.scenario = 42;
    let mut unspecified = good.clone();
    unspecified.scenario = 0;
    let cases: Vec<(pb::PlanProblem, &str)> = vec![
        (
            with_push(|q| q.finger_x = f32::NAN),
            "problems[1].push.finger_x: not a finite number",
        ),
        (
            with_push(|q| q.box_y = f32::INFINITY),
            "problems[1].push.box_y: not a finite number",
        ),
        (
            with_push(|q| q.finger_y = 1.8),
            "problems[1].push.finger_y: 1.8 is off the table",
        ),
        (
            with_push(|q| q.goal_x = -1.6),
            "problems[1].push.goal_x: -1.6 is off the table",
        ),
        (
            with_push(|q| q.finger_z = 0.05),
            "problems[1].push.finger_z:",
        ),
        (short, "problems[1].length: must be >= 2"),
        (unknown, "problems[1].scenario: unknown value 42"),
        (unspecified, "problems[1].scenario: unspecified"),
        (
            maze([0.45, 0.3], [0.9, 0.9], obstacles(), 0),
            "problems[1].maze.start: (0.45, 0.3) is inside obstacle 0",
        ),
        (
            push(pb::Scenario::PushObstacle, [0.0, 0.0], [1.0, 1.0], 0),
            "problems[1].push.box: the box keeps",
        ),
    ];
    for (bad, want) in cases {
        let e = client
            .plan_batch(pb::PlanBatchRequest {
                problems: vec![good.clone(), bad],
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{want}: {e:?}");
        assert!(
            e.message().starts_with(want),
            "{:?} does not start with {want:?}",
            e.message()
        );
    }
    let e = client
        .plan_batch(pb::PlanBatchRequest {
            problems: vec![good.clone(); 257],
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::ResourceExhausted);
    assert_eq!(
        e.message(),
        "problems: a batch of 257 problems is too large (limit --max-batch: 256)"
    );
    let e = client
        .plan(pb::PlanRequest {
            problem: Some(with_push(|q| q.finger_x = f32::NAN)),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(e.message(), "problem.push.finger_x: not a finite number");
    let e = client
        .plan(pb::PlanRequest { problem: None })
        .await
        .unwrap_err();
    assert_eq!(
        (e.code(), e.message()),
        (Code::InvalidArgument, "problem: missing")
    );

    // Still serving.
    let results = client
        .plan_batch(pb::PlanBatchRequest {
            problems: vec![good.clone(); 3],
        })
        .await
        .unwrap()
        .into_inner()
        .results;
    assert_eq!(results.len(), 3);
    assert_eq!(plan_of(&results[0]).length, 50);

    let status = client
        .status(pb::StatusRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(status.role(), pb::Role::Planner);
    assert_eq!(status.version, env!("CARGO_PKG_VERSION"));
    assert_eq!(status.config_digest.len(), 16);
    assert!(status.uptime_seconds > 0.0);
    assert_eq!(status.counters["invalid_requests"], 13.0);
    let Some(pb::status::Detail::Planner(p)) = status.detail else {
        panic!("no planner detail");
    };
    assert_eq!(p.requests, 14);
    assert_eq!(p.plans_served, 3);
    assert_eq!(p.failures, 0);
    assert!(
        p.plan_p50_ms > 0.0 && p.plan_p99_ms >= p.plan_p50_ms,
        "{p:?}"
    );
    let h = &status.latency_histograms[l2e_runtime::latency::PLAN];
    assert_eq!(h.count, p.plans_served + p.failures, "{h:?}");
    assert_eq!(h.cumulative_counts.last(), Some(&h.count));

    // /metrics over the planner's Status: the latency histogram in seconds,
    // in a text that Prometheus' promtool passes
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let metrics = listener.local_addr().unwrap();
    let source = l2e_runtime::metrics::GrpcStatus::new(
        pb::Role::Planner,
        &server.addr,
        &l2e_runtime::client::ClientSecurity::default(),
    )
    .unwrap();
    l2e_runtime::metrics::spawn(listener, source, None);
    let body = scrape(metrics).await;
    let base = r#"role="planner",instance="planner""#;
    let series = format!("l2e_planner_plan_seconds_count{{{base}}} ");
    let count = body
        .lines()
        .find_map(|l| l.strip_prefix(&series))
        .unwrap_or_else(|| panic!("no {series} in\n{body}"));
    assert_eq!(count.parse::<u64>().unwrap(), h.count);
    assert!(body.contains("# TYPE l2e_planner_plan_seconds histogram"));
    l2e_tests::promtool_check(&body).unwrap();
}

/// The body of `GET /metrics` at `addr`.
async fn scrape(addr: std::net::SocketAddr) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    assert!(out.starts_with("HTTP/1.1 200"), "{out}");
    out.split_once("\r\n\r\n").unwrap().1.to_owned()
}

#[cfg(unix)]
fn sigterm(child: &Child) {
    let pid = child.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
}

#[cfg(unix)]
#[test]
fn a_client_that_never_answers_does_not_hold_up_shutdown() {
    let mut server = Server::start_with(&["--drain-timeout-s", "0.5"]);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    // Connect and plan once; then the client's runtime is no longer driven,
    // so it cannot answer the server's GOAWAY.
    let client = rt.block_on(async {
        let mut client = server.client().await;
        let problem = push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, -0.5], 0);
        client
            .plan(pb::PlanRequest {
                problem: Some(problem),
            })
            .await
            .unwrap();
        client
    });
    sigterm(&server.child);
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = server.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "no exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    assert!(
        t0.elapsed() >= Duration::from_millis(400),
        "exited before the drain timeout"
    );
    drop(client);
}

#[cfg(unix)]
#[tokio::test]
async fn sigterm_shuts_down_gracefully() {
    let mut server = Server::start();
    let mut client = server.client().await;
    let r = client
        .plan(pb::PlanRequest {
            problem: Some(push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, -0.5], 0)),
        })
        .await;
    assert!(r.is_ok());
    sigterm(&server.child);
    let t0 = Instant::now();
    // Wait without blocking the runtime, so the client can answer the
    // server's GOAWAY and let the connection drain.
    let status = loop {
        if let Some(status) = server.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "no exit after SIGTERM"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(status.success(), "{status:?}");
}

#[tokio::test]
async fn a_response_past_the_size_bound_is_refused_before_any_planning() {
    let server = Server::start_with(&["--max-response-bytes", "100000"]);
    let mut client = server.client().await;
    let long = |seed| pb::PlanProblem {
        length: 2000,
        ..maze([0.1, 0.1], [0.9, 0.9], obstacles(), seed)
    };
    // one long plan fits, four do not (each up to 8 * 2000 * 2 + 256 bytes)
    let one = client
        .plan_batch(pb::PlanBatchRequest {
            problems: vec![long(1)],
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(plan_of(&one.results[0]).length, 2000);
    let e = client
        .plan_batch(pb::PlanBatchRequest {
            problems: (0..4).map(long).collect(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("--max-response-bytes"), "{e:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_single_plan_is_answered_while_another_clients_large_batch_runs() {
    // one worker: the batch and the single plan compete for it
    let server = Server::start_with(&["--workers", "1"]);
    let mut batch_client = server.client().await;
    let mut single_client = server.client().await;
    let unsolvable: Vec<pb::PlanProblem> = (0..256)
        .map(|s| maze([0.1, 0.1], [0.8, 0.8], enclosed(), s))
        .collect();
    let order = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let o = order.clone();
    let batch = tokio::spawn(async move {
        let r = batch_client
            .plan_batch(pb::PlanBatchRequest {
                problems: unsolvable,
            })
            .await
            .unwrap()
            .into_inner();
        o.lock().unwrap().push("batch");
        r
    });
    // the batch is under way (its first chunks are planned) before the single plan is asked
    tokio::time::sleep(Duration::from_millis(100)).await;
    let single = single_client
        .plan(pb::PlanRequest {
            problem: Some(maze([0.1, 0.1], [0.9, 0.9], obstacles(), 7)),
        })
        .await
        .unwrap()
        .into_inner();
    order.lock().unwrap().push("single");
    assert!(single.plan.is_some());
    let batch = batch.await.unwrap();
    assert_eq!(batch.results.len(), 256);
    assert!(
        batch
            .results
            .iter()
            .all(|r| matches!(r.result, Some(pb::plan_result::Result::Error(_))))
    );
    assert_eq!(
        *order.lock().unwrap(),
        ["single", "batch"],
        "the single plan waited for the whole batch"
    );
}

#[test]
fn python_reflection_v1alpha_client_lists_the_services() {
    let server = Server::start();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap();
    let tools = Command::new("bash")
        .arg(repo.join("scripts/py-tools.sh"))
        .output()
        .unwrap();
    assert!(
        tools.status.success(),
        "{}",
        String::from_utf8_lossy(&tools.stderr)
    );
    let bin = String::from_utf8(tools.stdout).unwrap();
    let python = std::path::Path::new(bin.lines().last().unwrap().trim()).join("python");
    let script = r#"
import sys, grpc
from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc
stub = reflection_pb2_grpc.ServerReflectionStub(grpc.insecure_channel(sys.argv[1]))
for r in stub.ServerReflectionInfo(iter([reflection_pb2.ServerReflectionRequest(list_services="")]), timeout=20):
    print("\n".join(s.name for s in r.list_services_response.service))
    break
"#;
    let out = Command::new(python)
        .args(["-c", script, &server.addr])
        .output()
        .unwrap();
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["l2e.v1.Planner", "grpc.health.v1.Health"] {
        assert!(
            listed.lines().any(|l| l == name),
            "{name} not listed: {listed}"
        );
    }
}

#[test]
fn a_bad_bound_is_refused_at_start_naming_the_flag() {
    for (flag, value) in [
        ("--max-response-bytes", "10"),
        ("--max-batch", "0"),
        ("--workers", "0"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_l2e-planner"))
            .args(["--listen", "127.0.0.1:0", flag, value])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{flag}: {err}");
        assert!(out.stdout.is_empty(), "{flag}: it started listening");
    }
}

/// The length of the plan the planner gives a push problem asking for the default.
async fn default_length(server: &Server) -> u32 {
    let problem = push(pb::Scenario::PushBasic, [0.5, 0.5], [-0.5, -0.5], 0);
    let plan = server
        .client()
        .await
        .plan(pb::PlanRequest {
            problem: Some(problem),
        })
        .await
        .unwrap()
        .into_inner()
        .plan
        .unwrap();
    plan.length
}

#[tokio::test]
async fn set_flags_and_l2e_variables_configure_the_planner_as_every_service() {
    let published = default_length(&Server::start()).await;
    let by_env = Server::start_env(&[], &[("L2E_PLAN_LENGTH", "9")]);
    assert_eq!(default_length(&by_env).await, 9);
    let by_flag = Server::start_env(&["--set", "plan.length=12"], &[]);
    assert_eq!(default_length(&by_flag).await, 12);
    // the flag is applied after the variable
    let both = Server::start_env(&["--set", "plan.length=12"], &[("L2E_PLAN_LENGTH", "9")]);
    assert_eq!(default_length(&both).await, 12);
    assert_ne!(published, 12);
    // a bad override is named, exit 2, nothing listens
    for (flags, env) in [
        (vec!["--set", "plan.length=long"], vec![]),
        (vec![], vec![("L2E_PLAN_LENGTH", "long")]),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_l2e-planner"))
            .args(["--listen", "127.0.0.1:0"])
            .args(&flags)
            .envs(env)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("plan.length"), "{err}");
        assert!(out.stdout.is_empty(), "it started listening");
    }
}
