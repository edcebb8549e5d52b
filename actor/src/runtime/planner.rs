//! The actor's planner client: one batched `PlanBatch` call per episode start, planning problems built from the environments' starts, plans decoded and encoded for the policy.

use crate::env::EpisodeStart;
use crate::error::{Error, Result};
use crate::runtime::spool::{MAX_MESSAGE_BYTES, balanced_channel};
use crate::runtime::stop::Stop;
use l2e_core::Plan;
use l2e_core::Scenario;
use l2e_core::encoder::PlanEncoder;
use l2e_proto::v1 as pb;
use l2e_proto::v1::planner_client::PlannerClient as Client;
use l2e_runtime::client::ClientSecurity;
use l2e_runtime::client::backoff::Backoff;
use l2e_runtime::client::balance::{self, Resolver};
use std::time::Duration;
use tonic::{Code, Status};
use tracing::warn;

/// How much longer than the call's deadline the client waits before giving
/// the call up itself (no replica ready, or a server that ignores deadlines).
const CLIENT_SLACK: Duration = Duration::from_secs(1);

/// A planned episode: the plan as the episode carries it (with its encoding) and as the reward reads it.
#[derive(Debug, Clone)]
pub struct PlannedEpisode {
    /// The plan message, `encoding` filled in by the actor's encoder.
    pub message: pb::Plan,
    /// The validated plan.
    pub plan: Plan,
}

/// The planning problem of an episode start.
pub fn problem(
    scenario: Scenario,
    start: &EpisodeStart,
    length: usize,
    keyframes: usize,
    seed: u64,
) -> pb::PlanProblem {
    let problem = match start {
        EpisodeStart::Push {
            finger,
            box_pos,
            goal,
        } => pb::plan_problem::Problem::Push(pb::PushProblem {
            finger_x: finger[0],
            finger_y: finger[1],
            finger_z: finger[2],
            box_x: box_pos[0],
            box_y: box_pos[1],
            box_z: box_pos[2],
            goal_x: goal[0],
            goal_y: goal[1],
        }),
        EpisodeStart::Maze {
            start,
            goal,
            obstacles,
        } => pb::plan_problem::Problem::Maze(pb::MazeProblem {
            start_x: start[0],
            start_y: start[1],
            goal_x: goal[0],
            goal_y: goal[1],
            obstacles: obstacles
                .iter()
                .map(|r| pb::Rect {
                    x0: r.x0,
                    y0: r.y0,
                    x1: r.x1,
                    y1: r.y1,
                })
                .collect(),
        }),
    };
    pb::PlanProblem {
        scenario: pb::Scenario::from(scenario) as i32,
        problem: Some(problem),
        length: length as u32,
        intermediate_keyframes: keyframes as u32,
        seed,
    }
}

/// Validates a plan from the planner and fills in its encoding.
pub fn decode(
    scenario: Scenario,
    mut message: pb::Plan,
    encoder: &PlanEncoder,
) -> Result<PlannedEpisode> {
    let bad = |e: l2e_core::Error| Error::Plan {
        episode: 0,
        message: format!("the planner's plan is invalid: {e}"),
    };
    let plan = l2e_proto::conv::core_plan(scenario, &message).map_err(bad)?;
    message.encoding.clear();
    encoder.encode(&plan, &mut message.encoding).map_err(bad)?;
    Ok(PlannedEpisode { message, plan })
}

/// A `PlanBatch` client that reconnects with backoff and spreads its calls
/// over every planner replica the endpoint's name resolves to.
pub struct PlannerClient {
    endpoint: String,
    timeout: Duration,
    resolver: Resolver,
    jitter_seed: u64,
    security: ClientSecurity,
    client: Option<Client<crate::runtime::spool::Chan>>,
}

impl std::fmt::Debug for PlannerClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerClient")
            .field("endpoint", &self.endpoint)
            .field("timeout", &self.timeout)
            .field("connected", &self.client.is_some())
            .finish()
    }
}

impl PlannerClient {
    /// A client of the planner at `endpoint`, balanced over the addresses
    /// DNS gives for its name (one for a plain Service, every pod for a
    /// headless one); it connects on first use.
    pub fn new(endpoint: impl Into<String>, timeout: Duration) -> Self {
        Self::with_resolver(endpoint, timeout, balance::dns())
    }

