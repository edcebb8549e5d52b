//! The actor's counters and the `l2e.v1.Agent` service that reports them as Status (role actor or evaluator).

use l2e_proto::v1 as pb;
use l2e_proto::v1::agent_server::Agent;
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Instant;
use tonic::{Request, Response, Status};
use tracing::instrument;

/// Episodes over which `recent_success_rate` is taken.
pub const SUCCESS_WINDOW: usize = 100;

/// An f64 stored in an [`AtomicU64`] (bit pattern).
#[derive(Debug, Default)]
pub struct AtomicF64(AtomicU64);

impl AtomicF64 {
    /// Reads the value.
    pub fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Relaxed))
    }
    /// Writes the value.
    pub fn set(&self, v: f64) {
        self.0.store(v.to_bits(), Relaxed);
    }
    /// Adds to the value (one writer at a time is assumed; races lose an update, never corrupt).
    pub fn add(&self, v: f64) {
        self.set(self.get() + v);
    }
}

/// Live counters of one actor or evaluator, shared by the rollout thread, the spool and Status.
#[derive(Debug, Default)]
pub struct Counters {
    /// Environment steps since start, over all environments.
    pub env_steps: AtomicU64,
    /// Episodes finished since start.
    pub episodes: AtomicU64,
    /// Episodes acknowledged STORED since start.
    pub episodes_stored: AtomicU64,
    /// Episodes acknowledged DUPLICATE since start (a resend after a lost ack).
    pub episodes_duplicate: AtomicU64,
    /// Episodes answered REJECTED since start (logged; not retried).
    pub episodes_rejected: AtomicU64,
    /// Episodes sent again after a reconnect.
    pub episodes_resent: AtomicU64,
    /// Episodes in the spool now.
    pub spool_depth: AtomicU64,
    /// Insert streams opened (1 plus the reconnects).
    pub insert_streams: AtomicU64,
    /// Version of the weights the policy runs now.
    pub weight_version: AtomicU64,
    /// Weight versions loaded since start.
    pub weight_updates: AtomicU64,
    /// Published weights that could not be used (bad file or shapes).
    pub weights_rejected: AtomicU64,
    /// Episode starts redrawn because the planner found no plan.
    pub redraws: AtomicU64,
    /// The sequence number this run started from (the shard's next for this id).
    pub first_sequence: AtomicU64,
    /// Planned subgoals reached (the planned-subgoals baseline; `plan.subgoals`).
    pub subgoals_reached: AtomicU64,
    /// PlanBatch calls made.
    pub plan_calls: AtomicU64,
    /// Seconds the rollout thread waited on the planner.
    pub planner_wait_s: AtomicF64,
    /// Times the rollout thread paused for room in the spool.
    pub spool_full_waits: AtomicU64,
    /// Seconds the rollout thread waited for room in the spool (the shard is the bottleneck or away).
    pub spool_wait_s: AtomicF64,
    /// Seconds the rollout thread spent stepping (policy and physics).
    pub step_s: AtomicF64,
    /// Wall-clock seconds the rollout thread ran (set when it ends).
    pub rollout_s: AtomicF64,
    /// Sum of seconds from an episode entering the spool to its acknowledgement.
    pub ack_latency_s: AtomicF64,
    /// Evaluations completed (evaluator).
    pub evaluations: AtomicU64,
    /// Success rate of the last evaluation (evaluator).
    pub last_eval_success: AtomicF64,
    /// Shards' environment steps at the last evaluation (evaluator).
    pub last_eval_env_steps: AtomicU64,
    recent: Mutex<VecDeque<bool>>,
}

impl Counters {
    /// Records the outcome of a finished episode for the recent success rate.
    pub fn record_success(&self, success: bool) {
        let mut r = self.recent.lock().expect("counters lock");
        if r.len() == SUCCESS_WINDOW {
            r.pop_front();
        }
        r.push_back(success);
    }

    /// Success rate of the last [`SUCCESS_WINDOW`] episodes (0 before any).
    pub fn recent_success_rate(&self) -> f64 {
        let r = self.recent.lock().expect("counters lock");
        if r.is_empty() {
            0.0
        } else {
            r.iter().filter(|&&s| s).count() as f64 / r.len() as f64
        }
    }

