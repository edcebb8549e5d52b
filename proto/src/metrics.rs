//! Prometheus metrics endpoint: a minimal HTTP/1.1 server on tokio that answers `GET /metrics` with a service's Status in the text exposition format 0.0.4 (anything else: 404).
//!
//! The numbers come from a [`StatusSource`]; [`GrpcStatus`] asks the
//! service's own `Status` RPC over loopback (with the service's TLS and
//! token), so a binary wires the endpoint with one call to [`serve`]. What is
//! rendered ([`render`]):
//!
//! - `l2e_info{version, config_digest, <status labels>} 1` and
//!   `l2e_uptime_seconds`;
//! - every entry of `Status.counters` as the gauge `l2e_<name>`;
//! - the numeric fields of the role's detail as `l2e_<role>_<field>`
//!   (`_total` for counts since start), for example
//!   `l2e_replay_episodes_inserted_total`, `l2e_replay_relabel_p99_ms`,
//!   `l2e_replay_rate_limiter_throttle{throttle="inserts"}`,
//!   `l2e_learner_updates_per_second`,
//!   `l2e_learner_shard_lag_seconds{shard="0"}`,
//!   `l2e_actor_env_steps_total`.
//!
//! Every sample carries the labels `role` and `instance` (and `shard` for a
//! replay shard). Names are sanitised to Prometheus' rules.
//!
//! When the service has a token, so has its metrics endpoint: a scrape
//! without `Authorization: Bearer <token>` gets 401 (Prometheus sends it with
//! `authorization: {credentials_file: ...}` in the scrape config). The
//! endpoint itself is plain HTTP: bind it to loopback or a private network.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::JoinHandle;
use tracing::{debug, info, warn};

use crate::error::{Error, Result};
use crate::security::{AUTHORIZATION, AuthChannel, ClientSecurity, ServerSecurity, Token};
use crate::v1 as pb;

/// The content type of the text exposition format.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// How long one scrape waits for the Status.
pub const STATUS_TIMEOUT: Duration = Duration::from_secs(5);

/// Largest request head read (anything longer is answered 400).
const MAX_HEAD_BYTES: usize = 16 << 10;

/// Where the numbers of a scrape come from.
pub trait StatusSource: Send + Sync + 'static {
    /// The service's current Status, or why there is none.
    fn status(&self) -> Pin<Box<dyn Future<Output = Result<pb::Status, String>> + Send + '_>>;
}

impl<F, Fut> StatusSource for F
where
    F: Fn() -> Fut + Send + Sync + 'static,
    Fut: Future<Output = Result<pb::Status, String>> + Send + 'static,
{
    fn status(&self) -> Pin<Box<dyn Future<Output = Result<pb::Status, String>> + Send + '_>> {
        Box::pin(self())
    }
}

/// A [`StatusSource`] that calls the `Status` RPC of the service of `role`
/// (planner, replay, learner, or agent for actors and evaluators).
#[derive(Debug, Clone)]
pub struct GrpcStatus {
    role: pb::Role,
    channel: AuthChannel,
}

impl GrpcStatus {
    /// A lazily connected source for the service of `role` at `endpoint`.
    /// Must be called inside a tokio runtime.
    pub fn new(role: pb::Role, endpoint: &str, security: &ClientSecurity) -> Result<Self> {
        let channel = security
            .endpoint(endpoint)
            .map_err(|e| Error::Metrics {
                addr: endpoint.to_owned(),
                reason: e.to_string(),
            })?
            .tcp_nodelay(true)
            .connect_timeout(STATUS_TIMEOUT)
            .timeout(STATUS_TIMEOUT)
            .connect_lazy();
        Ok(GrpcStatus {
            role,
            channel: security.wrap(channel),
        })
    }

    /// The source for this process's own service of `role` bound at `bound`,
    /// over loopback with the server's own TLS and token.
    pub fn loopback(role: pb::Role, bound: SocketAddr, security: &ServerSecurity) -> Result<Self> {
        let (endpoint, client) = security.loopback(bound);
        GrpcStatus::new(role, &endpoint, &client)
    }
}

