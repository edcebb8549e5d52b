//! Replay strategies (reference section 3): the plan pool, the vectorised
//! FV-RS returns kernel, S^uni / S^bias plan relabelling and HER goal relabelling.
//!
//! The replay server keeps one [`PlanPool`] per shard and one [`Relabeler`]
//! per worker thread and calls [`Relabeler::relabel`] once per inserted
//! episode; the result ([`Relabelling`]) is compact: plan ids with their
//! returns and per-step rewards, or (transition, goal step) pairs for HER.
//! `l2e relabel` scores given candidates with [`Relabeler::candidate_returns`]
//! and picks with [`select_biased`]; `l2e bench` times them (l2e-bench's `relabel`).

mod bias;
mod her;
pub mod kernel;
mod pool;
mod relabeler;
mod strategy;

#[cfg(test)]
mod props;

pub use bias::select_biased;
pub use her::{MAX_HER_STEPS, goal_reached, her_pairs};
pub use kernel::KernelKind;
pub use pool::{Candidates, OWN_PLAN, PlanId, PlanPool};
pub use relabeler::Relabeler;
pub use strategy::{
    GoalPair, GoalRelabelling, HerGoals, PlanRelabelling, Relabelling, StepIdx, Strategy,
};
