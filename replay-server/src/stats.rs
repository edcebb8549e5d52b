//! Shard counters, relabelling latency quantiles, recent success rate, per-actor counts and the rate limiter, for Status.

use crate::error::Error;
use crate::rate::RateLimiter;
use crate::store::Store;
use l2e_core::config::RunConfig;
use l2e_core::relabel::Strategy;
use l2e_proto::v1 as pb;
use l2e_runtime::latency::Latency;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tracing::debug;

/// Relabelling times kept for the quantiles.
const LATENCY_WINDOW: usize = 4096;
/// Episodes the recent success rate is over.
const SUCCESS_WINDOW: usize = 100;

/// Counters of one shard.
#[derive(Debug)]
pub struct Stats {
    shard_id: u32,
    /// The rate limiter.
    pub limiter: RateLimiter,
    episodes: AtomicU64,
    real: AtomicU64,
    relabelled: AtomicU64,
    inserted: AtomicU64,
    /// Real transitions inserted since start (restored as the stored real
    /// transitions: what eviction removed before a restart is not counted).
    env_steps: AtomicU64,
    evicted: AtomicU64,
    duplicates: AtomicU64,
    rejected: AtomicU64,
    samples_served: AtomicU64,
    relabelled_served: AtomicU64,
    batches_served: AtomicU64,
    /// Episodes waiting for a relabelling worker.
    pub queue_depth: AtomicU64,
    relabel_ms: Mutex<VecDeque<f64>>,
    /// Every relabelling's time since start, for the histogram.
    relabel_latency: Latency,
    recent: Mutex<VecDeque<bool>>,
    actors: Mutex<HashMap<Arc<str>, u64>>,
    /// What opening the log found (cut tail, damaged regions skipped).
    recovery: Mutex<crate::wal::Recovery>,
}

/// The per-actor maps of one Status answer, and how many actors there are in all.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ActorMaps {
    /// By actor id, the sequence after the highest received.
    pub next_sequence: HashMap<String, u64>,
    /// By actor id, episodes stored since start.
    pub episodes: HashMap<String, u64>,
    /// Distinct actor ids the shard knows.
    pub known: u64,
}

impl Stats {
    /// Zero counters and the limiter of `run.replay()` (its batch units turned
    /// into transitions with `replay.batch_size`).
    pub fn new(shard_id: u32, run: &RunConfig) -> Self {
        let r = run.replay();
        let b = r.batch_size as f64;
        Stats {
            shard_id,
            limiter: RateLimiter::new(
                r.rate_limiter,
                r.samples_per_insert * b,
                r.rate_tolerance * b,
                r.min_size as u64,
            ),
            episodes: AtomicU64::new(0),
            real: AtomicU64::new(0),
            relabelled: AtomicU64::new(0),
            inserted: AtomicU64::new(0),
            env_steps: AtomicU64::new(0),
            evicted: AtomicU64::new(0),
            duplicates: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            samples_served: AtomicU64::new(0),
            relabelled_served: AtomicU64::new(0),
            batches_served: AtomicU64::new(0),
            queue_depth: AtomicU64::new(0),
            relabel_ms: Mutex::new(VecDeque::new()),
            relabel_latency: Latency::default(),
            recent: Mutex::new(VecDeque::new()),
            actors: Mutex::new(HashMap::new()),
            recovery: Mutex::new(crate::wal::Recovery::default()),
        }
    }

    /// Records a stored episode and the store's contents after it.
    pub fn stored(&self, actor: &Arc<str>, steps: u64, success: bool, store: &Store, evicted: u64) {
        self.inserted.fetch_add(1, Relaxed);
        self.env_steps.fetch_add(steps, Relaxed);
        self.evicted.fetch_add(evicted, Relaxed);
        self.episodes.store(store.episodes_len() as u64, Relaxed);
        self.real.store(store.real(), Relaxed);
        self.relabelled.store(store.relabelled(), Relaxed);
        let mut recent = self.recent.lock().expect("stats lock");
        if recent.len() == SUCCESS_WINDOW {
            recent.pop_front();
        }
        recent.push_back(success);
        drop(recent);
        *self
            .actors
            .lock()
            .expect("stats lock")
            .entry(actor.clone())
            .or_default() += 1;
    }

