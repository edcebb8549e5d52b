//! The evaluator's view of training progress: environment steps as the replay shards count them, from their Status.

use crate::runtime::spool::connect_channel;
use l2e_proto::v1 as pb;
use l2e_proto::v1::replay_client::ReplayClient;
use l2e_runtime::client::ClientSecurity;
use std::time::Duration;
use tracing::warn;

/// Polls every shard's Status; reconnects a shard on the next poll after a failure.
#[derive(Debug)]
pub struct ShardCounter {
    endpoints: Vec<String>,
    clients: Vec<Option<ReplayClient<crate::runtime::spool::Chan>>>,
    timeout: Duration,
    failures: u64,
    security: ClientSecurity,
}

impl ShardCounter {
    /// A counter over the shards at `endpoints`, called with `security`.
    pub fn new(endpoints: Vec<String>, timeout: Duration, security: ClientSecurity) -> Self {
        ShardCounter {
            clients: vec![None; endpoints.len()],
            endpoints,
            timeout,
            failures: 0,
            security,
        }
    }

    /// Environment steps collected so far: the sum over shards of the real
    /// transitions each inserted (its `env_steps` Status counter), or, from a
    /// shard that does not report it, episodes inserted times `episode_len`
    /// (training episodes always run the full length). With `agent`, the
    /// steps of that agent's tables only (a run of several agents). `None`
    /// when a shard cannot be asked now.
    pub async fn env_steps(&mut self, episode_len: u64, agent: Option<u32>) -> Option<u64> {
        let key = agent.map_or_else(
            || "env_steps".to_owned(),
            l2e_proto::agent_env_steps_counter,
        );
        let mut total = 0u64;
        for (i, endpoint) in self.endpoints.iter().enumerate() {
            let status = match ask(
                &mut self.clients[i],
                endpoint,
                self.timeout,
                "",
                &self.security,
            )
            .await
            {
                Ok(s) => s,
                Err(e) => {
                    self.clients[i] = None;
                    self.failures += 1;
                    if self.failures == 1 || self.failures.is_multiple_of(20) {
                        warn!(shard = i, endpoint = %endpoint, error = %e, "shard status unavailable; evaluation waits");
                    }
                    return None;
                }
            };
            match status.detail {
                Some(pb::status::Detail::Replay(r)) => {
                    let table = agent.and_then(|g| r.tables.get(g as usize)).unwrap_or(&r);
                    total += match status.counters.get(&key) {
                        Some(&v) if v.is_finite() && v >= 0.0 => v as u64,
                        _ => table.episodes_inserted * episode_len,
                    }
                }
                _ => {
                    warn!(shard = i, endpoint = %endpoint, "the endpoint is not a replay shard");
                    return None;
                }
            }
        }
        Some(total)
    }
}

async fn ask(
    client: &mut Option<ReplayClient<crate::runtime::spool::Chan>>,
    endpoint: &str,
    timeout: Duration,
    actor_id: &str,
    security: &ClientSecurity,
) -> Result<pb::Status, String> {
    let c = match client {
        Some(c) => c,
        None => client.insert(ReplayClient::new(
            connect_channel(endpoint, timeout, security)
                .await
                .map_err(|e| e.to_string())?,
        )),
    };
    let mut req = tonic::Request::new(pb::StatusRequest {
        actor_id: actor_id.to_owned(),
    });
    req.set_timeout(timeout.min(Duration::from_secs(10)));
    c.status(req)
        .await
        .map(|r| r.into_inner())
        .map_err(|s| s.to_string())
}

/// The sequence number `actor_id` continues from: the shard's
/// `actor_next_sequence` for it (0 for an actor it has never seen). Asks
/// until the shard answers (backing off to 2 s) or `stop` is raised, so a
/// restarted actor never reuses a stored episode's idempotency key.
pub async fn next_sequence(
    endpoint: &str,
    actor_id: &str,
    timeout: Duration,
    stop: &crate::runtime::stop::Stop,
    security: &ClientSecurity,
) -> crate::error::Result<u64> {
    let mut client = None;
    let mut wait = l2e_runtime::client::backoff::Backoff::new(
        Duration::from_millis(100),
        Duration::from_secs(2),
        l2e_runtime::client::backoff::seed_of(0, actor_id),
    );
    for attempt in 1u64.. {
        match ask(&mut client, endpoint, timeout, actor_id, security).await {
            Ok(pb::Status {
                detail: Some(pb::status::Detail::Replay(r)),
                ..
            }) => return Ok(r.actor_next_sequence.get(actor_id).copied().unwrap_or(0)),
            Ok(_) => {
                return Err(crate::error::Error::internal(format!(
                    "{endpoint} is not a replay shard"
                )));
            }
            Err(e) => {
                client = None;
                if attempt == 1 || attempt.is_multiple_of(20) {
                    warn!(endpoint = %endpoint, attempt, error = %e, "waiting for the shard to learn where the episode sequence continues");
                }
            }
        }
        tokio::select! {
            () = wait.wait() => {}
            () = stop.raised() => return Err(crate::error::Error::Stopped),
        }
    }
    unreachable!("the loop returns")
}
