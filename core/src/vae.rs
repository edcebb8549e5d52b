//! The learned plan encoder in pure Rust: the encoder half of the plan VAE (reference section 6), plan -> latent mean, read from the trainer's safetensors file.
//!
//! File format `l2e-vae-v1` (written by `l2e-train vae`, l2e-learner's
//! `supervised::vae`); all tensors F32, `W` row-major `[out, in]`:
//! - `input_mean`, `input_std` `[I]`: the flattened plan (I = L * D) is
//!   standardised first, `x = (plan - input_mean) / input_std`;
//! - `encoder.{i}.weight`, `encoder.{i}.bias`, `i = 0..H`: ReLU layers
//!   `h_{i+1} = relu(W h_i + b)` (H = 6 published: 1024, 512, 256, 128, 64, 32);
//! - `mean.weight` `[Z, h_H]`, `mean.bias` `[Z]`: the latent mean, the encoding;
//! - `logvar.weight`, `logvar.bias`: the latent log variance (training only);
//! - `decoder.{i}.*`: the mirrored decoder (training only, not read here).
//!
//! Metadata (string map): `format` ("l2e-vae-v1"), `kind` ("vae"),
//! `scenario`, `plan_len` (L), `state_dim` (D), `input_dim` (I), `latent_dim`
//! (Z), `hidden` (comma-separated encoder widths), `beta`, `activation` ("relu").

use safetensors::SafeTensors;

use crate::error::Result;
use crate::formats::tensors::{meta, meta_sizes, open, weights_error};
use crate::nn::{Dense, DenseMlp, Standardise};
use crate::scenario::Scenario;

/// The `format` metadata value of a plan VAE file.
pub const VAE_FORMAT: &str = "l2e-vae-v1";

/// The encoder half of a trained plan VAE.
#[derive(Debug, Clone, PartialEq)]
pub struct VaeEncoder {
    scenario: Scenario,
    plan_len: usize,
    state_dim: usize,
    latent_dim: usize,
    hidden: Vec<usize>,
    input: Standardise,
    encoder: DenseMlp,
    mean: Dense,
}

