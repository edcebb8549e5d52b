//! `l2e status`: one row per service (role, address, health, version, key counters), as a table or JSON.

use anyhow::Result;
use l2e_proto::v1 as pb;
use l2e_runtime::client::{self, AuthChannel, ClientSecurity};
use std::time::Duration;

/// Flags of `l2e status`.
#[derive(clap::Args)]
pub struct StatusArgs {
    /// A service address (host:port or http://host:port); repeat for several.
    #[arg(long = "endpoint", required_unless_present = "run_dir")]
    endpoints: Vec<String>,
    /// A run directory of `l2e up`: every service of that local cluster.
    #[arg(long)]
    run_dir: Option<std::path::PathBuf>,
    /// Print a JSON array with one object per service.
    #[arg(long)]
    json: bool,
    /// Seconds to wait for each service.
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
    /// File holding the services' shared token (default: the L2E_TOKEN
    /// environment variable; neither: no token is sent).
    #[arg(long, value_name = "FILE")]
    token_file: Option<std::path::PathBuf>,
    /// PEM CA bundle (or self-signed certificate) of the services: TLS on.
    #[arg(long, value_name = "FILE")]
    tls_ca: Option<std::path::PathBuf>,
    /// Name the services' certificates must be valid for (default: each
    /// endpoint's host).
    #[arg(long, value_name = "NAME", requires = "tls_ca")]
    tls_domain: Option<String>,
}

/// Queries every endpoint and prints the rows; exits non-zero when one is unreachable.
pub fn run(args: &StatusArgs) -> Result<bool> {
    let timeout = Duration::from_secs_f64(args.timeout_s.max(0.1));
    let security = ClientSecurity::load(
        args.token_file.as_deref(),
        args.tls_ca.as_deref(),
        args.tls_domain.clone(),
    )?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let mut endpoints = Vec::new();
    if let Some(dir) = &args.run_dir {
        let services = super::up::rundir::read_services(dir)?;
        endpoints.extend(services.services.into_iter().map(|s| s.address));
    }
    endpoints.extend(args.endpoints.iter().cloned());
    let rows: Vec<serde_json::Value> = rt.block_on(async {
        let mut rows = Vec::with_capacity(endpoints.len());
        for e in &endpoints {
            rows.push(query_with(e, timeout, &security).await);
        }
        rows
    });
    let all_up = rows.iter().all(|r| r["health"] == "SERVING");
    if args.json {
        println!("{}", serde_json::Value::Array(rows));
    } else {
        print_table(&rows);
    }
    Ok(all_up)
}

/// One service's row: its Status (from whichever l2e.v1 service answers there) and its gRPC health.
pub(crate) async fn query(endpoint: &str, timeout: Duration) -> serde_json::Value {
    query_with(endpoint, timeout, &ClientSecurity::plain()).await
}

/// [`query`] with TLS and the token of `security`.
pub(crate) async fn query_with(
    endpoint: &str,
    timeout: Duration,
    security: &ClientSecurity,
) -> serde_json::Value {
    let unreachable = |why: String| serde_json::json!({"role": "unknown", "address": endpoint, "health": "UNREACHABLE", "error": why});
    let settings = client::Settings {
        connect_timeout: timeout,
        call_timeout: Some(timeout),
        ..client::Settings::default()
    };
    let channel = match client::connect_authed_with(endpoint, security, &settings).await {
        Ok(c) => c,
        Err(e) => return unreachable(l2e_runtime::security::error_chain(&e)),
    };
    let status = match fetch_status(channel.clone()).await {
        Ok(s) => s,
        Err(e) => return unreachable(e),
    };
    let health = health(channel).await;
    row(endpoint, &status, &health)
}

