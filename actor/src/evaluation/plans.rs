//! Where test episodes get their plans: the planner service (the evaluator), or a function of the start and seed (the baselines' loop, in-process planning).

use crate::env::EpisodeStart;
use crate::error::{Error, Result};
use crate::runtime::planner::{PlannedEpisode, PlannerClient, decode, problem};
use crate::runtime::status::Counters;
use crate::runtime::stop::Stop;
use l2e_core::encoder::PlanEncoder;
use l2e_core::{Plan, Scenario};
use l2e_proto::v1 as pb;
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;
use tokio::runtime::Handle;

/// Plans episode starts.
pub trait PlanSource {
    /// Plans `starts` (each with the seed of its planner stream), one result
    /// per start in order: the plan, or why there is none (the start is then
    /// redrawn). An error ends the evaluation.
    fn plan(
        &mut self,
        starts: Vec<(EpisodeStart, u64)>,
    ) -> Result<Vec<std::result::Result<PlannedEpisode, String>>>;
}

/// The planner service, called once per wave of starts as the actors call it
/// (problems built by [`problem`], plans validated and encoded by [`decode`]).
pub struct ServicePlanner<'a> {
    /// The client.
    pub client: &'a mut PlannerClient,
    /// The runtime the rollout thread blocks on.
    pub handle: &'a Handle,
    /// Ends a call that waits for the planner.
    pub stop: &'a Stop,
    /// Counts the calls and the time waited (`plan_calls`, `planner_wait_s`).
    pub counters: &'a Counters,
    /// The encoder of the policy's plan input.
    pub encoder: &'a PlanEncoder,
    /// The scenario.
    pub scenario: Scenario,
    /// Plan length L.
    pub length: usize,
    /// Intermediate keyframes (pushing; 0 for the default).
    pub keyframes: usize,
}

impl std::fmt::Debug for ServicePlanner<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServicePlanner")
            .field("client", &self.client)
            .field("scenario", &self.scenario)
            .field("length", &self.length)
            .finish_non_exhaustive()
    }
}

impl PlanSource for ServicePlanner<'_> {
    fn plan(
        &mut self,
        starts: Vec<(EpisodeStart, u64)>,
    ) -> Result<Vec<std::result::Result<PlannedEpisode, String>>> {
        let problems = starts
            .iter()
            .map(|(start, seed)| problem(self.scenario, start, self.length, self.keyframes, *seed))
            .collect();
        let t0 = Instant::now();
        let (client, stop) = (&mut *self.client, self.stop);
        let results = self.handle.block_on(async {
            tokio::select! {
                r = client.plan_batch(problems, stop) => r,
                () = stop.raised() => Err(Error::Stopped),
            }
        });
        self.counters.planner_wait_s.add(t0.elapsed().as_secs_f64());
        self.counters.plan_calls.fetch_add(1, Relaxed);
        results?
            .into_iter()
            .map(|r| match r {
                Ok(p) => decode(self.scenario, p, self.encoder).map(Ok),
                Err(reason) => Ok(Err(reason)),
            })
            .collect()
    }
}

/// Plans from a function of the start and the seed (`Err`: no plan, redraw).
pub struct FnPlanner<F> {
    plan_for: F,
    encoder: Option<PlanEncoder>,
}

impl<F> std::fmt::Debug for FnPlanner<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnPlanner")
            .field("encoder", &self.encoder)
            .finish_non_exhaustive()
    }
}

impl<F> FnPlanner<F>
where
    F: FnMut(&EpisodeStart, u64) -> std::result::Result<Plan, String>,
{
    /// Plans from `plan_for`; with `encoder`, each plan's encoding is filled
    /// in (what a policy sees; controllers read the plan alone).
    pub fn new(plan_for: F, encoder: Option<PlanEncoder>) -> Self {
        FnPlanner { plan_for, encoder }
    }
}

impl<F> PlanSource for FnPlanner<F>
where
    F: FnMut(&EpisodeStart, u64) -> std::result::Result<Plan, String>,
{
    fn plan(
        &mut self,
        starts: Vec<(EpisodeStart, u64)>,
    ) -> Result<Vec<std::result::Result<PlannedEpisode, String>>> {
        starts
            .iter()
            .map(|(start, seed)| match (self.plan_for)(start, *seed) {
                Ok(plan) => planned(plan, self.encoder.as_ref()).map(Ok),
                Err(reason) => Ok(Err(reason)),
            })
            .collect()
    }
}

/// A plan as an episode carries it, its encoding filled in by `encoder` when there is one.
fn planned(plan: Plan, encoder: Option<&PlanEncoder>) -> Result<PlannedEpisode> {
    let mut encoding = Vec::new();
    if let Some(e) = encoder {
        e.encode(&plan, &mut encoding).map_err(|e| Error::Plan {
            episode: 0,
            message: format!("the plan cannot be encoded: {e}"),
        })?;
    }
    let message = pb::Plan {
        length: plan.len() as u32,
        dim: plan.dim() as u32,
        encoding,
        keyframes: plan.keyframes().iter().flatten().copied().collect(),
        states: plan.as_slice().to_vec(),
        id: None,
    };
    Ok(PlannedEpisode { message, plan })
}
