//! The policy export `l2e-policy-v1`: the one declaration of its metadata, tensor names and bounds, written by the learner and read by the actors (and `l2e.policy.load`).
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

use super::tensors::{RELU, expect_meta, meta, meta_sizes, sizes_value, weights_error};
use crate::error::Result;

/// The `format` metadata value of a policy export.
pub const POLICY_FORMAT: &str = "l2e-policy-v1";
/// Bounds of the diagonal head's log standard deviation (SB3's LOG_STD_MIN/MAX).
pub const LOG_STD_BOUNDS: (f32, f32) = (-20.0, 2.0);
/// The bound of the pre-squash mean with gSDE (SB3's `clip_mean`).
pub const CLIP_MEAN: f32 = 2.0;

/// Prefix of the hidden layers' tensors (`latent.{i}.weight`).
pub const LATENT: &str = "latent";
/// Prefix of the mean head's tensors.
pub const MU: &str = "mu";
/// The gSDE matrix, or the prefix of the diagonal head's tensors.
pub const LOG_STD: &str = "log_std";

/// The metadata of a policy export.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyHeader {
    /// The learner's gradient steps at export.
    pub version: u64,
    /// Input width (observation plus plan encoding).
    pub input_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// Hidden layer widths.
    pub net_arch: Vec<usize>,
    /// gSDE exploration (else a diagonal Gaussian head).
    pub use_sde: bool,
    /// The mean's bound with gSDE.
    pub clip_mean: f32,
}

impl PolicyHeader {
    /// The metadata map a policy file carries.
    pub fn metadata(&self) -> HashMap<String, String> {
        [
            ("format", POLICY_FORMAT.to_string()),
            ("version", self.version.to_string()),
            ("input_dim", self.input_dim.to_string()),
            ("action_dim", self.action_dim.to_string()),
            ("net_arch", sizes_value(&self.net_arch)),
            ("use_sde", self.use_sde.to_string()),
            ("clip_mean", self.clip_mean.to_string()),
            ("activation", RELU.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Reads and validates the metadata; an error names `metadata.<key>`.
    pub fn from_metadata(metadata: &HashMap<String, String>) -> Result<Self> {
        expect_meta(metadata, "format", POLICY_FORMAT)?;
        expect_meta(metadata, "activation", RELU)?;
        let header = PolicyHeader {
            version: meta(metadata, "version")?,
            input_dim: meta(metadata, "input_dim")?,
            action_dim: meta(metadata, "action_dim")?,
            net_arch: meta_sizes(metadata, "net_arch")?,
            use_sde: meta(metadata, "use_sde")?,
            clip_mean: meta(metadata, "clip_mean")?,
        };
        if header.input_dim == 0 || header.action_dim == 0 {
            return Err(weights_error(
                "metadata.input_dim",
                "input and action widths must be positive",
            ));
        }
        if !(header.clip_mean.is_finite() && header.clip_mean > 0.0) {
            return Err(weights_error(
                "metadata.clip_mean",
                format!("must be positive, got {}", header.clip_mean),
            ));
        }
        Ok(header)
    }

    /// Width of the last hidden layer (the gSDE features).
    pub fn latent_dim(&self) -> usize {
        self.net_arch.last().copied().unwrap_or(self.input_dim)
    }

    /// `[input, hidden...]`: the widths of the latent network.
    pub fn latent_sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.input_dim];
        sizes.extend_from_slice(&self.net_arch);
        sizes
    }

    /// Every tensor name a file with this header holds, in file order.
    pub fn tensor_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (0..self.net_arch.len())
            .flat_map(|i| [format!("{LATENT}.{i}.weight"), format!("{LATENT}.{i}.bias")])
            .collect();
        names.extend([format!("{MU}.weight"), format!("{MU}.bias")]);
        if self.use_sde {
            names.push(LOG_STD.to_string());
        } else {
            names.extend([format!("{LOG_STD}.weight"), format!("{LOG_STD}.bias")]);
        }
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(use_sde: bool) -> PolicyHeader {
        PolicyHeader {
            version: 12,
            input_dim: 14,
            action_dim: 3,
            net_arch: vec![64, 32],
            use_sde,
            clip_mean: CLIP_MEAN,
        }
    }

    #[test]
    fn metadata_round_trips() {
        for sde in [true, false] {
            let h = header(sde);
            assert_eq!(PolicyHeader::from_metadata(&h.metadata()).unwrap(), h);
        }
        assert_eq!(header(true).metadata()["clip_mean"], "2");
        assert_eq!(header(true).latent_sizes(), [14, 64, 32]);
    }

    #[test]
    fn bad_metadata_names_the_key() {
        let cases: [(&str, &str, &str); 5] = [
            ("format", "l2e-policy-v0", "metadata.format"),
            ("activation", "tanh", "metadata.activation"),
            ("net_arch", "64,,32", "metadata.net_arch"),
            ("clip_mean", "-1", "metadata.clip_mean"),
            ("input_dim", "0", "metadata.input_dim"),
        ];
        for (key, value, named) in cases {
            let mut md = header(true).metadata();
            md.insert(key.to_string(), value.to_string());
            let e = PolicyHeader::from_metadata(&md).unwrap_err().to_string();
            assert!(e.contains(named), "{key}={value}: {e}");
        }
        let mut md = header(true).metadata();
        md.remove("version");
        let e = PolicyHeader::from_metadata(&md).unwrap_err().to_string();
        assert!(e.contains("metadata.version"), "{e}");
    }

    #[test]
    fn tensor_names_follow_the_head() {
        let sde = header(true).tensor_names();
        assert_eq!(sde.len(), 2 * 2 + 2 + 1);
        assert!(sde.contains(&"log_std".to_string()));
        let diag = header(false).tensor_names();
        assert!(diag.contains(&"log_std.weight".to_string()) && !diag.contains(&"log_std".into()));
    }
}
