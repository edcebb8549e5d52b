//! The actor's counters and the `l2e.v1.Agent` service that reports them as Status (role actor or evaluator).

use crate::evaluation::EvalReport;
use l2e_proto::v1 as pb;
use l2e_proto::v1::agent_server::Agent;
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Instant;
use tonic::{Request, Response, Status};
use tracing::instrument;

/// Episodes over which `recent_success_rate` and `recent_return` are taken.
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
    /// The newest weight version received (taken or not).
    pub newest_weight_version: AtomicU64,
    /// Policy lag of the last training step: the newest version received
    /// minus the version acted with, in learner updates.
    pub policy_lag_updates: AtomicU64,
    /// Steps of the environments since the weights acted with were taken, at the last training step.
    pub policy_age_steps: AtomicU64,
    /// Training steps acted with learned weights (the means' count).
    pub policy_steps: AtomicU64,
    /// Sum of `policy_lag_updates` over those steps.
    pub policy_lag_sum: AtomicF64,
    /// Sum of `policy_age_steps` over those steps.
    pub policy_age_sum: AtomicF64,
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
    /// Mean return of the last evaluation's episodes (evaluator).
    pub last_eval_return: AtomicF64,
    /// Shards' environment steps at the last evaluation (evaluator).
    pub last_eval_env_steps: AtomicU64,
    /// Success rate of the last evaluation over its episodes that did not start solved (NaN: all did).
    pub last_eval_success_unsolved: AtomicF64,
    /// Mean plan progress of the last evaluation (evaluator).
    pub last_eval_plan_progress: AtomicF64,
    /// Mean displacement toward the goal of the last evaluation (evaluator).
    pub last_eval_box_displacement: AtomicF64,
    /// Mean final distance to the goal of the last evaluation (evaluator).
    pub last_eval_final_distance: AtomicF64,
    /// Fraction of the last evaluation's episodes that started solved (evaluator).
    pub last_eval_started_solved: AtomicF64,
    recent: Mutex<VecDeque<(bool, f64)>>,
}

impl Counters {
    /// Records the outcome and return of a finished episode for the recent
    /// success rate and return.
    pub fn record_episode(&self, success: bool, ret: f64) {
        let mut r = self.recent.lock().expect("counters lock");
        if r.len() == SUCCESS_WINDOW {
            r.pop_front();
        }
        r.push_back((success, ret));
    }

    /// Success rate of the last [`SUCCESS_WINDOW`] episodes (0 before any).
    pub fn recent_success_rate(&self) -> f64 {
        self.recent_mean(|&(s, _)| if s { 1.0 } else { 0.0 })
    }

    /// Mean return of the last [`SUCCESS_WINDOW`] episodes (0 before any).
    pub fn recent_return(&self) -> f64 {
        self.recent_mean(|&(_, r)| r)
    }

    fn recent_mean(&self, f: impl Fn(&(bool, f64)) -> f64) -> f64 {
        let r = self.recent.lock().expect("counters lock");
        if r.is_empty() {
            0.0
        } else {
            r.iter().map(f).sum::<f64>() / r.len() as f64
        }
    }

    /// Records an evaluation made when the shards had counted `env_steps`.
    pub fn record_evaluation(&self, env_steps: u64, report: &EvalReport) {
        self.evaluations.fetch_add(1, Relaxed);
        self.last_eval_success.set(report.success_rate);
        self.last_eval_return.set(report.mean_return);
        self.last_eval_env_steps.store(env_steps, Relaxed);
        self.last_eval_success_unsolved
            .set(report.success_rate_unsolved.unwrap_or(f64::NAN));
        self.last_eval_plan_progress.set(report.mean_plan_progress);
        self.last_eval_box_displacement
            .set(report.mean_box_displacement);
        self.last_eval_final_distance
            .set(report.mean_final_distance);
        self.last_eval_started_solved.set(report.started_solved);
    }

    /// Records the policy lag of one training step (one writer: the rollout thread).
    pub fn record_policy_lag(&self, lag_updates: u64, age_steps: u64) {
        self.policy_lag_updates.store(lag_updates, Relaxed);
        self.policy_age_steps.store(age_steps, Relaxed);
        self.policy_steps.fetch_add(1, Relaxed);
        self.policy_lag_sum.add(lag_updates as f64);
        self.policy_age_sum.add(age_steps as f64);
    }

    /// Mean policy lag in updates and age in steps over the training steps
    /// acted with learned weights since start (0 before any).
    pub fn mean_policy_lag(&self) -> (f64, f64) {
        let n = self.policy_steps.load(Relaxed);
        if n == 0 {
            return (0.0, 0.0);
        }
        let n = n as f64;
        (self.policy_lag_sum.get() / n, self.policy_age_sum.get() / n)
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
    /// The agent of the run's group the actor runs.
    pub agent: u32,
}

/// The `l2e.v1.Agent` service of one actor.
#[derive(Debug, Clone)]
pub struct AgentService {
    counters: Arc<Counters>,
    identity: Arc<Identity>,
    started: Instant,
    rate: Arc<Mutex<StepRate>>,
}

/// Environment steps per second over the Status calls of the last
/// [`StepRate::WINDOW_S`] seconds (since start before there are two).
#[derive(Debug, Default)]
struct StepRate {
    seen: VecDeque<(Instant, u64)>,
}

impl StepRate {
    const WINDOW_S: f64 = 30.0;
    /// The most calls remembered, however often clients ask (a flood of
    /// Status calls shortens the window instead of growing the memory).
    const MAX_SEEN: usize = 256;

