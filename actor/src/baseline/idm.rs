//! Plan execution with an inverse dynamics model (reference section 7): the pure-Rust forward pass of phi(s, s') -> a and the controller that acts with phi(s, p_{k+1}).
//!
//! The model file is `l2e-idm-v1` (`l2e_core::formats::idm`, written by `l2e-train idm`):
//! `u = [s, s' - s]`, `x = (u - input_mean) / input_std`, ReLU layers `layers.{i}`, a
//! linear last layer, `a = y * output_std + output_mean`. The controller takes
//! the plan state p_k nearest the achieved goal (as [`PlanExecution`] does)
//! and builds s' from p_{k+1} (p_k's successor, the last state at the end of
//! the plan): for pushing the 6-D plan state followed by a flat box
//! orientation, the identity quaternion (1, 0, 0, 0).
//!
//! [`PlanExecution`]: super::plan_exec::PlanExecution

use l2e_core::formats::idm::{IDM_LAYERS, IdmHeader};
use l2e_core::formats::tensors::open;
use l2e_core::nn::{DenseMlp, Standardise};
use l2e_core::reward::nearest;
use l2e_core::{Plan, Scenario};

use crate::baseline::plan_exec::Controller;
use crate::error::{Error, Result};

/// The identity quaternion (w, x, y, z): a box lying flat.
pub const FLAT: [f32; 4] = [1.0, 0.0, 0.0, 0.0];

fn weights(e: l2e_core::Error) -> Error {
    Error::Weights {
        reason: e.to_string(),
    }
}

/// A trained inverse dynamics model phi(s, s') -> a.
#[derive(Debug, Clone)]
pub struct InverseDynamics {
    obs_dim: usize,
    action_dim: usize,
    input: Standardise,
    output: Standardise,
    net: DenseMlp,
    x: Vec<f32>,
    xs: Vec<f32>,
    scratch: Vec<f32>,
    y: Vec<f32>,
}

impl InverseDynamics {
    /// Reads and validates an `l2e-idm-v1` file; errors name the tensor or metadata key.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let (md, st) = open(bytes, "idm").map_err(weights)?;
        let header = IdmHeader::from_metadata(&md).map_err(weights)?;
        let (obs_dim, action_dim) = (header.obs_dim, header.action_dim);
        let input = Standardise::read(&st, "input", 2 * obs_dim).map_err(weights)?;
        let output = Standardise::read(&st, "output", action_dim).map_err(weights)?;
        let net = DenseMlp::read(&st, IDM_LAYERS, &header.sizes(), false).map_err(weights)?;
        Ok(InverseDynamics {
            obs_dim,
            action_dim,
            input,
            output,
            net,
            x: Vec::with_capacity(2 * obs_dim),
            xs: Vec::with_capacity(2 * obs_dim),
            scratch: Vec::new(),
            y: Vec::with_capacity(action_dim),
        })
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// phi(obs, next_obs) into `out`.
    pub fn predict(&mut self, obs: &[f32], next_obs: &[f32], out: &mut [f32]) -> Result<()> {
        for (what, len, want) in [
            ("obs", obs.len(), self.obs_dim),
            ("next_obs", next_obs.len(), self.obs_dim),
            ("action", out.len(), self.action_dim),
        ] {
            if len != want {
                return Err(Error::BadLength {
                    what,
                    expected: want,
                    got: len,
                });
            }
        }
        self.x.clear();
        self.x.extend_from_slice(obs);
        self.x.extend(next_obs.iter().zip(obs).map(|(b, a)| b - a));
        self.input.apply(&self.x, &mut self.xs);
        self.net.forward(&self.xs, &mut self.scratch, &mut self.y);
        self.output.invert(&mut self.y);
        out.copy_from_slice(&self.y);
        Ok(())
    }
}

/// The observation a plan state stands for: the state itself, followed for
/// pushing by the flat box orientation [`FLAT`].
pub fn plan_state_observation(scenario: Scenario, state: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend_from_slice(state);
    if scenario.is_push() {
        out.extend_from_slice(&FLAT);
    }
}

/// Reference section 7's "plan execution with an inverse dynamics model".
#[derive(Debug, Clone)]
pub struct IdmController {
    model: InverseDynamics,
    scenario: Scenario,
    obs: Vec<f32>,
    target: Vec<f32>,
}

impl IdmController {
    /// A controller for `scenario` with a trained model whose widths fit it.
    pub fn new(model: InverseDynamics, scenario: Scenario) -> Result<Self> {
        if model.obs_dim != scenario.obs_dim() || model.action_dim != scenario.action_dim() {
            return Err(Error::Weights {
                reason: format!(
                    "the idm maps {} -> {} values, {scenario} needs {} -> {}",
                    model.obs_dim,
                    model.action_dim,
                    scenario.obs_dim(),
                    scenario.action_dim()
                ),
            });
        }
        Ok(IdmController {
            model,
            scenario,
            obs: Vec::with_capacity(scenario.obs_dim()),
            target: Vec::with_capacity(scenario.obs_dim()),
        })
    }

    /// The model.
    pub fn model(&self) -> &InverseDynamics {
        &self.model
    }

    fn act_from(&mut self, plan: &Plan, achieved: &[f32], action: &mut [f32]) {
        let (k, _) = nearest(plan.as_slice(), achieved);
        let next = (k + 1).min(plan.len() - 1);
        plan_state_observation(self.scenario, plan.state(next), &mut self.target);
        if self.model.predict(&self.obs, &self.target, action).is_err() {
            // Widths were checked in `new`; a plan of another scenario cannot act.
            action.fill(0.0);
        }
    }
}

impl Controller for IdmController {
    /// Without the observation, s is built from the achieved goal with a flat box.
    fn act(&mut self, plan: &Plan, achieved: &[f32], action: &mut [f32]) {
        let mut obs = std::mem::take(&mut self.obs);
        plan_state_observation(self.scenario, achieved, &mut obs);
        self.obs = obs;
        self.act_from(plan, achieved, action);
    }

    fn act_observed(
        &mut self,
        plan: &Plan,
        observation: &[f32],
        achieved: &[f32],
        action: &mut [f32],
    ) {
        self.obs.clear();
        self.obs.extend_from_slice(observation);
        self.act_from(plan, achieved, action);
    }
}
