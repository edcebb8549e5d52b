//! Validation of inserted episodes: shapes, finite numbers, scenario, limits; every error names the field.

use crate::error::{Error, Result};
use crate::limits::Limits;
use crate::store::Layout;
use l2e_core::encoder::PlanEncoder;
use l2e_proto::v1 as pb;

/// A validated episode, its arrays moved out of the message.
#[derive(Debug, Clone, PartialEq)]
pub struct Validated {
    /// First half of the idempotency key.
    pub actor_id: String,
    /// Second half of the idempotency key.
    pub sequence: u64,
    /// Transitions T.
    pub steps: usize,
    /// Plan states, L x D.
    pub plan_states: Vec<f32>,
    /// The plan's encoding (the episode's own, or computed here when empty).
    pub encoding: Vec<f32>,
    /// (T + 1) x obs_dim.
    pub observations: Vec<f32>,
    /// T x action_dim.
    pub actions: Vec<f32>,
    /// T x goal_dim.
    pub achieved: Vec<f32>,
    /// Whether the last transition is terminal.
    pub terminated: bool,
    /// Whether the goal was reached.
    pub success: bool,
    /// Version of the weights the actor ran (kept in the log for staleness analysis).
    pub weights_version: u64,
}

/// The core scenario of a protocol scenario value; unknown values are an error.
pub fn core_scenario(value: i32) -> Result<l2e_core::Scenario> {
    l2e_proto::conv::core_scenario(value)
        .map_err(|e| Error::invalid("Episode.scenario", e.to_string()))
}

fn dim(field: &str, got: u32, want: usize) -> Result<()> {
    if got as usize == want {
        Ok(())
    } else {
        Err(Error::invalid(
            format!("Episode.{field}"),
            format!("is {got}, the shard's scenario has {want}"),
        ))
    }
}

fn finite(field: &str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            format!("{field}[{i}]"),
            "not a finite number",
        )),
    }
}

/// Checks `ep` against the shard's layout and limits and moves its arrays out.
pub fn validate(
    mut ep: pb::Episode,
    layout: &Layout,
    encoder: &PlanEncoder,
    limits: &Limits,
) -> Result<Validated> {
    limits.check_arrival(&ep)?;
    let scenario = check_scenario(&ep, layout)?;
    ep.validate()?;
    let steps = ep.steps as usize;
    if steps > limits.max_steps {
        return Err(Error::invalid(
            "Episode.steps",
            format!("{steps} exceed the limit of {}", limits.max_steps),
        ));
    }
    dim("obs_dim", ep.obs_dim, layout.obs_dim)?;
    dim("action_dim", ep.action_dim, layout.action_dim)?;
    dim("goal_dim", ep.goal_dim, layout.goal_dim)?;
    let mut plan = ep.plan.take().expect("validated");
    check_plan_shape(&plan, layout)?;
    finite("Episode.plan.states", &plan.states)?;
    finite("Episode.plan.encoding", &plan.encoding)?;
    finite("Episode.observations", &ep.observations)?;
    finite("Episode.actions", &ep.actions)?;
    finite("Episode.achieved_goals", &ep.achieved_goals)?;
    let encoding = plan_encoding(scenario, &mut plan, layout, encoder)?;
    Ok(Validated {
        actor_id: ep.actor_id,
        sequence: ep.sequence,
        steps,
        plan_states: plan.states,
        encoding,
        observations: ep.observations,
        actions: ep.actions,
        achieved: ep.achieved_goals,
        terminated: ep.terminated,
        success: ep.success,
        weights_version: ep.weights_version,
    })
}

/// The episode's scenario, which must be the shard's.
fn check_scenario(ep: &pb::Episode, layout: &Layout) -> Result<l2e_core::Scenario> {
    let scenario = core_scenario(ep.scenario)?;
    if scenario != layout.scenario {
        return Err(Error::invalid(
            "Episode.scenario",
            format!("a {scenario} episode sent to a {} shard", layout.scenario),
        ));
    }
    Ok(scenario)
}

/// The plan's state width and length, which must be the shard's.
fn check_plan_shape(plan: &pb::Plan, layout: &Layout) -> Result<()> {
    if plan.dim as usize != layout.goal_dim {
        return Err(Error::invalid(
            "Episode.plan.dim",
            format!(
                "is {}, the shard's scenario has {}",
                plan.dim, layout.goal_dim
            ),
        ));
    }
    if plan.length as usize != layout.plan_len {
        return Err(Error::invalid(
            "Episode.plan.length",
            format!(
                "is {}, the shard's plans have {} states",
                plan.length, layout.plan_len
            ),
        ));
    }
    Ok(())
}

/// The plan's encoding: the episode's own (of the shard's width, moved out), or computed here when it sent none.
fn plan_encoding(
    scenario: l2e_core::Scenario,
    plan: &mut pb::Plan,
    layout: &Layout,
    encoder: &PlanEncoder,
) -> Result<Vec<f32>> {
    if plan.encoding.is_empty() {
        let core = l2e_proto::conv::core_plan(scenario, plan)
            .map_err(|e| Error::invalid("Episode.plan", e.to_string()))?;
        let mut out = Vec::with_capacity(layout.enc_dim);
        encoder.encode(&core, &mut out).map_err(|e| {
            Error::invalid(
                "Episode.plan.encoding",
                format!("is empty and cannot be computed: {e}"),
            )
        })?;
        Ok(out)
    } else if plan.encoding.len() != layout.enc_dim {
        Err(Error::invalid(
            "Episode.plan.encoding",
            format!(
                "has {} values, expected {}",
                plan.encoding.len(),
                layout.enc_dim
            ),
        ))
    } else {
        Ok(std::mem::take(&mut plan.encoding))
    }
}