/// Asks the services in turn; the first that implements Status answers.
async fn fetch_status(channel: AuthChannel) -> Result<pb::Status, String> {
    let req = || pb::StatusRequest::default();
    macro_rules! ask {
        ($client:ty) => {
            match <$client>::new(channel.clone()).status(req()).await {
                Ok(r) => return Ok(r.into_inner()),
                Err(s) if s.code() == tonic::Code::Unimplemented => {}
                Err(s) => return Err(format!("{:?}: {}", s.code(), s.message())),
            }
        };
    }
    ask!(pb::replay_client::ReplayClient<AuthChannel>);
    ask!(pb::planner_client::PlannerClient<AuthChannel>);
    ask!(pb::learner_client::LearnerClient<AuthChannel>);
    ask!(pb::agent_client::AgentClient<AuthChannel>);
    Err("no l2e.v1 service (replay, planner, learner, agent) answers Status there".to_owned())
}

async fn health(channel: AuthChannel) -> String {
    use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
    match HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: String::new(),
        })
        .await
    {
        Ok(r) => r.into_inner().status().as_str_name().to_owned(),
        Err(s) => format!("UNKNOWN ({:?})", s.code()),
    }
}

fn row(endpoint: &str, s: &pb::Status, health: &str) -> serde_json::Value {
    let role = s.role().name().unwrap_or("unknown");
    let mut obj = serde_json::json!({
        "role": role,
        "address": endpoint,
        "health": health,
        "version": s.version,
        "instance": s.instance,
        "uptime_seconds": s.uptime_seconds,
        "config_digest": s.config_digest,
    });
    let map = obj.as_object_mut().expect("an object");
    let mut counters: Vec<_> = s.counters.iter().collect();
    counters.sort_by(|a, b| a.0.cmp(b.0));
    for (k, v) in counters {
        map.entry(k.clone()).or_insert_with(|| number(*v));
    }
    match &s.detail {
        Some(pb::status::Detail::Replay(r)) => {
            map.insert("shard_id".into(), serde_json::json!(r.shard_id));
            map.insert("actor_episodes".into(), serde_json::json!(r.actor_episodes));
        }
        Some(pb::status::Detail::Learner(l)) => {
            map.insert("shard_batches".into(), serde_json::json!(l.shard_batches));
            map.insert(
                "shard_lag_seconds".into(),
                serde_json::json!(l.shard_lag_seconds),
            );
            if !l.agents.is_empty() {
                // a group's progress, agent by agent
                let agents: Vec<_> = l
                    .agents
                    .iter()
                    .map(|a| {
                        serde_json::json!({
                            "agent": a.agent,
                            "critic_loss": a.critic_loss,
                            "actor_loss": a.actor_loss,
                            "entropy_coefficient": a.entropy_coefficient,
                        })
                    })
                    .collect();
                map.insert("agents".into(), serde_json::json!(agents));
            }
        }
        Some(pb::status::Detail::Actor(a)) => {
            map.insert("actor_id".into(), serde_json::json!(a.actor_id));
            map.insert("agent".into(), serde_json::json!(a.agent));
        }
        _ => {}
    }
    obj
}

/// Counters are doubles on the wire; whole numbers print as integers.
fn number(v: f64) -> serde_json::Value {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        serde_json::json!(v as i64)
    } else {
        serde_json::json!(v)
    }
}

fn print_table(rows: &[serde_json::Value]) {
    println!(
        "{:<10} {:<22} {:<12} {:<8} {:>10}  counters",
        "role", "address", "health", "version", "uptime_s"
    );
    for r in rows {
        let fixed = [
            "role",
            "address",
            "health",
            "version",
            "instance",
            "uptime_seconds",
            "config_digest",
            "error",
        ];
        let counters: Vec<String> = r
            .as_object()
            .into_iter()
            .flatten()
            .filter(|(k, _)| !fixed.contains(&k.as_str()))
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let uptime = r["uptime_seconds"]
            .as_f64()
            .map_or("-".into(), |u| format!("{u:.0}"));
        println!(
            "{:<10} {:<22} {:<12} {:<8} {:>10}  {}",
            r["role"].as_str().unwrap_or("?"),
            r["address"].as_str().unwrap_or("?"),
            r["health"].as_str().unwrap_or("?"),
            r["version"].as_str().unwrap_or("-"),
            uptime,
            if let Some(e) = r["error"].as_str() {
                e.to_owned()
            } else {
                counters.join(" ")
            }
        );
    }
}
