//! Episode storage: each episode once, relabelled copies as compact references, refcounted plans, FIFO eviction and uniform sampling.
//!
//! An episode of T transitions is stored once (T + 1 observations, T actions,
//! T achieved goals, the id of its own plan). Its relabelled copies are
//! references: S^uni / S^bias keep one plan id per copy (a copy is the whole
//! episode replayed with that plan), HER keeps one (transition, goal step)
//! pair per relabelled transition. Rewards are never stored: a sampled row's
//! reward is recomputed from the achieved goal and the row's plan with the
//! same [`RewardFn`] the relabeler used (bit-equal to it).
//!
//! Plans referenced by stored episodes live in a refcounted table keyed by
//! their plan-pool id, so a plan stays available after it leaves the
//! candidate pool and is dropped with its last reference.
//!
//! Sampling is uniform over every stored transition, real and relabelled: a
//! [`Fenwick`] tree holds each episode's weight (T + its relabelled
//! transitions) in a ring of slots indexed by episode id.

use crate::error::{Error, Result};
use crate::fenwick::Fenwick;
use l2e_core::config::{CapacityCounts, HerReward, TimeLimitDone};
use l2e_core::relabel::{GoalPair, PlanId, goal_reached};
use l2e_core::reward::is_success;
use l2e_core::{RewardFn, Scenario};
use l2e_proto::conv::extend_le_bytes;
use rand::Rng;
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;

/// What the policy sees beside the observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputMode {
    /// The plan's encoding (plan replay and no replay).
    Plan,
    /// A goal ([`Scenario::goal_dim`] wide: the box position, or the maze
    /// position): the plan's last state's for real transitions, an achieved
    /// goal's for HER copies (the HER baselines).
    Goal,
}

/// The shapes every stored episode of a shard has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// The shard's scenario.
    pub scenario: Scenario,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// Achieved-goal and plan-state width D.
    pub goal_dim: usize,
    /// Plan length L.
    pub plan_len: usize,
    /// Plan encoding width.
    pub enc_dim: usize,
    /// What follows the observation in a sampled row.
    pub mode: InputMode,
    /// What HER copies are rewarded for.
    pub her_reward: HerReward,
    /// Which copies end in a terminal transition at the time limit.
    pub time_limit_done: TimeLimitDone,
}

impl Layout {
    /// Width of one sampled obs row: observation plus encoding (or goal).
    pub fn row_width(&self) -> usize {
        self.obs_dim
            + match self.mode {
                InputMode::Plan => self.enc_dim,
                InputMode::Goal => self.scenario.goal_dim(),
            }
    }

    /// Whether row `step` of an episode of `steps` transitions is terminal as
    /// `source` (the `done` column): the last transition of a terminated
    /// episode in every copy; of one that ran out of time (every episode
    /// that is not terminated: the environments end only at their time
    /// limit) in the real copy only with `time_limit_done = "real"`.
    pub fn done(&self, terminated: bool, step: usize, steps: usize, source: Source) -> bool {
        step + 1 == steps
            && (terminated
                || (source == Source::Real && self.time_limit_done == TimeLimitDone::Real))
    }
}

/// The relabelled copies of one episode, as references.
#[derive(Debug, Clone, PartialEq)]
pub enum Copies {
    /// No relabelled copy.
    None,
    /// One plan id per copy of the whole episode.
    Plans(Box<[PlanId]>),
    /// One (transition, goal step) pair per relabelled transition.
    Goals(Box<[GoalPair]>),
}

impl Copies {
    /// Relabelled transitions these copies stand for, for an episode of `steps`.
    pub fn transitions(&self, steps: usize) -> u64 {
        match self {
            Copies::None => 0,
            Copies::Plans(ids) => (ids.len() * steps) as u64,
            Copies::Goals(pairs) => pairs.len() as u64,
        }
    }
}

/// One stored episode.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredEpisode {
    /// Shard-local episode id, counting up in insertion order.
    pub eid: u64,
    /// First half of the idempotency key.
    pub actor_id: Arc<str>,
    /// Second half of the idempotency key.
    pub sequence: u64,
    /// Number of transitions T.
    pub steps: usize,
    /// Pool id of the episode's own plan.
    pub plan_id: PlanId,
    /// (T + 1) x obs_dim.
    pub observations: Box<[f32]>,
    /// T x action_dim.
    pub actions: Box<[f32]>,
    /// T x goal_dim.
    pub achieved: Box<[f32]>,
    /// Whether the last transition is terminal.
    pub terminated: bool,
    /// Whether the goal was reached.
    pub success: bool,
    /// The relabelled copies.
    pub copies: Copies,
}