impl VaeEncoder {
    /// Reads and validates a VAE file (metadata, names, shapes, finite values);
    /// an error names the tensor or `metadata.<key>` at fault.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let (md, st) = open(bytes, "vae")?;
        let format: String = meta(&md, "format")?;
        if format != VAE_FORMAT {
            return Err(weights_error(
                "metadata.format",
                format!("{format:?}, expected {VAE_FORMAT:?}"),
            ));
        }
        let activation: String = meta(&md, "activation")?;
        if activation != "relu" {
            return Err(weights_error(
                "metadata.activation",
                format!("{activation:?} is not supported (only relu)"),
            ));
        }
        let scenario: Scenario = meta::<String>(&md, "scenario")?
            .parse()
            .map_err(|e| weights_error("metadata.scenario", format!("{e}")))?;
        let plan_len: usize = meta(&md, "plan_len")?;
        let state_dim: usize = meta(&md, "state_dim")?;
        let input_dim: usize = meta(&md, "input_dim")?;
        let latent_dim: usize = meta(&md, "latent_dim")?;
        let hidden = meta_sizes(&md, "hidden")?;
        if state_dim != scenario.state_dim() || input_dim != plan_len * state_dim {
            return Err(weights_error(
                "metadata.input_dim",
                format!(
                    "{input_dim} is not plan_len {plan_len} x state_dim {state_dim} of {scenario}"
                ),
            ));
        }
        if latent_dim == 0 {
            return Err(weights_error("metadata.latent_dim", "must be >= 1"));
        }
        Self::read(&st, scenario, plan_len, latent_dim, hidden)
    }

    fn read(
        st: &SafeTensors<'_>,
        scenario: Scenario,
        plan_len: usize,
        latent_dim: usize,
        hidden: Vec<usize>,
    ) -> Result<Self> {
        let state_dim = scenario.state_dim();
        let input_dim = plan_len * state_dim;
        let input = Standardise::read(st, "input", input_dim)?;
        let mut sizes = vec![input_dim];
        sizes.extend_from_slice(&hidden);
        let encoder = DenseMlp::read(st, "encoder", &sizes, true)?;
        let last = *hidden.last().expect("validated non-empty");
        let mean = Dense::read(st, "mean", last, latent_dim)?;
        // The log-variance head is not used for encoding, but a file without it is not a VAE.
        Dense::read(st, "logvar", last, latent_dim)?;
        Ok(VaeEncoder {
            scenario,
            plan_len,
            state_dim,
            latent_dim,
            hidden,
            input,
            encoder,
            mean,
        })
    }

    /// The scenario whose plans it encodes.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// Plan length L it was trained on.
    pub fn plan_len(&self) -> usize {
        self.plan_len
    }

    /// Input width L * D.
    pub fn input_dim(&self) -> usize {
        self.plan_len * self.state_dim
    }

    /// Latent width (4 published).
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    /// Encoder hidden widths.
    pub fn hidden(&self) -> &[usize] {
        &self.hidden
    }

    /// Appends the latent mean of a flattened plan (`input_dim` values) to `out`.
    ///
    /// # Panics
    /// When `plan` does not have [`VaeEncoder::input_dim`] values (callers check).
    pub fn encode_into(&self, plan: &[f32], out: &mut Vec<f32>) {
        assert_eq!(plan.len(), self.input_dim(), "flattened plan width");
        let mut x = Vec::with_capacity(self.input_dim());
        self.input.apply(plan, &mut x);
        let mut scratch = Vec::with_capacity(self.input_dim());
        let mut h = Vec::new();
        self.encoder.forward(&x, &mut scratch, &mut h);
        self.mean.apply(&h, false, &mut scratch);
        out.extend_from_slice(&scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoder::PlanEncoder;
    use crate::plan::Plan;
    use safetensors::tensor::TensorView;
    use std::collections::HashMap;

    /// A maze VAE (L = 2, D = 2, I = 4) with one hidden layer of 2 and Z = 1,
    /// with `edit` applied to the tensors before writing.
    fn tiny(edit: impl FnOnce(&mut Vec<(String, Vec<usize>, Vec<f32>)>)) -> Vec<u8> {
        let mut t: Vec<(String, Vec<usize>, Vec<f32>)> = vec![
            ("input_mean".into(), vec![4], vec![0.0, 0.0, 1.0, 1.0]),
            ("input_std".into(), vec![4], vec![1.0, 1.0, 2.0, 2.0]),
            (
                "encoder.0.weight".into(),
                vec![2, 4],
                vec![1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0],
            ),
            ("encoder.0.bias".into(), vec![2], vec![0.0, 0.5]),
            ("mean.weight".into(), vec![1, 2], vec![2.0, 3.0]),
            ("mean.bias".into(), vec![1], vec![0.25]),
            ("logvar.weight".into(), vec![1, 2], vec![0.0, 0.0]),
            ("logvar.bias".into(), vec![1], vec![0.0]),
        ];
        edit(&mut t);
        let bytes: Vec<Vec<u8>> = t
            .iter()
            .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
            .collect();
        let views: Vec<(&str, TensorView<'_>)> = t
            .iter()
            .zip(&bytes)
            .map(|((n, s, _), b)| {
                (
                    n.as_str(),
                    TensorView::new(safetensors::Dtype::F32, s.clone(), b).unwrap(),
                )
            })
            .collect();
        let md: HashMap<String, String> = [
            ("format", VAE_FORMAT),
            ("kind", "vae"),
            ("scenario", "maze"),
            ("plan_len", "2"),
            ("state_dim", "2"),
            ("input_dim", "4"),
            ("latent_dim", "1"),
            ("hidden", "2"),
            ("beta", "0.001"),
            ("activation", "relu"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        safetensors::serialize(views, Some(md)).unwrap()
    }

    #[test]
    fn hand_computed_latent_mean() {
        let vae = VaeEncoder::from_safetensors(&tiny(|_| {})).unwrap();
        assert_eq!(vae.latent_dim(), 1);
        // x = (0.5, 0.2, (3 - 1) / 2, (5 - 1) / 2) = (0.5, 0.2, 1, 2)
        // h = relu(0.5, -0.2 + 1 + 0.5) = (0.5, 1.3); z = 2 * 0.5 + 3 * 1.3 + 0.25 = 5.15
        let mut out = vec![7.0];
        vae.encode_into(&[0.5, 0.2, 3.0, 5.0], &mut out);
        assert_eq!(out.len(), 2);
        assert!((out[1] - 5.15).abs() < 1e-6, "{out:?}");

        let enc = PlanEncoder::with_vae(Scenario::Maze, 2, &tiny(|_| {})).unwrap();
        assert_eq!(enc.dim(), 1);
        let plan = Plan::new(Scenario::Maze, vec![0.5, 0.2, 3.0, 5.0], 2).unwrap();
        let mut out = Vec::new();
        enc.encode(&plan, &mut out).unwrap();
        assert!((out[0] - 5.15).abs() < 1e-6, "{out:?}");
        let long = Plan::new(Scenario::Maze, vec![0.0; 6], 2).unwrap();
        let e = enc.encode(&long, &mut out).unwrap_err();
        assert!(e.to_string().contains("plan.length"), "{e}");
        let e = PlanEncoder::with_vae(Scenario::Maze, 3, &tiny(|_| {})).unwrap_err();
        assert!(e.to_string().contains("plan.length"), "{e}");
        let e = PlanEncoder::with_vae(Scenario::PushBasic, 2, &tiny(|_| {})).unwrap_err();
        assert!(e.to_string().contains("maze"), "{e}");
    }

    #[test]
    fn bad_files_name_the_tensor() {
        let e = VaeEncoder::from_safetensors(&tiny(|t| t[4].2[1] = f32::NAN)).unwrap_err();
        assert!(e.to_string().contains("mean.weight"), "{e}");
        let e = VaeEncoder::from_safetensors(&tiny(|t| {
            t[2].1 = vec![4, 2];
        }))
        .unwrap_err();
        assert!(e.to_string().contains("encoder.0.weight"), "{e}");
        let e = VaeEncoder::from_safetensors(&tiny(|t| {
            t.retain(|x| x.0 != "logvar.bias");
        }))
        .unwrap_err();
        assert!(e.to_string().contains("logvar.bias"), "{e}");
        let e = VaeEncoder::from_safetensors(&tiny(|t| t[1].2[2] = 0.0)).unwrap_err();
        assert!(e.to_string().contains("input_std"), "{e}");
        let e = VaeEncoder::from_safetensors(b"not a file").unwrap_err();
        assert!(e.to_string().contains("safetensors"), "{e}");
    }
}
