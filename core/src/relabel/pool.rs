//! The plan pool: plans of past episodes in a FIFO ring with stable ids.
//!
//! Every plan in a pool has the same length L and state dimension D (the
//! scenario's). Plans are stored back to back, row-major (state k's D numbers
//! are contiguous), in one flat ring buffer. That is the order the relabelling
//! kernel reads them in: it keeps a block of achieved goals in registers and
//! streams the plan states p_0, p_1, ... past them, broadcasting p_k,d for
//! d = 0..D in turn, so row-major is its preferred layout as well as the
//! natural one for callers.

use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::scenario::Scenario;
use rand::Rng;

/// Stable id of a plan in a [`PlanPool`]: ids count up from 0 in push order
/// and are never reused, so an id either names the plan it was returned for or
/// (once that plan has been evicted) nothing.
pub type PlanId = u64;

/// A bounded pool of plans with FIFO replacement.
#[derive(Debug, Clone)]
pub struct PlanPool {
    scenario: Scenario,
    plan_len: usize,
    dim: usize,
    capacity: usize,
    /// `min(pushed, capacity)` plans of `plan_len * dim` numbers; the plan
    /// with id `i` lives in slot `i % capacity`.
    data: Vec<f32>,
    /// The id the next push returns (= number of plans ever pushed).
    next: PlanId,
}

impl PlanPool {
    /// An empty pool for plans of `plan_len` states of `scenario`, holding at
    /// most `capacity` plans (the oldest is evicted when a push would exceed it).
    pub fn new(scenario: Scenario, plan_len: usize, capacity: usize) -> Result<Self> {
        if plan_len < 2 {
            return Err(Error::invalid(
                "plan_len",
                format!("a plan needs at least 2 states, got {plan_len}"),
            ));
        }
        if capacity == 0 {
            return Err(Error::invalid("pool.capacity", "must be at least 1"));
        }
        let dim = scenario.state_dim();
        if plan_len
            .checked_mul(dim)
            .and_then(|s| s.checked_mul(capacity))
            .is_none()
        {
            return Err(Error::invalid("pool.capacity", "pool size overflows"));
        }
        Ok(PlanPool {
            scenario,
            plan_len,
            dim,
            capacity,
            data: Vec::new(),
            next: 0,
        })
    }

    /// A pool holding exactly `plans` (flat, row-major, `plan_len * D` numbers
    /// each) with ids `0..plans.len()` in order; capacity = `plans.len()` (at least 1).
    pub fn from_plans(scenario: Scenario, plan_len: usize, plans: &[Vec<f32>]) -> Result<Self> {
        let mut pool = PlanPool::new(scenario, plan_len, plans.len().max(1))?;
        for (i, p) in plans.iter().enumerate() {
            pool.push(p).map_err(|e| match e {
                Error::Invalid { field, reason } => Error::Invalid {
                    field: field.replacen("plan", &format!("plans[{i}]"), 1),
                    reason,
                },
                other => other,
            })?;
        }
        Ok(pool)
    }

