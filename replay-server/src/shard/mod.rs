//! One replay shard: validation, relabelling against the plan pool, the commit path (log, pool, store), restore and sampling.
//!
//! Locks, always taken in this order: `commit` (one insert commits at a
//! time, so the log order is the pool's push order and the store's insert
//! order), `pool` (relabellers read it for a whole relabelling; commits push
//! to it), `store` (samplers read it for one batch; commits write it).
//! Everything here is blocking and runs on the relabelling workers or on
//! blocking threads, never on the async runtime's workers.

use crate::config::ShardConfig;
use crate::error::{Error, Result};
use crate::stats::Stats;
use crate::store::{Batch, InputMode, Layout, Store};
use crate::validate::{Validated, validate};
use crate::wal::{Recovery, Wal, WalRecord, kind};
use l2e_core::config::OwnPlanJoins;
use l2e_core::encoder::PlanEncoder;
use l2e_core::relabel::{Candidates, OWN_PLAN, PlanId, PlanPool, Relabeler, Relabelling, Strategy};
use l2e_core::{RewardFn, Scenario};
use l2e_proto::v1 as pb;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::{Mutex, RwLock};
use std::time::Instant;

mod dedup;
mod pool;
mod restore;

use dedup::Dedup;
pub(crate) use pool::Pool;

thread_local! {
    /// One relabeler per worker thread, reused across episodes.
    static RELABELER: RefCell<Option<Relabeler>> = const { RefCell::new(None) };
}

/// The outcome of one insert.
#[derive(Debug)]
pub enum Outcome {
    /// Stored with this episode id.
    Stored(u64),
    /// The idempotency key was seen before; nothing changed.
    Duplicate,
    /// The episode is invalid; nothing changed.
    Rejected(Error),
}

/// What [`Shard::arrive`] noted for one episode.
#[derive(Debug)]
pub struct Arrival {
    actor: String,
    next: u64,
    previous: Option<u64>,
}

/// An insert's outcome with the shard's contents after it.
#[derive(Debug)]
pub struct InsertResult {
    /// What happened.
    pub outcome: Outcome,
    /// Episodes stored after the insert.
    pub stored_episodes: u64,
    /// Real transitions stored after the insert.
    pub stored_transitions: u64,
}

#[derive(Debug)]
struct Commit {
    wal: Option<Wal>,
    generation: u64,
    dedup: Dedup,
}

/// One replay shard.
#[derive(Debug)]
pub struct Shard {
    config: ShardConfig,
    layout: Layout,
    strategy: Strategy,
    reward: RewardFn,
    encoder: PlanEncoder,
    commit: Mutex<Commit>,
    /// By actor, one past the highest sequence received (stored or not yet:
    /// waiting for the rate limiter or a relabelling worker).
    received: Mutex<HashMap<String, u64>>,
    pool: RwLock<Pool>,
    store: RwLock<Store>,
    /// Counters for Status.
    pub stats: Stats,
    recovery: Recovery,
}

/// FNV-1a 64 (the `fnv` crate's) of the parts, each followed by a 0xff byte, for per-episode relabelling seeds.
fn mix(parts: &[&[u8]]) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    for p in parts {
        h.write(p);
        h.write_u8(0xff);
    }
    h.finish()
}

impl Shard {
    /// Opens a shard: builds the empty store and pool and, with a data
    /// directory, restores every logged episode (cutting a torn tail).
    pub fn open(config: ShardConfig) -> Result<Shard> {
        config.validate()?;
        let run = &config.run.clone();
        let scenario: Scenario = run.scenario();
        let replay = run.replay();
        let strategy = replay.strategy;
        let layout = Layout {
            scenario,
            obs_dim: scenario.obs_dim(),
            action_dim: scenario.action_dim(),
            goal_dim: scenario.state_dim(),
            plan_len: run.plan().length,
            enc_dim: run.encoding_dim(),
            mode: if matches!(strategy, Strategy::Her { .. }) {
                InputMode::Goal
            } else {
                InputMode::Plan
            },
            her_reward: run.replay().her_reward,
            time_limit_done: run.replay().time_limit_done,
        };
        let reward = run.reward_fn();
        let store = Store::new(
            layout,
            reward,
            config.shard_capacity(),
            replay.capacity_counts,
        )?;
        let pool = Pool::new(
            PlanPool::new(scenario, layout.plan_len, replay.pool_capacity)?,
            layout.enc_dim,
            0,
        );
        let mut shard = Shard {
            encoder: run.plan_encoder(),
            layout,
            strategy,
            reward,
            received: Mutex::new(HashMap::new()),
            commit: Mutex::new(Commit {
                wal: None,
                generation: 0,
                dedup: Dedup::default(),
            }),
            pool: RwLock::new(pool),
            store: RwLock::new(store),
            stats: Stats::new(config.shard_id, run),
            recovery: Recovery::default(),
            config,
        };
        if let Some(dir) = shard.config.data_dir.clone() {
            shard.restore(&dir)?;
            if shard.recovery.damaged_regions > 0 {
                // the renumbered contents become the snapshot, and the damaged
                // generation (its original copied beside it) is retired
                shard.snapshot()?;
            }
        }
        // every id with stored keys counts towards --max-actor-ids from the start
        let restored: HashMap<String, u64> = shard
            .commit
            .get_mut()
            .expect("commit lock")
            .dedup
            .next_sequences()
            .map(|(id, next)| (id.to_owned(), next))
            .collect();
        *shard.received.get_mut().expect("received lock") = restored;
        Ok(shard)
    }