    fn record(&mut self, now: Instant, steps: u64, started: Instant) -> f64 {
        self.seen.push_back((now, steps));
        while self.seen.len() > Self::MAX_SEEN {
            self.seen.pop_front();
        }
        while self.seen.len() > 2
            && now.duration_since(self.seen[1].0).as_secs_f64() >= Self::WINDOW_S
        {
            self.seen.pop_front();
        }
        let (t0, s0) = match self.seen.front() {
            Some(&(t, s)) if now.duration_since(t).as_secs_f64() >= 1.0 => (t, s),
            _ => (started, 0),
        };
        let dt = now.duration_since(t0).as_secs_f64();
        if dt > 0.0 {
            steps.saturating_sub(s0) as f64 / dt
        } else {
            0.0
        }
    }
}

impl AgentService {
    /// A service reporting `counters`.
    pub fn new(counters: Arc<Counters>, identity: Identity) -> Self {
        AgentService {
            counters,
            identity: Arc::new(identity),
            started: Instant::now(),
            rate: Arc::default(),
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
            agent: id.agent,
            policy_lag_updates: c.policy_lag_updates.load(Relaxed),
            policy_age_steps: c.policy_age_steps.load(Relaxed),
        };
        let (lag_mean, age_mean) = c.mean_policy_lag();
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
            ("newest_weight_version", u(&c.newest_weight_version)),
            ("policy_lag_updates_mean", lag_mean),
            ("policy_age_steps_mean", age_mean),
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
            ("recent_return", c.recent_return()),
            (
                "env_steps_per_second",
                self.rate.lock().expect("rate lock").record(
                    Instant::now(),
                    c.env_steps.load(Relaxed),
                    self.started,
                ),
            ),
            ("last_evaluation_return", c.last_eval_return.get()),
            (
                "last_evaluation_success_rate_unsolved",
                c.last_eval_success_unsolved.get(),
            ),
            (
                "last_evaluation_plan_progress",
                c.last_eval_plan_progress.get(),
            ),
            (
                "last_evaluation_box_displacement",
                c.last_eval_box_displacement.get(),
            ),
            (
                "last_evaluation_final_distance",
                c.last_eval_final_distance.get(),
            ),
            (
                "last_evaluation_started_solved",
                c.last_eval_started_solved.get(),
            ),
        ]
        .into_iter()
        // a measure with no value (every episode started solved) is left out
        .filter(|(_, v)| !v.is_nan())
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        let labels = HashMap::from([
            ("scenario".to_owned(), id.scenario.clone()),
            ("shard".to_owned(), id.shard.to_string()),
            ("agent".to_owned(), id.agent.to_string()),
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
            latency_histograms: Default::default(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn recent_return_and_success_are_means_over_the_window() {
        let c = Counters::default();
        assert_eq!((c.recent_return(), c.recent_success_rate()), (0.0, 0.0));
        c.record_episode(true, 3.0);
        c.record_episode(false, 1.0);
        assert_eq!((c.recent_return(), c.recent_success_rate()), (2.0, 0.5));
        for _ in 0..SUCCESS_WINDOW {
            c.record_episode(false, 10.0);
        }
        assert_eq!((c.recent_return(), c.recent_success_rate()), (10.0, 0.0));
    }

    #[test]
    fn policy_lag_is_reported_now_and_as_a_mean() {
        let c = Arc::new(Counters::default());
        assert_eq!(c.mean_policy_lag(), (0.0, 0.0));
        c.record_policy_lag(300, 4);
        c.record_policy_lag(100, 0);
        assert_eq!(c.mean_policy_lag(), (200.0, 2.0));
        let identity = Identity {
            actor_id: "a".into(),
            instance: "actor-a".into(),
            evaluator: false,
            envs: 8,
            config_digest: "0".into(),
            scenario: "push-basic".into(),
            shard: 0,
            agent: 0,
        };
        let status = AgentService::new(c, identity).status();
        let Some(pb::status::Detail::Actor(a)) = status.detail else {
            panic!("actor detail")
        };
        assert_eq!((a.policy_lag_updates, a.policy_age_steps), (100, 0));
        assert_eq!(status.counters["policy_lag_updates_mean"], 200.0);
        assert_eq!(status.counters["policy_age_steps_mean"], 2.0);
    }

    #[test]
    fn step_rate_is_taken_over_the_recent_window() {
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        let mut r = StepRate::default();
        // the first call: the mean since start
        assert_eq!(r.record(at(10), 1000, t0), 100.0);
        assert_eq!(r.record(at(20), 2000, t0), 100.0);
        // faster now: the rate is over the last 30 s of calls, older ones drop out
        assert_eq!(r.record(at(40), 8000, t0), 7000.0 / 30.0);
        assert_eq!(r.record(at(70), 14_000, t0), 200.0);
        assert_eq!(r.record(at(100), 26_000, t0), 400.0);
        // a flood of calls within the window is bounded
        let t1 = at(100);
        for i in 0..10_000u64 {
            r.record(t1 + Duration::from_millis(i), 26_000 + i, t0);
        }
        assert!(r.seen.len() <= StepRate::MAX_SEEN, "{}", r.seen.len());
    }
}