impl StoredEpisode {
    /// Real transitions (T).
    pub fn real(&self) -> u64 {
        self.steps as u64
    }
    /// Relabelled transitions.
    pub fn relabelled(&self) -> u64 {
        self.copies.transitions(self.steps)
    }
    fn plan_refs(&self) -> impl Iterator<Item = PlanId> + '_ {
        let copies: &[PlanId] = match &self.copies {
            Copies::Plans(ids) => ids,
            _ => &[],
        };
        std::iter::once(self.plan_id).chain(copies.iter().copied())
    }
}

/// A plan referenced by stored episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanEntry {
    /// L x D states, row-major.
    pub states: Box<[f32]>,
    /// The encoding the policy sees.
    pub encoding: Box<[f32]>,
    /// Number of references (own plan or copy) from stored episodes.
    pub refs: u32,
}

/// Where one sampled row came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The real transition, with the episode's own plan.
    Real,
    /// A plan-relabelled copy with this plan.
    Plan(PlanId),
    /// A HER copy whose goal is the achieved goal after this step.
    Goal(usize),
}

/// One sampled row's provenance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Row {
    /// The episode.
    pub eid: u64,
    /// The transition index t.
    pub t: usize,
    /// Which copy.
    pub source: Source,
}

/// A sampled batch as little-endian f32 byte columns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Rows B.
    pub rows: usize,
    /// Width of an obs row.
    pub obs_dim: usize,
    /// Width of an action row.
    pub action_dim: usize,
    /// B x obs_dim.
    pub obs: Vec<u8>,
    /// B x action_dim.
    pub action: Vec<u8>,
    /// B.
    pub reward: Vec<u8>,
    /// B x obs_dim.
    pub next_obs: Vec<u8>,
    /// B, 1.0 for terminal transitions.
    pub done: Vec<u8>,
    /// Rows that are relabelled copies.
    pub relabelled: usize,
    /// Where each row came from (filled on request, for tests).
    pub provenance: Vec<Row>,
}

/// Bytes the store holds, split between real and relabelled experience.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MemoryUsage {
    /// Episode arrays and headers, their own plans, index entries.
    pub real_bytes: u64,
    /// Copy references and the plans only copies reference.
    pub relabelled_bytes: u64,
}

/// The contents of one shard.
#[derive(Debug, Clone)]
pub struct Store {
    layout: Layout,
    reward: RewardFn,
    capacity: u64,
    counts: CapacityCounts,
    episodes: VecDeque<StoredEpisode>,
    next_eid: u64,
    weights: Fenwick,
    plans: HashMap<PlanId, PlanEntry>,
    real: u64,
    relabelled: u64,
    evicted: u64,
}

/// Looks a plan up outside the store (in the candidate pool): states and encoding.
pub type PlanLookup<'a> = dyn Fn(PlanId) -> Option<(&'a [f32], &'a [f32])> + 'a;

impl Store {
    /// An empty store of `capacity` transitions counted as `counts`.
    pub fn new(
        layout: Layout,
        reward: RewardFn,
        capacity: usize,
        counts: CapacityCounts,
    ) -> Result<Self> {
        if capacity == 0 {
            return Err(Error::Config {
                reason: "replay.capacity per shard must be at least 1".into(),
            });
        }
        if reward.scenario() != layout.scenario {
            return Err(Error::internal("reward and layout scenarios differ"));
        }
        // the ring of weight slots grows (doubling) with the live episodes
        let slots = 64;
        Ok(Store {
            layout,
            reward,
            capacity: capacity as u64,
            counts,
            episodes: VecDeque::new(),
            next_eid: 0,
            weights: Fenwick::new(slots),
            plans: HashMap::new(),
            real: 0,
            relabelled: 0,
            evicted: 0,
        })
    }

