//! The policy as safetensors bytes: the one weight format of checkpoints, shared
//! memory and gRPC, readable by the actors' pure-Rust forward pass.
//!
//! Tensor names (all F32, row-major; `W` is `[out, in]` as in `nn.Linear`):
//! - `latent.{i}.weight`, `latent.{i}.bias` for hidden layer `i = 0..n`: `h_{i+1} = relu(h_i W^T + b)`, `h_0` the input;
//! - `mu.weight` `[A, L]`, `mu.bias` `[A]`: the pre-squash mean `mu = h_n W^T + b`,
//!   clamped to ±`clip_mean` when `use_sde` is true;
//! - gSDE (`use_sde` "true"): `log_std` `[L, A]`; an episode's exploration matrix
//!   is `E = exp(log_std) * eps` with `eps ~ N(0, 1)^{L x A}`, the action `tanh(mu + h_n E)`;
//! - diagonal (`use_sde` "false"): `log_std.weight` `[A, L]`, `log_std.bias` `[A]`,
//!   `log_std = clamp(h_n W^T + b, -20, 2)`, the action `tanh(mu + exp(log_std) * eps)`.
//!
//! The deterministic action is `tanh(mu)`; actions lie in [-1, 1] (the actor scales
//! them to the scenario's action bounds). Metadata (string map): `format`
//! ("l2e-policy-v1"), `version` (learner gradient steps), `input_dim`, `action_dim`,
//! `net_arch` (comma-separated), `use_sde`, `clip_mean`, `activation` ("relu").

use std::collections::HashMap;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use tch::{Device, Kind, Tensor};

use crate::nets::CLIP_MEAN;
use crate::sac::Sac;
use crate::{Error, Result};

/// The `format` metadata value of a policy export.
pub const POLICY_FORMAT: &str = "l2e-policy-v1";

/// F32 bytes of a tensor (copied to the CPU, contiguous).
pub(crate) fn tensor_bytes(t: &Tensor) -> (Vec<usize>, Vec<u8>) {
    let t = t
        .detach()
        .to_device(Device::Cpu)
        .to_kind(Kind::Float)
        .contiguous();
    let shape: Vec<usize> = t.size().iter().map(|&d| d as usize).collect();
    let numel = t.numel();
    let mut bytes = vec![0u8; numel * 4];
    t.copy_data_u8(&mut bytes, numel);
    (shape, bytes)
}

/// safetensors bytes of named tensors with metadata.
pub(crate) fn encode(
    named: &[(String, &Tensor)],
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>> {
    let owned: Vec<(String, Vec<usize>, Vec<u8>)> = named
        .iter()
        .map(|(n, t)| {
            let (s, b) = tensor_bytes(t);
            (n.clone(), s, b)
        })
        .collect();
    let views = owned
        .iter()
        .map(|(n, s, b)| Ok((n.as_str(), TensorView::new(Dtype::F32, s.clone(), b)?)))
        .collect::<Result<Vec<_>>>()?;
    Ok(safetensors::serialize(views, Some(metadata))?)
}

/// Copies a named F32 tensor of `st` into `dst` (same shape), on `dst`'s device.
pub(crate) fn load_into(
    st: &SafeTensors<'_>,
    name: &str,
    dst: &Tensor,
    origin: &str,
) -> Result<()> {
    let bad = |reason: String| Error::Checkpoint {
        path: origin.to_string(),
        reason,
    };
    let view = st
        .tensor(name)
        .map_err(|e| bad(format!("tensor {name}: {e}")))?;
    let want: Vec<usize> = dst.size().iter().map(|&d| d as usize).collect();
    if view.dtype() != Dtype::F32 || view.shape() != want.as_slice() {
        return Err(bad(format!(
            "tensor {name}: {:?} {:?}, expected F32 {want:?}",
            view.dtype(),
            view.shape()
        )));
    }
    let shape: Vec<i64> = want.iter().map(|&d| d as i64).collect();
    let src = Tensor::f_from_data_size(view.data(), &shape, Kind::Float)?.to_device(dst.device());
    let _guard = tch::no_grad_guard();
    dst.shallow_clone().f_copy_(&src)?;
    Ok(())
}

impl Sac {
    /// The policy's parameters as safetensors bytes (names and metadata in the module docs),
    /// tagged with the current step count as `version`.
    pub fn policy_safetensors(&self) -> Result<Vec<u8>> {
        if self.agents > 1 {
            return Err(Error::Invalid {
                name: "run.agents",
                reason: format!(
                    "a group of {} agents exports one agent at a time (agent_policy_safetensors)",
                    self.agents
                ),
            });
        }
        encode(&self.actor.params(), self.policy_metadata())
    }

    /// Agent `agent`'s policy of a group (or of a single learner, agent 0) as
    /// the same safetensors file a single learner writes.
    pub fn agent_policy_safetensors(&self, agent: usize) -> Result<Vec<u8>> {
        if agent >= self.agents {
            return Err(Error::Invalid {
                name: "agent",
                reason: format!("agent {agent} of a group of {}", self.agents),
            });
        }
        if self.agents == 1 {
            return self.policy_safetensors();
        }
        let own: Vec<(String, Tensor)> = self
            .actor
            .params()
            .into_iter()
            .map(|(n, t)| (n, t.get(agent as i64)))
            .collect();
        let named: Vec<(String, &Tensor)> = own.iter().map(|(n, t)| (n.clone(), t)).collect();
        encode(&named, self.policy_metadata())
    }

    fn policy_metadata(&self) -> HashMap<String, String> {
        let s = &self.settings;
        let arch: Vec<String> = s.net_arch.iter().map(|n| n.to_string()).collect();
        HashMap::from([
            ("format".to_string(), POLICY_FORMAT.to_string()),
            ("version".to_string(), self.steps.to_string()),
            ("input_dim".to_string(), s.input_dim.to_string()),
            ("action_dim".to_string(), s.action_dim.to_string()),
            ("net_arch".to_string(), arch.join(",")),
            ("use_sde".to_string(), s.use_sde.to_string()),
            ("clip_mean".to_string(), CLIP_MEAN.to_string()),
            ("activation".to_string(), "relu".to_string()),
        ])
    }

    /// Loads policy weights exported by [`Sac::policy_safetensors`] into the actor.
    pub fn load_policy_safetensors(&mut self, bytes: &[u8]) -> Result<()> {
        let st = SafeTensors::deserialize(bytes)?;
        for (name, t) in self.actor.params() {
            load_into(&st, &name, t, "policy weights")?;
        }
        Ok(())
    }
}