    /// Adds a plan (flat, row-major, `plan_len * D` finite numbers), evicting
    /// the oldest one when full, and returns its id.
    pub fn push(&mut self, plan: &[f32]) -> Result<PlanId> {
        let stride = self.stride();
        if plan.len() != stride {
            return Err(Error::invalid(
                "plan",
                format!(
                    "expected {} states of {} numbers ({stride} in all), got {} numbers",
                    self.plan_len,
                    self.dim,
                    plan.len()
                ),
            ));
        }
        if let Some(i) = plan.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("plan[{}][{}]", i / self.dim, i % self.dim),
                "not a finite number",
            ));
        }
        let id = self.next;
        let slot = self.slot(id);
        if slot * stride == self.data.len() {
            self.data.extend_from_slice(plan);
        } else {
            self.data[slot * stride..(slot + 1) * stride].copy_from_slice(plan);
        }
        self.next += 1;
        Ok(id)
    }

    /// Adds a validated [`Plan`]; it must be of this pool's scenario and length.
    pub fn push_plan(&mut self, plan: &Plan) -> Result<PlanId> {
        if plan.dim() != self.dim {
            return Err(Error::invalid(
                "plan",
                format!(
                    "state dimension {} does not match the pool's {}",
                    plan.dim(),
                    self.dim
                ),
            ));
        }
        self.push(plan.as_slice())
    }

    /// The plan with this id (row-major, `plan_len * D` numbers), or None if
    /// it was never pushed or has been evicted.
    #[inline]
    pub fn get(&self, id: PlanId) -> Option<&[f32]> {
        if id >= self.next || id < self.oldest_id() {
            return None;
        }
        let stride = self.stride();
        let slot = self.slot(id);
        Some(&self.data[slot * stride..(slot + 1) * stride])
    }

    /// Whether `id` names a plan currently in the pool.
    pub fn contains(&self, id: PlanId) -> bool {
        id < self.next && id >= self.oldest_id()
    }

    /// The id of the `i`-th oldest plan in the pool (`i < len()`).
    #[inline]
    pub fn id_at(&self, i: usize) -> Option<PlanId> {
        (i < self.len()).then(|| self.oldest_id() + i as PlanId)
    }

    /// Ids of the plans in the pool, oldest first.
    pub fn ids(&self) -> std::ops::Range<PlanId> {
        self.oldest_id()..self.next
    }

    /// Draws a plan id uniformly from the pool (None when empty).
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<PlanId> {
        let n = self.len();
        (n > 0).then(|| self.oldest_id() + rng.random_range(0..n) as PlanId)
    }

    /// Number of plans in the pool.
    pub fn len(&self) -> usize {
        (self.next.min(self.capacity as PlanId)) as usize
    }

    /// Whether the pool holds no plan.
    pub fn is_empty(&self) -> bool {
        self.next == 0
    }

    /// Most plans the pool holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Number of states L of every plan.
    pub fn plan_len(&self) -> usize {
        self.plan_len
    }

    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The scenario of the plans.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// Numbers per plan, `plan_len * D`.
    pub fn stride(&self) -> usize {
        self.plan_len * self.dim
    }

    fn oldest_id(&self) -> PlanId {
        self.next - self.len() as PlanId
    }

    fn slot(&self, id: PlanId) -> usize {
        (id % self.capacity as PlanId) as usize
    }
}

/// The id an episode's own plan has among [`Candidates`] before it joins the
/// pool (its pool id is known only when the episode is committed); no pool
/// ever reaches it.
pub const OWN_PLAN: PlanId = PlanId::MAX;

/// The plans a relabelling draws from: a pool's, or a pool's with the
/// episode's own plan pushed first (`replay.own_plan_joins_pool = "before"`,
/// as the published code does), seen as the pool would be after that push:
/// the own plan is [`OWN_PLAN`], and a full pool's oldest plan, which the
/// push would evict, is not drawn.
#[derive(Debug, Clone, Copy)]
pub struct Candidates<'a> {
    pool: &'a PlanPool,
    own: Option<&'a [f32]>,
}

impl<'a> Candidates<'a> {
    /// The pool's plans only.
    pub fn pool(pool: &'a PlanPool) -> Self {
        Candidates { pool, own: None }
    }

    /// The pool's plans and `own` (`plan_len * D` numbers, row-major) as if
    /// it had been pushed.
    pub fn with_own(pool: &'a PlanPool, own: &'a [f32]) -> Result<Self> {
        if own.len() != pool.stride() {
            return Err(Error::invalid(
                "own_plan",
                format!(
                    "expected {} numbers (the pool's plans), got {}",
                    pool.stride(),
                    own.len()
                ),
            ));
        }
        Ok(Candidates {
            pool,
            own: Some(own),
        })
    }