    /// The shapes of stored episodes.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// Episodes stored.
    pub fn episodes_len(&self) -> usize {
        self.episodes.len()
    }
    /// Stored episodes, oldest first.
    pub fn episodes(&self) -> impl Iterator<Item = &StoredEpisode> {
        self.episodes.iter()
    }
    /// The stored episode with this id.
    pub fn episode(&self, eid: u64) -> Option<&StoredEpisode> {
        let first = self.episodes.front()?.eid;
        let i = eid.checked_sub(first)? as usize;
        self.episodes.get(i)
    }
    /// Real transitions stored.
    pub fn real(&self) -> u64 {
        self.real
    }
    /// Relabelled transitions stored.
    pub fn relabelled(&self) -> u64 {
        self.relabelled
    }
    /// Episodes evicted so far.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }
    /// Id the next inserted episode gets.
    pub fn next_eid(&self) -> u64 {
        self.next_eid
    }
    /// Restore: the id the next inserted episode gets and the evictions so far
    /// (only on an empty store).
    pub(crate) fn reset_counters(&mut self, next_eid: u64, evicted: u64) {
        debug_assert!(self.episodes.is_empty());
        self.next_eid = next_eid;
        self.evicted = evicted;
    }
    /// Capacity in transitions.
    pub fn capacity(&self) -> u64 {
        self.capacity
    }
    /// The plan table.
    pub fn plans(&self) -> &HashMap<PlanId, PlanEntry> {
        &self.plans
    }
    /// Whether the plan table holds `id`.
    pub fn has_plan(&self, id: PlanId) -> bool {
        self.plans.contains_key(&id)
    }
    /// Transitions counted against the capacity.
    pub fn counted(&self) -> u64 {
        match self.counts {
            CapacityCounts::All => self.real + self.relabelled,
            CapacityCounts::Real => self.real,
        }
    }

    /// Stores `ep` (its `eid` is assigned here and returned), taking plans the
    /// table lacks from `lookup`; plan copies whose plan is found nowhere are
    /// dropped. Evicts the oldest episodes first until the new one fits.
    /// Fails, touching nothing, when the episode's own plan is found nowhere.
    pub fn insert(&mut self, mut ep: StoredEpisode, lookup: &PlanLookup<'_>) -> Result<u64> {
        if !self.plans.contains_key(&ep.plan_id) && lookup(ep.plan_id).is_none() {
            return Err(Error::internal(format!(
                "plan {} of the episode is neither stored nor in the pool",
                ep.plan_id
            )));
        }
        if let Copies::Plans(ids) = &ep.copies {
            let kept: Vec<PlanId> = ids
                .iter()
                .copied()
                .filter(|&id| self.plans.contains_key(&id) || lookup(id).is_some())
                .collect();
            if kept.len() != ids.len() {
                ep.copies = Copies::Plans(kept.into_boxed_slice());
            }
        }
        // references first, so that evicting older episodes keeps shared plans
        for id in ep.plan_refs() {
            match self.plans.get_mut(&id) {
                Some(e) => e.refs += 1,
                None => {
                    let (states, encoding) = lookup(id).expect("checked above");
                    self.plans.insert(
                        id,
                        PlanEntry {
                            states: states.into(),
                            encoding: encoding.into(),
                            refs: 1,
                        },
                    );
                }
            }
        }
        let cost = match self.counts {
            CapacityCounts::All => ep.real() + ep.relabelled(),
            CapacityCounts::Real => ep.real(),
        };
        while !self.episodes.is_empty() && self.counted() + cost > self.capacity {
            self.evict_oldest();
        }
        if self.episodes.len() + 1 > self.weights.len() {
            self.grow_slots();
        }
        ep.eid = self.next_eid;
        self.next_eid += 1;
        let slot = self.slot(ep.eid);
        self.weights.set(slot, ep.real() + ep.relabelled());
        self.real += ep.real();
        self.relabelled += ep.relabelled();
        let eid = ep.eid;
        self.episodes.push_back(ep);
        Ok(eid)
    }

    /// Evicts the oldest episode and drops plans no longer referenced.
    pub fn evict_oldest(&mut self) -> Option<StoredEpisode> {
        let ep = self.episodes.pop_front()?;
        let slot = self.slot(ep.eid);
        self.weights.set(slot, 0);
        self.real -= ep.real();
        self.relabelled -= ep.relabelled();
        self.evicted += 1;
        for id in ep.plan_refs() {
            if let Some(e) = self.plans.get_mut(&id) {
                e.refs -= 1;
                if e.refs == 0 {
                    self.plans.remove(&id);
                }
            }
        }
        Some(ep)
    }

    /// Doubles the ring of weight slots, re-placing every live episode.
    fn grow_slots(&mut self) {
        let mut w = Fenwick::new(self.weights.len() * 2);
        let n = w.len() as u64;
        for ep in &self.episodes {
            w.set((ep.eid % n) as usize, ep.real() + ep.relabelled());
        }
        self.weights = w;
    }