    /// Restore: per-actor insert counts, the environment steps of a snapshot
    /// (0 for a snapshot written before they were kept: the stored real
    /// transitions stand in) and the store's contents.
    pub fn restore(&self, counts: HashMap<Arc<str>, u64>, env_steps: u64, store: &Store) {
        self.inserted.store(counts.values().sum(), Relaxed);
        let steps = if env_steps > 0 {
            env_steps
        } else {
            store.real()
        };
        self.env_steps.store(steps, Relaxed);
        self.evicted.store(store.evicted(), Relaxed);
        self.episodes.store(store.episodes_len() as u64, Relaxed);
        self.real.store(store.real(), Relaxed);
        self.relabelled.store(store.relabelled(), Relaxed);
        *self.actors.lock().expect("stats lock") = counts;
    }

    /// Records what opening the log found, for Status.
    pub fn recovered(&self, r: &crate::wal::Recovery) {
        *self.recovery.lock().expect("stats lock") = *r;
    }

    /// Episodes inserted per actor.
    pub fn actor_counts(&self) -> HashMap<Arc<str>, u64> {
        self.actors.lock().expect("stats lock").clone()
    }

    /// Records a duplicate insert.
    pub fn duplicate(&self) {
        self.duplicates.fetch_add(1, Relaxed);
    }

    /// Records a rejected insert.
    pub fn reject(&self, e: &Error) {
        self.rejected.fetch_add(1, Relaxed);
        debug!(shard = self.shard_id, error = %e, "episode rejected");
    }

    /// Records the time one relabelling took.
    pub fn relabelled_in(&self, d: Duration) {
        self.relabel_latency.record(d);
        let mut q = self.relabel_ms.lock().expect("stats lock");
        if q.len() == LATENCY_WINDOW {
            q.pop_front();
        }
        q.push_back(d.as_secs_f64() * 1e3);
    }

    /// Records one served batch.
    pub fn sampled(&self, rows: u64, relabelled: u64) {
        self.samples_served.fetch_add(rows, Relaxed);
        self.relabelled_served.fetch_add(relabelled, Relaxed);
        self.batches_served.fetch_add(1, Relaxed);
    }

    /// Real transitions stored.
    pub fn stored_real(&self) -> u64 {
        self.real.load(Relaxed)
    }
    /// Real transitions stored since the run began (evicted ones included): the environment steps.
    pub fn env_steps(&self) -> u64 {
        self.env_steps.load(Relaxed)
    }
    /// Episodes stored.
    pub fn stored_episodes(&self) -> u64 {
        self.episodes.load(Relaxed)
    }