    /// Episodes acknowledged as stored or duplicate.
    pub fn acked(&self) -> u64 {
        self.episodes_stored.load(Relaxed) + self.episodes_duplicate.load(Relaxed)
    }
}

/// Static facts of the Status message.
#[derive(Debug, Clone)]
pub struct Identity {
    /// The actor id.
    pub actor_id: String,
    /// `actor-ID` or `evaluator-ID`.
    pub instance: String,
    /// Evaluator (deterministic policy).
    pub evaluator: bool,
    /// Environments M.
    pub envs: u32,
    /// Digest of the run configuration.
    pub config_digest: String,
    /// Scenario name.
    pub scenario: String,
    /// Index of the shard the actor streams to.
    pub shard: usize,
}

/// The `l2e.v1.Agent` service of one actor.
#[derive(Debug, Clone)]
pub struct AgentService {
    counters: Arc<Counters>,
    identity: Arc<Identity>,
    started: Instant,
}

impl AgentService {
    /// A service reporting `counters`.
    pub fn new(counters: Arc<Counters>, identity: Identity) -> Self {
        AgentService {
            counters,
            identity: Arc::new(identity),
            started: Instant::now(),
        }
    }

    /// The Status message now.
    pub fn status(&self) -> pb::Status {
        let c = &self.counters;
        let id = &self.identity;
        let actor = pb::ActorStatus {
            actor_id: id.actor_id.clone(),
            deterministic: id.evaluator,
            envs: id.envs,
            env_steps: c.env_steps.load(Relaxed),
            episodes: c.episodes.load(Relaxed),
            episodes_acked: c.acked(),
            weight_version: c.weight_version.load(Relaxed),
            spool_depth: c.spool_depth.load(Relaxed) as u32,
            recent_success_rate: c.recent_success_rate(),
            evaluations: c.evaluations.load(Relaxed),
            last_evaluation_success_rate: c.last_eval_success.get(),
            last_evaluation_env_steps: c.last_eval_env_steps.load(Relaxed),
        };
        let u = |a: &AtomicU64| a.load(Relaxed) as f64;
        let counters: HashMap<String, f64> = [
            ("env_steps", u(&c.env_steps)),
            ("episodes", u(&c.episodes)),
            ("episodes_stored", u(&c.episodes_stored)),
            ("episodes_duplicate", u(&c.episodes_duplicate)),
            ("episodes_rejected", u(&c.episodes_rejected)),
            ("episodes_resent", u(&c.episodes_resent)),
            ("spool_depth", u(&c.spool_depth)),
            ("insert_streams", u(&c.insert_streams)),
            ("weight_version", u(&c.weight_version)),
            ("weight_updates", u(&c.weight_updates)),
            ("weights_rejected", u(&c.weights_rejected)),
            ("redraws", u(&c.redraws)),
            ("subgoals_reached", u(&c.subgoals_reached)),
            ("first_sequence", u(&c.first_sequence)),
            ("plan_calls", u(&c.plan_calls)),
            ("planner_wait_s", c.planner_wait_s.get()),
            ("spool_wait_s", c.spool_wait_s.get()),
            ("spool_full_waits", u(&c.spool_full_waits)),
            ("step_s", c.step_s.get()),
            ("ack_latency_s_sum", c.ack_latency_s.get()),
            ("evaluations", u(&c.evaluations)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        let labels = HashMap::from([
            ("scenario".to_owned(), id.scenario.clone()),
            ("shard".to_owned(), id.shard.to_string()),
        ]);
        pb::Status {
            role: if id.evaluator {
                pb::Role::Evaluator
            } else {
                pb::Role::Actor
            } as i32,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            uptime_seconds: self.started.elapsed().as_secs_f64(),
            config_digest: id.config_digest.clone(),
            counters,
            labels,
            instance: id.instance.clone(),
            detail: Some(pb::status::Detail::Actor(actor)),
        }
    }
}

#[tonic::async_trait]
impl Agent for AgentService {
    #[instrument(skip_all, fields(instance = %self.identity.instance))]
    async fn status(
        &self,
        _request: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::Status>, Status> {
        Ok(Response::new(self.status()))
    }
}