    fn slot(&self, eid: u64) -> usize {
        (eid % self.weights.len() as u64) as usize
    }

    /// Draws `rows` transitions uniformly over everything stored into `out`
    /// (cleared first); with `provenance` it records where each row came from.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        rows: usize,
        out: &mut Batch,
        provenance: bool,
    ) -> Result<()> {
        let total = self.weights.total();
        if total == 0 {
            return Err(Error::internal("sampling an empty store"));
        }
        let l = &self.layout;
        let width = l.row_width();
        out.rows = rows;
        out.obs_dim = width;
        out.action_dim = l.action_dim;
        out.relabelled = 0;
        for col in [&mut out.obs, &mut out.next_obs] {
            col.clear();
            col.reserve(rows * width * 4);
        }
        out.action.clear();
        out.action.reserve(rows * l.action_dim * 4);
        out.reward.clear();
        out.done.clear();
        out.provenance.clear();
        let first = self.episodes.front().map_or(0, |e| e.eid);
        let n = self.weights.len();
        for _ in 0..rows {
            let u = rng.random_range(0..total);
            let (slot, off) = self.weights.find(u).expect("u < total");
            let idx = (slot + n - (first % n as u64) as usize) % n;
            let ep = &self.episodes[idx];
            debug_assert_eq!(self.slot(ep.eid), slot);
            let off = off as usize;
            let t = ep.steps;
            let (step, source) = if off < t {
                (off, Source::Real)
            } else {
                let r = off - t;
                match &ep.copies {
                    Copies::Plans(ids) => (r % t, Source::Plan(ids[r / t])),
                    Copies::Goals(pairs) => {
                        let p = pairs[r];
                        (usize::from(p.transition), Source::Goal(usize::from(p.goal)))
                    }
                    Copies::None => {
                        return Err(Error::internal("weight beyond the real transitions"));
                    }
                }
            };
            if source != Source::Real {
                out.relabelled += 1;
            }
            let reward = self.write_row(ep, step, source, out)?;
            extend_le_bytes(&mut out.reward, &[reward]);
            let done = f32::from(u8::from(l.done(ep.terminated, step, t, source)));
            extend_le_bytes(&mut out.done, &[done]);
            if provenance {
                out.provenance.push(Row {
                    eid: ep.eid,
                    t: step,
                    source,
                });
            }
        }
        Ok(())
    }

    /// Appends obs, action and next obs of one row; returns its reward.
    fn write_row(
        &self,
        ep: &StoredEpisode,
        t: usize,
        source: Source,
        out: &mut Batch,
    ) -> Result<f32> {
        let l = &self.layout;
        let (od, ad, gd) = (l.obs_dim, l.action_dim, l.goal_dim);
        let missing = |id| Error::internal(format!("dangling reference to plan {id}"));
        let own = self
            .plans
            .get(&ep.plan_id)
            .ok_or_else(|| missing(ep.plan_id))?;
        let achieved = &ep.achieved[t * gd..(t + 1) * gd];
        let (cond, reward): (&[f32], f32) = match (l.mode, source) {
            (InputMode::Plan, Source::Real) => {
                (&own.encoding, self.plan_reward(&own.states, ep, t))
            }
            (InputMode::Plan, Source::Plan(id)) => {
                let p = self.plans.get(&id).ok_or_else(|| missing(id))?;
                (&p.encoding, self.plan_reward(&p.states, ep, t))
            }
            (InputMode::Goal, Source::Real) => {
                let last = &own.states[(l.plan_len - 1) * gd..];
                (
                    l.scenario.goal_of(last),
                    f32::from(u8::from(is_success(l.scenario, achieved, last))),
                )
            }
            (InputMode::Goal, Source::Goal(g)) => {
                let pair = GoalPair {
                    transition: t as u16,
                    goal: g as u16,
                };
                let hit = match l.her_reward {
                    HerReward::Relabelled => goal_reached(l.scenario, &ep.achieved, pair),
                    // the published maze's reward: success against the real goal
                    HerReward::RealGoal => {
                        is_success(l.scenario, achieved, &own.states[(l.plan_len - 1) * gd..])
                    }
                };
                (
                    l.scenario.goal_of(&ep.achieved[g * gd..(g + 1) * gd]),
                    f32::from(u8::from(hit)),
                )
            }
            _ => return Err(Error::internal("copy kind does not match the input mode")),
        };
        extend_le_bytes(&mut out.obs, &ep.observations[t * od..(t + 1) * od]);
        extend_le_bytes(&mut out.obs, cond);
        extend_le_bytes(&mut out.action, &ep.actions[t * ad..(t + 1) * ad]);
        extend_le_bytes(
            &mut out.next_obs,
            &ep.observations[(t + 1) * od..(t + 2) * od],
        );
        extend_le_bytes(&mut out.next_obs, cond);
        Ok(reward)
    }

    /// The FV-RS reward of step `t` of `ep` under `plan`, as the relabeler computes it.
    pub fn plan_reward(&self, plan: &[f32], ep: &StoredEpisode, t: usize) -> f32 {
        let gd = self.layout.goal_dim;
        let prev = (t > 0).then(|| &ep.achieved[(t - 1) * gd..t * gd]);
        self.reward
            .reward(plan, prev, &ep.achieved[t * gd..(t + 1) * gd])
    }

    /// Bytes held, split between real and relabelled experience.
    pub fn memory(&self) -> MemoryUsage {
        let f = std::mem::size_of::<f32>() as u64;
        let entry = |e: &PlanEntry| {
            (std::mem::size_of::<PlanEntry>() + std::mem::size_of::<PlanId>()) as u64
                + (e.states.len() + e.encoding.len()) as u64 * f
        };
        let mut m = MemoryUsage::default();
        let mut own = HashSet::new();
        for ep in &self.episodes {
            own.insert(ep.plan_id);
            m.real_bytes += (std::mem::size_of::<StoredEpisode>() + 2 * std::mem::size_of::<u64>())
                as u64
                + (ep.observations.len() + ep.actions.len() + ep.achieved.len()) as u64 * f
                + ep.actor_id.len() as u64;
            m.relabelled_bytes += match &ep.copies {
                Copies::None => 0,
                Copies::Plans(ids) => (ids.len() * std::mem::size_of::<PlanId>()) as u64,
                Copies::Goals(pairs) => (pairs.len() * std::mem::size_of::<GoalPair>()) as u64,
            };
        }
        for (id, e) in &self.plans {
            if own.contains(id) {
                m.real_bytes += entry(e);
            } else {
                m.relabelled_bytes += entry(e);
            }
        }
        m
    }

    /// Checks every invariant (tests): refcounts equal the references, no
    /// dangling or unreferenced plan, weights and counters agree, capacity kept.
    pub fn check_invariants(&self) -> Result<()> {
        let mut refs: HashMap<PlanId, u32> = HashMap::new();
        let (mut real, mut relabelled) = (0, 0);
        for (i, ep) in self.episodes.iter().enumerate() {
            if i > 0 && ep.eid != self.episodes[i - 1].eid + 1 {
                return Err(Error::internal("episode ids are not contiguous"));
            }
            for id in ep.plan_refs() {
                *refs.entry(id).or_default() += 1;
            }
            if self.weights.get(self.slot(ep.eid)) != ep.real() + ep.relabelled() {
                return Err(Error::internal(format!(
                    "weight of episode {} is wrong",
                    ep.eid
                )));
            }
            if let Copies::Goals(pairs) = &ep.copies
                && pairs.iter().any(|p| {
                    usize::from(p.transition) >= ep.steps || usize::from(p.goal) >= ep.steps
                })
            {
                return Err(Error::internal("goal pair out of range"));
            }
            real += ep.real();
            relabelled += ep.relabelled();
        }
        if (real, relabelled) != (self.real, self.relabelled) {
            return Err(Error::internal("transition counters disagree"));
        }
        if self.weights.total() != real + relabelled {
            return Err(Error::internal("sampling weights disagree"));
        }
        for (id, n) in &refs {
            match self.plans.get(id) {
                None => return Err(Error::internal(format!("dangling reference to plan {id}"))),
                Some(e) if e.refs != *n => {
                    return Err(Error::internal(format!(
                        "plan {id} has refcount {} for {n} references",
                        e.refs
                    )));
                }
                Some(_) => {}
            }
        }
        if self.plans.len() != refs.len() {
            return Err(Error::internal("the plan table holds unreferenced plans"));
        }
        if self.episodes.len() > 1 && self.counted() > self.capacity {
            return Err(Error::internal("over capacity"));
        }
        Ok(())
    }
}