    /// The pool underneath.
    pub fn plans(&self) -> &'a PlanPool {
        self.pool
    }

    /// Whether the episode's own plan is a candidate.
    pub fn has_own(&self) -> bool {
        self.own.is_some()
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        match self.own {
            None => self.pool.len(),
            Some(_) => (self.pool.len() + 1).min(self.pool.capacity()),
        }
    }

    /// Whether there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Draws a candidate uniformly (None when there is none). Without the own
    /// plan this is [`PlanPool::sample`], draw for draw.
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<PlanId> {
        if self.own.is_none() {
            return self.pool.sample(rng);
        }
        let n = self.len();
        let k = rng.random_range(0..n);
        if k + 1 == n {
            return Some(OWN_PLAN);
        }
        // the push evicts a full pool's oldest plan
        let first = self.pool.oldest_id() + PlanId::from(self.pool.len() == self.pool.capacity());
        Some(first + k as PlanId)
    }

    /// The candidate with this id (the own plan for [`OWN_PLAN`]).
    #[inline]
    pub fn get(&self, id: PlanId) -> Option<&'a [f32]> {
        if id == OWN_PLAN {
            self.own
        } else {
            self.pool.get(id)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    fn plan(v: f32) -> Vec<f32> {
        vec![v; 3 * 2]
    }

    #[test]
    fn fifo_eviction_and_stable_ids() {
        let mut pool = PlanPool::new(Scenario::Maze, 3, 2).unwrap();
        assert!(pool.is_empty());
        let a = pool.push(&plan(1.0)).unwrap();
        let b = pool.push(&plan(2.0)).unwrap();
        assert_eq!((a, b), (0, 1));
        assert_eq!(pool.get(a).unwrap()[0], 1.0);
        let c = pool.push(&plan(3.0)).unwrap();
        assert_eq!(pool.len(), 2);
        assert_eq!(pool.get(a), None, "evicted");
        assert_eq!(pool.get(b).unwrap()[0], 2.0);
        assert_eq!(pool.get(c).unwrap()[0], 3.0);
        assert_eq!(pool.get(c + 1), None, "never pushed");
        assert_eq!(pool.ids(), 1..3);
        assert_eq!(pool.id_at(0), Some(1));
        assert_eq!(pool.id_at(2), None);
        let d = pool.push(&plan(4.0)).unwrap();
        assert_eq!(pool.get(d).unwrap(), &plan(4.0)[..]);
        assert!(!pool.contains(b) && pool.contains(c));
    }

    #[test]
    fn rejects_bad_plans() {
        let mut pool = PlanPool::new(Scenario::PushBasic, 2, 4).unwrap();
        let e = pool.push(&[0.0; 6]).unwrap_err();
        assert!(e.to_string().contains("expected 2 states of 6"), "{e}");
        let mut p = vec![0.0; 12];
        p[7] = f32::NAN;
        assert_eq!(
            pool.push(&p).unwrap_err(),
            Error::invalid("plan[1][1]", "not a finite number")
        );
        assert!(PlanPool::new(Scenario::Maze, 1, 4).is_err());
        assert!(PlanPool::new(Scenario::Maze, 5, 0).is_err());
        let e = PlanPool::from_plans(Scenario::Maze, 2, &[vec![0.0; 4], vec![0.0; 3]]).unwrap_err();
        assert!(e.to_string().contains("plans[1]"), "{e}");
    }

    #[test]
    fn candidates_with_the_own_plan_are_the_pool_after_its_push() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut pool = PlanPool::new(Scenario::Maze, 3, 3).unwrap();
        let own = plan(9.0);
        // an empty pool: the own plan is the only candidate
        let c = Candidates::with_own(&pool, &own).unwrap();
        assert_eq!((c.len(), c.sample(&mut rng)), (1, Some(OWN_PLAN)));
        assert_eq!(c.get(OWN_PLAN), Some(&own[..]));
        assert!(Candidates::pool(&pool).is_empty());
        for v in 0..3 {
            pool.push(&plan(v as f32)).unwrap();
        }
        // a full pool: its oldest plan (id 0) would be evicted by the push
        let c = Candidates::with_own(&pool, &own).unwrap();
        assert_eq!(c.len(), 3);
        let mut seen = HashMap::new();
        for _ in 0..3000 {
            *seen.entry(c.sample(&mut rng).unwrap()).or_insert(0) += 1;
        }
        let mut ids: Vec<PlanId> = seen.keys().copied().collect();
        ids.sort();
        assert_eq!(ids, vec![1, 2, OWN_PLAN]);
        assert!(seen.values().all(|&n| n > 800), "uniform: {seen:?}");
        // without the own plan: the pool's draws, unchanged
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
        for _ in 0..20 {
            assert_eq!(Candidates::pool(&pool).sample(&mut a), pool.sample(&mut b));
        }
        assert!(Candidates::with_own(&pool, &own[..5]).is_err());
    }

    #[test]
    fn from_plans_and_sampling() {
        let plans: Vec<Vec<f32>> = (0..5).map(|i| plan(i as f32)).collect();
        let pool = PlanPool::from_plans(Scenario::Maze, 3, &plans).unwrap();
        assert_eq!(pool.len(), 5);
        for (i, p) in plans.iter().enumerate() {
            assert_eq!(pool.get(i as PlanId).unwrap(), &p[..]);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = [false; 5];
        for _ in 0..200 {
            let id = pool.sample(&mut rng).unwrap();
            assert!(pool.contains(id));
            seen[id as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(
            PlanPool::new(Scenario::Maze, 3, 1)
                .unwrap()
                .sample(&mut rng),
            None
        );
    }
}