impl StatusSource for GrpcStatus {
    fn status(&self) -> Pin<Box<dyn Future<Output = Result<pb::Status, String>> + Send + '_>> {
        Box::pin(async move {
            let ch = self.channel.clone();
            let req = pb::StatusRequest::default();
            let reply = match self.role {
                pb::Role::Planner => pb::planner_client::PlannerClient::new(ch).status(req).await,
                pb::Role::Replay => pb::replay_client::ReplayClient::new(ch).status(req).await,
                pb::Role::Learner => pb::learner_client::LearnerClient::new(ch).status(req).await,
                pb::Role::Actor | pb::Role::Evaluator => {
                    pb::agent_client::AgentClient::new(ch).status(req).await
                }
                pb::Role::Unspecified => return Err("no role to ask for a status".to_owned()),
            };
            reply
                .map(tonic::Response::into_inner)
                .map_err(|s| format!("Status RPC failed: {:?}: {}", s.code(), s.message()))
        })
    }
}

/// Serves `/metrics` on `listener` from `source` until the runtime ends; with
/// `token`, only to requests that carry it.
pub fn spawn(
    listener: TcpListener,
    source: impl StatusSource,
    token: Option<Token>,
) -> JoinHandle<()> {
    let source: Arc<dyn StatusSource> = Arc::new(source);
    let token = Arc::new(token);
    tokio::spawn(async move {
        loop {
            match listener.accept().await {
                Ok((stream, peer)) => {
                    let (source, token) = (source.clone(), token.clone());
                    tokio::spawn(async move {
                        if let Err(e) =
                            answer(stream, source.as_ref(), token.as_ref().as_ref()).await
                        {
                            debug!(%peer, error = %e, "metrics request failed");
                        }
                    });
                }
                Err(e) => {
                    warn!(error = %e, "accepting a metrics connection failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    })
}

/// What `--metrics-listen ADDR` does: binds `addr`, serves `/metrics` from
/// the `Status` of this process's service of `role` (listening on
/// `grpc_bound`, reached over loopback with `security`), logs
/// `metrics on ADDR` and returns the bound address.
pub async fn serve(
    addr: &str,
    role: pb::Role,
    grpc_bound: SocketAddr,
    security: &ServerSecurity,
) -> Result<SocketAddr> {
    let bad = |reason: String| Error::Metrics {
        addr: addr.to_owned(),
        reason,
    };
    let listener = TcpListener::bind(addr)
        .await
        .map_err(|e| bad(format!("binding: {e}")))?;
    let bound = listener.local_addr().map_err(|e| bad(e.to_string()))?;
    let source = GrpcStatus::loopback(role, grpc_bound, security)?;
    spawn(listener, source, security.token.clone());
    info!(addr = %bound, "metrics on {bound}");
    Ok(bound)
}

/// Whether a request head carries `authorization: Bearer <token>` (the header name in any case).
fn authorized(head: &str, token: &Token) -> bool {
    head.lines().skip(1).any(|line| {
        line.split_once(':').is_some_and(|(name, value)| {
            name.trim().eq_ignore_ascii_case(AUTHORIZATION)
                && token.accepts(value.trim().as_bytes())
        })
    })
}

/// Reads one request head and answers it, then closes the connection.
async fn answer(
    mut stream: TcpStream,
    source: &dyn StatusSource,
    token: Option<&Token>,
) -> std::io::Result<()> {
    let head = match tokio::time::timeout(STATUS_TIMEOUT, read_head(&mut stream)).await {
        Ok(head) => head?,
        Err(_) => return Ok(()),
    };
    let Some(head) = head else {
        return respond(&mut stream, 400, "text/plain", "bad request\n", true).await;
    };
    let mut parts = head.lines().next().unwrap_or("").split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let path = target.split('?').next().unwrap_or("");
    let with_body = method != "HEAD";
    if token.is_some_and(|t| !authorized(&head, t)) {
        return respond(
            &mut stream,
            401,
            "text/plain",
            "unauthorized: this endpoint needs the service's token\n",
            with_body,
        )
        .await;
    }
    if path != "/metrics" || !(method == "GET" || method == "HEAD") {
        return respond(&mut stream, 404, "text/plain", "not found\n", with_body).await;
    }
    match tokio::time::timeout(STATUS_TIMEOUT, source.status()).await {
        Ok(Ok(status)) => {
            respond(&mut stream, 200, CONTENT_TYPE, &render(&status), with_body).await
        }
        Ok(Err(e)) => {
            warn!(error = %e, "metrics scrape without a status");
            let body = format!("status unavailable: {e}\n");
            respond(&mut stream, 503, "text/plain", &body, with_body).await
        }
        Err(_) => {
            let body = "status unavailable: timed out\n";
            respond(&mut stream, 503, "text/plain", body, with_body).await
        }
    }
}

/// The request head up to the blank line; `None` when it is too long, not
/// UTF-8 or the peer closed early.
async fn read_head(stream: &mut TcpStream) -> std::io::Result<Option<String>> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Ok(None);
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            return Ok(String::from_utf8(buf[..end].to_vec()).ok());
        }
        if buf.len() > MAX_HEAD_BYTES {
            return Ok(None);
        }
    }
}

async fn respond(
    stream: &mut TcpStream,
    code: u16,
    content_type: &str,
    body: &str,
    with_body: bool,
) -> std::io::Result<()> {
    let reason = match code {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        404 => "Not Found",
        _ => "Service Unavailable",
    };
    let challenge = if code == 401 {
        "WWW-Authenticate: Bearer\r\n"
    } else {
        ""
    };
    let mut out = format!(
        "HTTP/1.1 {code} {reason}\r\n{challenge}Content-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )
    .into_bytes();
    if with_body {
        out.extend_from_slice(body.as_bytes());
    }
    stream.write_all(&out).await?;
    stream.shutdown().await
}

/// A metric name following Prometheus' rules: `[a-zA-Z_:][a-zA-Z0-9_:]*`
/// (other characters become `_`; a leading digit gets a `_` in front).
pub fn sanitize_name(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == ':' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// A label name following Prometheus' rules: `[a-zA-Z_][a-zA-Z0-9_]*`, not
/// starting with `__` (reserved).
pub fn sanitize_label(name: &str) -> String {
    let mut out = sanitize_name(name).replace(':', "_");
    while out.starts_with("__") {
        out.remove(0);
    }
    out
}

fn escape_value(v: &str) -> String {
    v.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

fn number(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_owned()
    } else if v.is_infinite() {
        if v > 0.0 { "+Inf" } else { "-Inf" }.to_owned()
    } else {
        v.to_string()
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Gauge,
    Counter,
}

struct Family {
    kind: Kind,
    help: String,
    samples: Vec<(Vec<(String, String)>, f64)>,
}

/// Metric families under construction, each rendered once with its HELP and TYPE.
struct Exposition {
    base: Vec<(String, String)>,
    families: BTreeMap<String, Family>,
}

impl Exposition {
    fn add(&mut self, name: &str, kind: Kind, help: &str, labels: &[(&str, String)], v: f64) {
        let family = self
            .families
            .entry(sanitize_name(name))
            .or_insert_with(|| Family {
                kind,
                help: help.to_owned(),
                samples: Vec::new(),
            });
        let labels = labels
            .iter()
            .map(|(k, v)| (sanitize_label(k), v.clone()))
            .collect();
        family.samples.push((labels, v));
    }

    fn gauge(&mut self, name: &str, help: &str, v: f64) {
        self.add(name, Kind::Gauge, help, &[], v);
    }

    fn counter(&mut self, name: &str, help: &str, v: u64) {
        self.add(name, Kind::Counter, help, &[], v as f64);
    }

    fn finish(self) -> String {
        let mut out = String::new();
        for (name, f) in &self.families {
            let kind = match f.kind {
                Kind::Gauge => "gauge",
                Kind::Counter => "counter",
            };
            let help = f.help.replace('\\', "\\\\").replace('\n', "\\n");
            let _ = writeln!(out, "# HELP {name} {help}");
            let _ = writeln!(out, "# TYPE {name} {kind}");
            for (labels, v) in &f.samples {
                let mut all: Vec<&(String, String)> = self.base.iter().collect();
                all.extend(
                    labels
                        .iter()
                        .filter(|(k, _)| !self.base.iter().any(|(b, _)| b == k)),
                );
                let rendered: Vec<String> = all
                    .iter()
                    .map(|(k, v)| format!("{k}=\"{}\"", escape_value(v)))
                    .collect();
                let _ = writeln!(out, "{name}{{{}}} {}", rendered.join(","), number(*v));
            }
        }
        out
    }
}

/// The Status in the text exposition format 0.0.4 (see the module docs).
pub fn render(status: &pb::Status) -> String {
    exposition(status).finish()
}

/// One number of a Status as [`render`] exposes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The metric's name, for example `l2e_learner_critic_loss`.
    pub name: String,
    /// Its labels beyond `role`, `instance` and `shard` (for example
    /// `shard` of `l2e_learner_shard_lag_seconds`), in order.
    pub labels: Vec<(String, String)>,
    /// The value.
    pub value: f64,
}

/// Every number [`render`] exposes for `status`, by metric name, without
/// `l2e_info` (whose value is always 1): what other sinks (TensorBoard) log.
pub fn samples(status: &pb::Status) -> Vec<Sample> {
    let x = exposition(status);
    let mut out = Vec::new();
    for (name, f) in x.families {
        if name == "l2e_info" {
            continue;
        }
        for (labels, value) in f.samples {
            let labels = labels
                .into_iter()
                .filter(|(k, _)| !x.base.iter().any(|(b, _)| b == k))
                .collect();
            out.push(Sample {
                name: name.clone(),
                labels,
                value,
            });
        }
    }
    out
}

fn exposition(status: &pb::Status) -> Exposition {
    let role = status.role().name().unwrap_or("unknown");
    let mut base = vec![
        ("role".to_owned(), role.to_owned()),
        ("instance".to_owned(), status.instance.clone()),
    ];
    if let Some(pb::status::Detail::Replay(r)) = &status.detail {
        base.push(("shard".to_owned(), r.shard_id.to_string()));
    }
    let mut x = Exposition {
        base,
        families: BTreeMap::new(),
    };
    let mut info: Vec<(String, String)> = status
        .labels
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    info.sort();
    info.push(("version".to_owned(), status.version.clone()));
    info.push(("config_digest".to_owned(), status.config_digest.clone()));
    let info: Vec<(&str, String)> = info.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    x.add(
        "l2e_info",
        Kind::Gauge,
        "Build and configuration of the service (always 1).",
        &info,
        1.0,
    );
    x.gauge(
        "l2e_uptime_seconds",
        "Seconds since the process started.",
        status.uptime_seconds,
    );
    match &status.detail {
        Some(pb::status::Detail::Replay(r)) => replay(&mut x, r),
        Some(pb::status::Detail::Learner(l)) => learner(&mut x, l),
        Some(pb::status::Detail::Planner(p)) => planner(&mut x, p),
        Some(pb::status::Detail::Actor(a)) => actor(&mut x, a),
        None => {}
    }
    // free-form counters last: a name the detail already has is not repeated
    let mut counters: Vec<_> = status.counters.iter().collect();
    counters.sort_by(|a, b| a.0.cmp(b.0));
    for (name, v) in counters {
        let metric = sanitize_name(&format!("l2e_{name}"));
        if !x.families.contains_key(&metric) {
            x.gauge(&metric, &format!("Status counter {name}."), *v);
        }
    }
    x
}

fn replay(x: &mut Exposition, r: &pb::ReplayStatus) {
    x.gauge(
        "l2e_replay_episodes",
        "Episodes stored now.",
        r.episodes as f64,
    );
    x.gauge(
        "l2e_replay_real_transitions",
        "Real (recorded) transitions stored now.",
        r.real_transitions as f64,
    );
    x.gauge(
        "l2e_replay_relabelled_transitions",
        "Relabelled transitions stored now.",
        r.relabelled_transitions as f64,
    );
    x.counter(
        "l2e_replay_episodes_inserted_total",
        "Episodes inserted (acknowledged as stored) since start.",
        r.episodes_inserted,
    );
    x.counter(
        "l2e_replay_episodes_evicted_total",
        "Episodes evicted to stay within capacity since start.",
        r.episodes_evicted,
    );
    x.counter(
        "l2e_replay_duplicates_total",
        "Inserts answered as duplicates since start.",
        r.duplicates,
    );
    x.counter(
        "l2e_replay_rejected_total",
        "Inserts rejected since start.",
        r.rejected,
    );
    x.counter(
        "l2e_replay_samples_served_total",
        "Transitions served in sampled batches since start.",
        r.samples_served,
    );
    x.counter(
        "l2e_replay_batches_served_total",
        "Batches served since start.",
        r.batches_served,
    );
    x.gauge(
        "l2e_replay_relabel_p50_ms",
        "Median time to relabel one episode, in milliseconds.",
        r.relabel_p50_ms,
    );
    x.gauge(
        "l2e_replay_relabel_p99_ms",
        "99th percentile of the time to relabel one episode, in milliseconds.",
        r.relabel_p99_ms,
    );
    if let Some(rl) = &r.rate_limiter {
        x.gauge(
            "l2e_replay_rate_limiter_samples_per_insert",
            "Target sampled transitions per inserted real transition.",
            rl.samples_per_insert,
        );
        x.gauge(
            "l2e_replay_rate_limiter_tolerance",
            "Allowed deviation, in sampled transitions.",
            rl.tolerance,
        );
        x.gauge(
            "l2e_replay_rate_limiter_current_ratio",
            "Sampled transitions per inserted real transition so far.",
            rl.current_ratio,
        );
        let now = rl.throttle();
        for t in [
            pb::Throttle::Open,
            pb::Throttle::Inserts,
            pb::Throttle::Samples,
            pb::Throttle::Warmup,
        ] {
            let name = t
                .as_str_name()
                .trim_start_matches("THROTTLE_")
                .to_lowercase();
            x.add(
                "l2e_replay_rate_limiter_throttle",
                Kind::Gauge,
                "Which side the rate limiter holds back now (1 for the current state).",
                &[("throttle", name)],
                f64::from(u8::from(t == now)),
            );
        }
    }
    x.gauge(
        "l2e_replay_recent_success_rate",
        "Success rate of the most recently inserted episodes.",
        r.recent_success_rate,
    );
    x.gauge(
        "l2e_replay_capacity_transitions",
        "Capacity in transitions (real and relabelled).",
        r.capacity_transitions as f64,
    );
    x.gauge(
        "l2e_replay_relabel_queue_depth",
        "Episodes waiting for the relabelling workers.",
        f64::from(r.relabel_queue_depth),
    );
    x.gauge(
        "l2e_replay_plan_pool_size",
        "Plans in the plan pool.",
        r.plan_pool_size as f64,
    );
    let mut actors: Vec<_> = r.actor_episodes.iter().collect();
    actors.sort();
    for (actor, n) in actors {
        x.add(
            "l2e_replay_actor_episodes_total",
            Kind::Counter,
            "Episodes inserted since start, by actor.",
            &[("actor", actor.clone())],
            *n as f64,
        );
    }
}

fn learner(x: &mut Exposition, l: &pb::LearnerStatus) {
    x.counter(
        "l2e_learner_gradient_steps_total",
        "Gradient steps since the start of training.",
        l.gradient_steps,
    );
    x.gauge(
        "l2e_learner_updates_per_second",
        "Gradient steps per second, recently.",
        l.updates_per_second,
    );
    x.gauge("l2e_learner_actor_loss", "Latest actor loss.", l.actor_loss);
    x.gauge(
        "l2e_learner_critic_loss",
        "Latest critic loss.",
        l.critic_loss,
    );
    x.gauge(
        "l2e_learner_entropy_coefficient",
        "Current entropy coefficient (alpha).",
        l.entropy_coefficient,
    );
    x.gauge(
        "l2e_learner_entropy_coefficient_loss",
        "Latest loss of the entropy coefficient.",
        l.entropy_coefficient_loss,
    );
    x.gauge(
        "l2e_learner_weight_version",
        "Version of the latest published weights.",
        l.weight_version as f64,
    );
    x.gauge(
        "l2e_learner_batch_size",
        "Transitions per gradient step.",
        f64::from(l.batch_size),
    );
    let mut lags: Vec<_> = l.shard_lag_seconds.iter().collect();
    lags.sort_by_key(|(k, _)| **k);
    for (shard, lag) in lags {
        x.add(
            "l2e_learner_shard_lag_seconds",
            Kind::Gauge,
            "Seconds since the last batch arrived from the shard.",
            &[("shard", shard.to_string())],
            *lag,
        );
    }
    let mut batches: Vec<_> = l.shard_batches.iter().collect();
    batches.sort_by_key(|(k, _)| **k);
    for (shard, n) in batches {
        x.add(
            "l2e_learner_shard_batches_total",
            Kind::Counter,
            "Batches received from the shard since start.",
            &[("shard", shard.to_string())],
            *n as f64,
        );
    }
    // a group's agents, each under its label
    for a in &l.agents {
        let agent = [("agent", a.agent.to_string())];
        for (name, help, v) in [
            (
                "l2e_learner_agent_actor_loss",
                "Latest actor loss of the agent.",
                a.actor_loss,
            ),
            (
                "l2e_learner_agent_critic_loss",
                "Latest critic loss of the agent.",
                a.critic_loss,
            ),
            (
                "l2e_learner_agent_entropy_coefficient",
                "Current entropy coefficient (alpha) of the agent.",
                a.entropy_coefficient,
            ),
            (
                "l2e_learner_agent_entropy",
                "Latest entropy estimate of the agent.",
                a.entropy,
            ),
            (
                "l2e_learner_agent_q_mean",
                "Latest mean Q value of the agent.",
                a.q_mean,
            ),
        ] {
            x.add(name, Kind::Gauge, help, &agent, v);
        }
    }
}

fn planner(x: &mut Exposition, p: &pb::PlannerStatus) {
    x.counter(
        "l2e_planner_plans_served_total",
        "Plans produced since start.",
        p.plans_served,
    );
    x.counter(
        "l2e_planner_requests_total",
        "Plan and PlanBatch calls answered since start.",
        p.requests,
    );
    x.counter(
        "l2e_planner_failures_total",
        "Problems that produced an error instead of a plan since start.",
        p.failures,
    );
    x.gauge(
        "l2e_planner_plan_p50_ms",
        "Median time to plan one problem, in milliseconds.",
        p.plan_p50_ms,
    );
    x.gauge(
        "l2e_planner_plan_p99_ms",
        "99th percentile of the time to plan one problem, in milliseconds.",
        p.plan_p99_ms,
    );
}

fn actor(x: &mut Exposition, a: &pb::ActorStatus) {
    x.gauge(
        "l2e_actor_deterministic",
        "1 for an evaluator running the deterministic policy.",
        f64::from(u8::from(a.deterministic)),
    );
    x.gauge(
        "l2e_actor_envs",
        "Environments stepped together.",
        f64::from(a.envs),
    );
    x.counter(
        "l2e_actor_env_steps_total",
        "Environment steps since start, over all environments.",
        a.env_steps,
    );
    x.counter(
        "l2e_actor_episodes_total",
        "Episodes finished since start.",
        a.episodes,
    );
    x.counter(
        "l2e_actor_episodes_acked_total",
        "Episodes acknowledged as stored by the replay server since start.",
        a.episodes_acked,
    );
    x.gauge(
        "l2e_actor_weight_version",
        "Version of the weights the policy runs now.",
        a.weight_version as f64,
    );
    x.gauge(
        "l2e_actor_spool_depth",
        "Finished episodes waiting for an acknowledgement.",
        f64::from(a.spool_depth),
    );
    x.gauge(
        "l2e_actor_recent_success_rate",
        "Success rate of the most recent episodes.",
        a.recent_success_rate,
    );
    x.counter(
        "l2e_actor_evaluations_total",
        "Evaluations completed since start (evaluator only).",
        a.evaluations,
    );
    x.gauge(
        "l2e_actor_last_evaluation_success_rate",
        "Success rate of the last evaluation (evaluator only).",
        a.last_evaluation_success_rate,
    );
    x.gauge(
        "l2e_actor_last_evaluation_env_steps",
        "Training environment steps at the last evaluation (evaluator only).",
        a.last_evaluation_env_steps as f64,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_sanitised() {
        assert_eq!(
            sanitize_name("episodes-inserted.total"),
            "episodes_inserted_total"
        );
        assert_eq!(sanitize_name("9lives"), "_9lives");
        assert_eq!(sanitize_name("a:b"), "a:b");
        assert_eq!(sanitize_label("a:b"), "a_b");
        assert_eq!(sanitize_label("__x"), "_x");
        assert_eq!(escape_value("a\"b\\c\nd"), "a\\\"b\\\\c\\nd");
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(number(f64::NEG_INFINITY), "-Inf");
        assert_eq!(number(3.0), "3");
        assert_eq!(number(0.25), "0.25");
    }

    #[test]
    fn a_replay_status_renders_with_shard_labels() {
        let status = pb::Status {
            role: pb::Role::Replay as i32,
            version: "0.1.0".into(),
            uptime_seconds: 12.5,
            config_digest: "abc".into(),
            counters: [
                ("episodes_inserted".to_owned(), 3.0),
                ("odd-name".to_owned(), 1.5),
            ]
            .into_iter()
            .collect(),
            labels: [("strategy".to_owned(), "uniform".to_owned())]
                .into_iter()
                .collect(),
            instance: "replay-1".into(),
            detail: Some(pb::status::Detail::Replay(pb::ReplayStatus {
                shard_id: 1,
                episodes_inserted: 3,
                relabel_p99_ms: 0.75,
                rate_limiter: Some(pb::RateLimiterState {
                    current_ratio: 0.5,
                    throttle: pb::Throttle::Inserts as i32,
                    ..Default::default()
                }),
                actor_episodes: [("a\"1".to_owned(), 3)].into_iter().collect(),
                ..Default::default()
            })),
        };
        let text = render(&status);
        let base = r#"role="replay",instance="replay-1",shard="1""#;
        for line in [
            format!("l2e_replay_episodes_inserted_total{{{base}}} 3"),
            format!("l2e_replay_relabel_p99_ms{{{base}}} 0.75"),
            format!("l2e_replay_rate_limiter_current_ratio{{{base}}} 0.5"),
            format!("l2e_replay_rate_limiter_throttle{{{base},throttle=\"inserts\"}} 1"),
            format!("l2e_replay_rate_limiter_throttle{{{base},throttle=\"open\"}} 0"),
            format!("l2e_replay_actor_episodes_total{{{base},actor=\"a\\\"1\"}} 3"),
            format!("l2e_uptime_seconds{{{base}}} 12.5"),
            format!("l2e_episodes_inserted{{{base}}} 3"),
            format!("l2e_odd_name{{{base}}} 1.5"),
            format!(
                "l2e_info{{{base},strategy=\"uniform\",version=\"0.1.0\",config_digest=\"abc\"}} 1"
            ),
            "# TYPE l2e_replay_episodes_inserted_total counter".to_owned(),
            "# TYPE l2e_odd_name gauge".to_owned(),
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "missing {line:?} in\n{text}"
            );
        }
        // every family once
        let types = text
            .lines()
            .filter(|l| l.starts_with("# TYPE l2e_replay_rate_limiter_throttle "));
        assert_eq!(types.count(), 1);
    }

    #[test]
    fn a_learner_status_renders_per_shard_lag() {
        let status = pb::Status {
            role: pb::Role::Learner as i32,
            instance: "learner-0".into(),
            detail: Some(pb::status::Detail::Learner(pb::LearnerStatus {
                updates_per_second: 2.5,
                shard_lag_seconds: [(0, 0.5), (1, 1.0)].into_iter().collect(),
                ..Default::default()
            })),
            ..Default::default()
        };
        let text = render(&status);
        let base = r#"role="learner",instance="learner-0""#;
        for line in [
            format!("l2e_learner_updates_per_second{{{base}}} 2.5"),
            format!("l2e_learner_shard_lag_seconds{{{base},shard=\"0\"}} 0.5"),
            format!("l2e_learner_shard_lag_seconds{{{base},shard=\"1\"}} 1"),
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "missing {line:?} in\n{text}"
            );
        }
    }
}