    /// [`PlannerClient::new`] with the name resolved by `resolver`.
    pub fn with_resolver(
        endpoint: impl Into<String>,
        timeout: Duration,
        resolver: Resolver,
    ) -> Self {
        PlannerClient {
            endpoint: endpoint.into(),
            timeout,
            resolver,
            jitter_seed: 0,
            security: ClientSecurity::plain(),
            client: None,
        }
    }

    /// The TLS and token of the calls (default: plain).
    pub fn with_security(mut self, security: ClientSecurity) -> Self {
        self.security = security;
        self
    }

    /// The seed of the retry jitter ([`l2e_runtime::client::backoff::seed_of`] of the
    /// actor's identity), so that actors retry apart.
    pub fn with_jitter_seed(mut self, seed: u64) -> Self {
        self.jitter_seed = seed;
        self
    }

    /// Plans `problems` in one call, one result per problem in order (an
    /// `Err` holds the planner's reason, for example no path). Unreachable
    /// planners, deadlines and UNAVAILABLE are retried with backoff until `stop`
    /// is raised; a request the planner rejects as a whole is an error.
    pub async fn plan_batch(
        &mut self,
        problems: Vec<pb::PlanProblem>,
        stop: &Stop,
    ) -> Result<Vec<Result<pb::Plan, String>>> {
        let n = problems.len();
        let request = pb::PlanBatchRequest { problems };
        let mut backoff = Backoff::actor(self.jitter_seed);
        let mut failures = 0u32;
        let timeout = self.timeout;
        loop {
            if stop.is_raised() {
                return Err(Error::Stopped);
            }
            let client = match self.connected().await {
                Ok(c) => c,
                Err(e) => {
                    failures += 1;
                    if failures == 1 || failures.is_multiple_of(20) {
                        warn!(endpoint = %self.endpoint, error = %e, failures, "planner unreachable; retrying");
                    }
                    backoff.wait().await;
                    continue;
                }
            };
            let mut req = tonic::Request::new(request.clone());
            req.set_timeout(timeout);
            // The deadline also bounds the wait for a replica that answers.
            let answer = tokio::time::timeout(timeout + CLIENT_SLACK, client.plan_batch(req))
                .await
                .unwrap_or_else(|_| {
                    Err(Status::deadline_exceeded(
                        "no planner replica answered in time",
                    ))
                });
            match answer {
                Ok(r) => return results_of(r.into_inner(), n),
                Err(status) if retryable(&status) => {
                    failures += 1;
                    if failures == 1 || failures.is_multiple_of(20) {
                        warn!(endpoint = %self.endpoint, error = %status, failures, "planner call failed; retrying");
                    }
                    self.client = None;
                    backoff.wait().await;
                }
                Err(status) => return Err(Error::rpc("planner", &status)),
            }
        }
    }

    /// The client, connecting (balanced over the planner's replicas) first when there is none.
    async fn connected(&mut self) -> Result<&mut Client<crate::runtime::spool::Chan>> {
        if self.client.is_none() {
            let channel = balanced_channel(
                &self.endpoint,
                self.timeout,
                self.resolver.clone(),
                &self.security,
            )
            .await?;
            self.client = Some(
                Client::new(channel)
                    .max_decoding_message_size(MAX_MESSAGE_BYTES)
                    .max_encoding_message_size(MAX_MESSAGE_BYTES),
            );
        }
        Ok(self.client.as_mut().expect("connected just above"))
    }
}

/// Failures worth another try: no replica, a deadline, a dropped connection.
fn retryable(status: &Status) -> bool {
    matches!(
        status.code(),
        Code::Unavailable | Code::DeadlineExceeded | Code::Unknown | Code::Cancelled
    )
}

/// One result per problem in order, from the planner's answer to `n` problems.
fn results_of(answer: pb::PlanBatchResponse, n: usize) -> Result<Vec<Result<pb::Plan, String>>> {
    if answer.results.len() != n {
        return Err(Error::Rpc {
            service: "planner",
            code: "Internal".into(),
            message: format!("{} results for {n} problems", answer.results.len()),
        });
    }
    Ok(answer
        .results
        .into_iter()
        .map(|r| match r.result {
            Some(pb::plan_result::Result::Plan(p)) => Ok(p),
            Some(pb::plan_result::Result::Error(e)) => Err(e),
            None => Err("the planner sent an empty result".to_owned()),
        })
        .collect())
}