    fn quantile(&self, q: f64) -> f64 {
        let mut v: Vec<f64> = self
            .relabel_ms
            .lock()
            .expect("stats lock")
            .iter()
            .copied()
            .collect();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f64::total_cmp);
        let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        v[i]
    }

    /// The Status message (`actors`: the per-actor maps, already bounded).
    pub fn status(
        &self,
        uptime_seconds: f64,
        store: &Store,
        pool_len: usize,
        strategy: Strategy,
        run: &RunConfig,
        actors: ActorMaps,
    ) -> pb::Status {
        let replay = self.replay_status(store, pool_len, strategy, actors);
        let counters = self.counters(&replay, store, pool_len);
        let labels = HashMap::from([
            ("scenario".to_owned(), run.scenario().name().to_owned()),
            ("strategy".to_owned(), strategy.to_string()),
            ("shard".to_owned(), self.shard_id.to_string()),
        ]);
        pb::Status {
            role: pb::Role::Replay as i32,
            version: env!("CARGO_PKG_VERSION").to_owned(),
            uptime_seconds,
            config_digest: run.digest(),
            counters,
            labels,
            instance: format!("replay-{}", self.shard_id),
            latency_histograms: HashMap::from([(
                l2e_runtime::latency::RELABEL.to_owned(),
                self.relabel_latency.snapshot(),
            )]),
            detail: Some(pb::status::Detail::Replay(replay)),
        }
    }

    /// The shard's own Status detail: the store, the counters, the rate
    /// limiter, the recent success rate and the per-actor maps.
    fn replay_status(
        &self,
        store: &Store,
        pool_len: usize,
        strategy: Strategy,
        actors: ActorMaps,
    ) -> pb::ReplayStatus {
        let recent = self.recent.lock().expect("stats lock");
        let success = if recent.is_empty() {
            0.0
        } else {
            recent.iter().filter(|&&s| s).count() as f64 / recent.len() as f64
        };
        drop(recent);
        pb::ReplayStatus {
            shard_id: self.shard_id,
            episodes: store.episodes_len() as u64,
            real_transitions: store.real(),
            relabelled_transitions: store.relabelled(),
            episodes_inserted: self.inserted.load(Relaxed),
            episodes_evicted: self.evicted.load(Relaxed),
            duplicates: self.duplicates.load(Relaxed),
            rejected: self.rejected.load(Relaxed),
            samples_served: self.samples_served.load(Relaxed),
            batches_served: self.batches_served.load(Relaxed),
            relabel_p50_ms: self.quantile(0.5),
            relabel_p99_ms: self.quantile(0.99),
            rate_limiter: Some(self.limiter.state(self.env_steps())),
            recent_success_rate: success,
            actor_episodes: actors.episodes,
            capacity_transitions: store.capacity(),
            relabel_queue_depth: self.queue_depth.load(Relaxed) as u32,
            plan_pool_size: pool_len as u64,
            strategy: strategy.to_string(),
            actor_next_sequence: actors.next_sequence,
            actors_known: actors.known,
            agent: 0,
            tables: Vec::new(),
        }
    }

    /// `Status.counters`: the detail's numbers and the memory, rate-limiter
    /// and WAL-recovery figures.
    fn counters(
        &self,
        replay: &pb::ReplayStatus,
        store: &Store,
        pool_len: usize,
    ) -> HashMap<String, f64> {
        let mem = store.memory();
        let waits = self.limiter.waits();
        let recovery = *self.recovery.lock().expect("stats lock");
        [
            ("episodes", replay.episodes as f64),
            ("transitions", replay.real_transitions as f64),
            ("relabelled", replay.relabelled_transitions as f64),
            ("episodes_inserted", replay.episodes_inserted as f64),
            ("env_steps", self.env_steps.load(Relaxed) as f64),
            ("episodes_evicted", replay.episodes_evicted as f64),
            ("duplicates", replay.duplicates as f64),
            ("rejected", replay.rejected as f64),
            ("samples_served", replay.samples_served as f64),
            (
                "relabelled_served",
                self.relabelled_served.load(Relaxed) as f64,
            ),
            ("batches_served", replay.batches_served as f64),
            ("plan_pool_size", pool_len as f64),
            ("stored_plans", store.plans().len() as f64),
            ("real_bytes", mem.real_bytes as f64),
            ("relabelled_bytes", mem.relabelled_bytes as f64),
            ("rate_limiter_insert_waits", waits.inserts as f64),
            ("rate_limiter_insert_wait_seconds", waits.insert_seconds),
            ("rate_limiter_sample_waits", waits.samples as f64),
            ("rate_limiter_sample_wait_seconds", waits.sample_seconds),
            ("wal_cut_bytes", recovery.cut_bytes as f64),
            ("wal_damaged_regions", recovery.damaged_regions as f64),
            ("wal_damaged_bytes", recovery.damaged_bytes as f64),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect()
    }
}