    /// The configuration.
    pub fn config(&self) -> &ShardConfig {
        &self.config
    }
    /// The shapes of stored episodes and sampled rows.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// The replay strategy.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }
    /// The reward function rows are scored with.
    pub fn reward_fn(&self) -> &RewardFn {
        &self.reward
    }
    /// What opening the log found.
    pub fn recovery(&self) -> Recovery {
        self.recovery
    }
    /// Runs `f` with the store read-locked.
    pub fn with_store<T>(&self, f: impl FnOnce(&Store) -> T) -> T {
        f(&self.store.read().expect("store lock"))
    }
    /// Plans in the candidate pool.
    pub fn pool_len(&self) -> usize {
        self.pool.read().expect("pool lock").plans.len()
    }
    /// Ids of the plans in the candidate pool, oldest first.
    pub fn pool_ids(&self) -> std::ops::Range<PlanId> {
        self.pool.read().expect("pool lock").ids()
    }
    /// Real transitions stored now.
    pub fn stored_real(&self) -> u64 {
        self.stats.stored_real()
    }

    /// Adds plans (states, encoding) to the candidate pool without episodes,
    /// for benchmarks; refused on a durable shard (the log could not replay it).
    pub fn push_pool_plans<'a>(
        &self,
        plans: impl IntoIterator<Item = (&'a [f32], &'a [f32])>,
    ) -> Result<()> {
        let commit = self.commit.lock().expect("commit lock");
        if commit.wal.is_some() {
            return Err(Error::Config {
                reason: "cannot seed the plan pool of a durable shard".into(),
            });
        }
        let mut pool = self.pool.write().expect("pool lock");
        for (states, enc) in plans {
            pool.push(states, enc)?;
        }
        Ok(())
    }

    fn result(&self, outcome: Outcome) -> InsertResult {
        InsertResult {
            outcome,
            stored_episodes: self.stats.stored_episodes(),
            stored_transitions: self.stats.stored_real(),
        }
    }

    /// Admits `ep` as it arrives, before it waits for the rate limiter and a
    /// relabelling worker: checks what needs none of its arrays (size, actor
    /// id, sequence, the bound on distinct actors) and, if it passes, notes
    /// its sequence so that Status's `actor_next_sequence` counts it at once
    /// and an actor restarted under the same id meanwhile never reuses its
    /// key. A refused episode leaves nothing behind; one rejected later is
    /// taken back with [`Shard::forget_arrival`].
    pub fn arrive(&self, ep: &pb::Episode) -> Result<Arrival> {
        self.admit(ep).inspect_err(|e| self.stats.reject(e))
    }

    fn admit(&self, ep: &pb::Episode) -> Result<Arrival> {
        let limits = &self.config.limits;
        limits.check_arrival(ep)?;
        let mut received = self.received.lock().expect("received lock");
        let previous = received.get(&ep.actor_id).copied();
        if previous.is_none() && received.len() >= limits.max_actor_ids {
            return Err(Error::exhausted(
                "Episode.actor_id",
                format!(
                    "{} actor ids are known, a new one is refused",
                    received.len()
                ),
                "--max-actor-ids",
                limits.max_actor_ids,
            ));
        }
        let next = ep.sequence + 1;
        received.insert(ep.actor_id.clone(), previous.map_or(next, |p| p.max(next)));
        Ok(Arrival {
            actor: ep.actor_id.clone(),
            next,
            previous,
        })
    }

    /// Takes back what [`Shard::arrive`] noted for an episode that was then
    /// rejected, unless a later episode of the same actor has moved it on.
    pub fn forget_arrival(&self, arrival: Arrival) {
        let mut received = self.received.lock().expect("received lock");
        if received.get(&arrival.actor) == Some(&arrival.next) {
            match arrival.previous {
                Some(p) => {
                    received.insert(arrival.actor, p);
                }
                None => {
                    received.remove(&arrival.actor);
                }
            }
        }
    }

    /// Validates, relabels and stores one episode (blocking; on a worker).
    /// `Err` only for failures of the shard itself (the log); bad episodes
    /// are `Outcome::Rejected`.
    pub fn insert_blocking(&self, ep: pb::Episode) -> Result<InsertResult> {
        if self
            .commit
            .lock()
            .expect("commit lock")
            .dedup
            .contains(&ep.actor_id, ep.sequence)
        {
            self.stats.duplicate();
            return Ok(self.result(Outcome::Duplicate));
        }
        let v = match validate(ep, &self.layout, &self.encoder, &self.config.limits) {
            Ok(v) => v,
            Err(e) => {
                self.stats.reject(&e);
                return Ok(self.result(Outcome::Rejected(e)));
            }
        };
        let started = Instant::now();
        let relabelling = match self.relabel(&v) {
            Ok(r) => r,
            Err(e) => {
                self.stats.reject(&e);
                return Ok(self.result(Outcome::Rejected(e)));
            }
        };
        self.stats.relabelled_in(started.elapsed());
        let outcome = self.commit_validated(v, relabelling)?;
        Ok(self.result(outcome))
    }

    /// Relabels against the pool as it is now (read-locked throughout), with
    /// the episode's own plan among the candidates when
    /// `replay.own_plan_joins_pool = "before"` (its copies carry [`OWN_PLAN`]
    /// until the commit gives the plan its pool id).
    fn relabel(&self, v: &Validated) -> Result<Relabelling> {
        let pool = self.pool.read().expect("pool lock");
        let candidates = match self.config.run.replay().own_plan_joins_pool {
            OwnPlanJoins::Before => Candidates::with_own(&pool.plans, &v.plan_states)
                .map_err(|e| Error::invalid("Episode.plan.states", e.to_string()))?,
            OwnPlanJoins::After => Candidates::pool(&pool.plans),
        };
        if self.strategy.uses_plans() && candidates.is_empty() {
            // the shard's first episode has no past plans to be replayed with
            return Ok(Relabelling::None);
        }
        let seed = mix(&[
            &self.config.seed().to_le_bytes(),
            &self.config.shard_id.to_le_bytes(),
            v.actor_id.as_bytes(),
            &v.sequence.to_le_bytes(),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        RELABELER.with(|cell| {
            let mut cell = cell.borrow_mut();
            let rl = match cell.as_mut() {
                Some(rl) if rl.reward_fn() == &self.reward => rl,
                _ => cell.insert(Relabeler::new(self.reward)),
            };
            let mut r = rl.relabel_among(self.strategy, &v.achieved, &candidates, &mut rng)?;
            if let Relabelling::Plans(p) = &mut r {
                p.plan_ids
                    .iter_mut()
                    .filter(|id| **id != OWN_PLAN)
                    .for_each(|id| *id += pool.offset);
            }
            Ok(r)
        })
    }

    /// Logs and stores a relabelled episode (one commit at a time).
    fn commit_validated(&self, v: Validated, relabelling: Relabelling) -> Result<Outcome> {
        let mut commit = self.commit.lock().expect("commit lock");
        if commit.dedup.contains(&v.actor_id, v.sequence) {
            self.stats.duplicate();
            return Ok(Outcome::Duplicate);
        }
        let (plan_id, rec_kind, copy_plans, goal_pairs) = {
            let pool = self.pool.read().expect("pool lock");
            let store = self.store.read().expect("store lock");
            let plan_id = pool.next_id();
            match relabelling {
                Relabelling::None => (plan_id, kind::NONE, vec![], vec![]),
                Relabelling::Plans(p) => {
                    // a plan that left the pool while this episode was relabelled
                    // (and that no stored episode keeps) is dropped here, so the
                    // log records only copies a replay can resolve; copies with
                    // the episode's own plan take the id it gets now
                    let ids = p
                        .plan_ids
                        .into_iter()
                        .map(|id| if id == OWN_PLAN { plan_id } else { id })
                        .filter(|&id| id == plan_id || store.has_plan(id) || pool.contains(id))
                        .collect();
                    (plan_id, kind::PLANS, ids, vec![])
                }
                Relabelling::Goals(g) => {
                    let pairs = g
                        .pairs
                        .iter()
                        .map(|p| (u32::from(p.transition) << 16) | u32::from(p.goal))
                        .collect();
                    (plan_id, kind::GOALS, vec![], pairs)
                }
            }
        };
        let rec = WalRecord {
            episode: Some(pb::Episode {
                actor_id: v.actor_id,
                sequence: v.sequence,
                scenario: pb::Scenario::from(self.layout.scenario) as i32,
                plan: Some(pb::Plan {
                    length: self.layout.plan_len as u32,
                    dim: self.layout.goal_dim as u32,
                    states: v.plan_states,
                    encoding: v.encoding,
                    keyframes: vec![],
                    id: Some(plan_id),
                }),
                steps: v.steps as u32,
                obs_dim: self.layout.obs_dim as u32,
                observations: v.observations,
                action_dim: self.layout.action_dim as u32,
                actions: v.actions,
                goal_dim: self.layout.goal_dim as u32,
                achieved_goals: v.achieved,
                success: v.success,
                terminated: v.terminated,
                weights_version: v.weights_version,
                ..Default::default()
            }),
            plan_id,
            kind: rec_kind,
            copy_plans,
            goal_pairs,
        };
        if let Some(wal) = commit.wal.as_mut() {
            wal.append(&rec)?;
        }
        let mut pool = self.pool.write().expect("pool lock");
        let mut store = self.store.write().expect("store lock");
        let eid = Self::apply(&self.stats, rec, &mut pool, &mut store, &mut commit.dedup)?;
        drop((store, pool, commit));
        self.stats.limiter.wake();
        Ok(Outcome::Stored(eid))
    }

    /// Applies one logged episode to pool, store and keys (commit and restore).
    fn apply(
        stats: &Stats,
        mut rec: WalRecord,
        pool: &mut Pool,
        store: &mut Store,
        dedup: &mut Dedup,
    ) -> Result<u64> {
        let bad = |what: &str| Error::Wal {
            path: "record".into(),
            reason: what.into(),
        };
        let ep = rec
            .episode
            .as_mut()
            .ok_or_else(|| bad("record without an episode"))?;
        let plan = ep.plan.take().ok_or_else(|| bad("record without a plan"))?;
        let plan_id = pool.next_id();
        if plan_id != rec.plan_id {
            return Err(bad("plan ids out of order"));
        }
        let (actor, success, steps) = (
            dedup.insert(&ep.actor_id, ep.sequence),
            ep.success,
            u64::from(ep.steps),
        );
        let stored = Self::stored_episode(rec, actor.clone(), plan_id)?;
        let evicted_before = store.evicted();
        // the store takes its plans before the own plan's push can evict one from the pool
        let own = (&plan.states[..], &plan.encoding[..]);
        let eid = store.insert(stored, &|id| {
            if id == plan_id {
                Some(own)
            } else {
                pool.get(id)
            }
        })?;
        pool.push(&plan.states, &plan.encoding)?;
        stats.stored(
            &actor,
            steps,
            success,
            store,
            store.evicted() - evicted_before,
        );
        Ok(eid)
    }

    /// Draws one batch of `rows` transitions (blocking; off the runtime).
    pub fn sample_blocking(
        &self,
        rng: &mut ChaCha8Rng,
        rows: usize,
        out: &mut Batch,
        provenance: bool,
    ) -> Result<()> {
        self.store
            .read()
            .expect("store lock")
            .sample(rng, rows, out, provenance)?;
        self.stats.sampled(rows as u64, out.relabelled as u64);
        Ok(())
    }

    /// Flushes the log to disk.
    pub fn sync(&self) -> Result<()> {
        match self.commit.lock().expect("commit lock").wal.as_mut() {
            Some(wal) => wal.sync(),
            None => Ok(()),
        }
    }

    /// Whether the shard logs its episodes.
    pub fn is_durable(&self) -> bool {
        self.config.data_dir.is_some()
    }

    /// The Status message.
    pub fn status(&self, uptime_seconds: f64, actor_id: &str) -> pb::Status {
        let pool_len = self.pool_len();
        let actors = self.actor_maps(actor_id);
        let store = self.store.read().expect("store lock");
        self.stats.status(
            uptime_seconds,
            &store,
            pool_len,
            self.strategy,
            &self.config.run,
            actors,
        )
    }

    /// The per-actor maps of Status: the one actor asked for, or at most
    /// `--status-max-actors` of them (the first by id) when none is.
    fn actor_maps(&self, actor_id: &str) -> crate::stats::ActorMaps {
        let mut next_sequence: HashMap<String, u64> =
            self.received.lock().expect("received lock").clone();
        for (id, next) in self
            .commit
            .lock()
            .expect("commit lock")
            .dedup
            .next_sequences()
        {
            let n = next_sequence.entry(id.to_owned()).or_default();
            *n = (*n).max(next);
        }
        let known = next_sequence.len() as u64;
        let mut episodes = self.stats.actor_counts();
        if actor_id.is_empty() {
            let mut ids: Vec<&String> = next_sequence.keys().collect();
            ids.sort_unstable();
            let keep: std::collections::HashSet<String> = ids
                .into_iter()
                .take(self.config.limits.status_max_actors)
                .cloned()
                .collect();
            next_sequence.retain(|id, _| keep.contains(id));
            episodes.retain(|id, _| keep.contains(&**id));
        } else {
            next_sequence.retain(|id, _| id == actor_id);
            episodes.retain(|id, _| &**id == actor_id);
        }
        crate::stats::ActorMaps {
            next_sequence,
            episodes: episodes
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            known,
        }
    }
}
