//! The candidate plan pool of a shard: the core [`PlanPool`] with each plan's encoding beside it and an id offset.

use crate::error::{Error, Result};
use l2e_core::relabel::{PlanId, PlanPool};

/// The candidate plan pool with each plan's encoding beside it. Pool ids
/// are the core pool's ids plus `offset` (non-zero after a snapshot restore,
/// whose pool starts at its oldest plan).
#[derive(Debug)]
pub(crate) struct Pool {
    pub(crate) plans: PlanPool,
    enc: Vec<f32>,
    pub(crate) enc_dim: usize,
    pub(crate) offset: PlanId,
}

impl Pool {
    pub(crate) fn new(plans: PlanPool, enc_dim: usize, offset: PlanId) -> Self {
        Pool {
            plans,
            enc: Vec::new(),
            enc_dim,
            offset,
        }
    }
    pub(crate) fn next_id(&self) -> PlanId {
        self.plans.ids().end + self.offset
    }
    /// Ids of the plans in the pool, oldest first.
    pub(crate) fn ids(&self) -> std::ops::Range<PlanId> {
        let r = self.plans.ids();
        r.start + self.offset..r.end + self.offset
    }
    fn slot(&self, internal: PlanId) -> usize {
        (internal % self.plans.capacity() as u64) as usize
    }
    pub(crate) fn contains(&self, id: PlanId) -> bool {
        id.checked_sub(self.offset)
            .is_some_and(|i| self.plans.contains(i))
    }
    pub(crate) fn get(&self, id: PlanId) -> Option<(&[f32], &[f32])> {
        let internal = id.checked_sub(self.offset)?;
        let states = self.plans.get(internal)?;
        let s = self.slot(internal) * self.enc_dim;
        Some((states, &self.enc[s..s + self.enc_dim]))
    }
    pub(crate) fn push(&mut self, states: &[f32], enc: &[f32]) -> Result<PlanId> {
        if enc.len() != self.enc_dim {
            return Err(Error::internal("encoding width"));
        }
        let internal = self.plans.push(states)?;
        let s = self.slot(internal) * self.enc_dim;
        if s == self.enc.len() {
            self.enc.extend_from_slice(enc);
        } else {
            self.enc[s..s + self.enc_dim].copy_from_slice(enc);
        }
        Ok(internal + self.offset)
    }
}
