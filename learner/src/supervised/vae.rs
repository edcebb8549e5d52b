//! The plan VAE of the learned encoding (reference section 6): flattened plan -> 4-D latent, encoder of 6 ReLU layers 1024 down to 32, mirrored decoder, MSE reconstruction plus a small KL term.
//!
//! Forward: `x = (plan - input_mean) / input_std` (per element of the L*D
//! vector, statistics of the training plans); `h = relu layers 1024, 512,
//! 256, 128, 64, 32`; `mu = W_mu h + b_mu`, `logvar = W_lv h + b_lv`;
//! `z = mu + exp(logvar / 2) * eps` in training (`eps` from the job's seeded
//! stream), `z = mu` for encoding and held-out reconstruction; the decoder is
//! relu layers 32, 64, ..., 1024 then a linear layer back to L*D.
//!
//! Loss per minibatch: `MSE(x_hat, x)` (mean over rows and elements, in
//! standardised units) `+ beta * mean_rows(KL(q(z|x) || N(0, I)))` with
//! `KL = -0.5 * sum_z (1 + logvar - mu^2 - exp(logvar))`. `beta` is small
//! (default 1e-3): the policy only sees `mu`, so the KL term is there to keep
//! the latent near unit scale and smooth, not to make a good generative model;
//! with beta near 1 on per-element MSE the posterior collapses for plans this
//! regular. Reported reconstruction MSEs are in plan units (the deterministic
//! `mu` path), so they compare with the plans' variance.
//!
//! File format: `l2e-vae-v1`, documented in `l2e_core::vae` (which reads the
//! encoder half in pure Rust): `input_mean`, `input_std`, `encoder.{i}.*`,
//! `mean.*`, `logvar.*`, `decoder.{i}.*`.

use std::collections::HashMap;

use l2e_core::vae::VAE_FORMAT;
use l2e_core::{Plan, Scenario};
use tch::{Device, Kind, Reduction, Tensor};
use tracing::info;

use super::{
    check_common, column_stats, forward, layers, linear, matrix, minibatches, push_named, scalar,
    split, stream,
};
use crate::adam::Adam;
use crate::nets::Linear;
use crate::rng::NoiseRng;
use crate::weights::encode;
use crate::{Error, Result};

/// The published encoder widths (reference section 6).
pub const PUBLISHED_HIDDEN: [usize; 6] = [1024, 512, 256, 128, 64, 32];

/// How a plan VAE is trained.
#[derive(Debug, Clone, PartialEq)]
pub struct VaeSettings {
    /// Latent width (default 4).
    pub latent_dim: usize,
    /// Encoder widths; the decoder mirrors them (default [`PUBLISHED_HIDDEN`]).
    pub hidden: Vec<usize>,
    /// KL weight (default 1e-3, see the module docs).
    pub beta: f64,
    /// Passes over the training plans (default 50).
    pub epochs: usize,
    /// Plans per minibatch (default 64).
    pub batch_size: usize,
    /// Adam learning rate (default 1e-3; the reference does not give the VAE's).
    pub learning_rate: f64,
    /// Fraction of the plans held out (default 0.1).
    pub holdout_fraction: f64,
    /// Seed of initialisation, split, shuffles and the reparameterisation noise.
    pub seed: u64,
    /// Compute device.
    pub device: Device,
}

impl Default for VaeSettings {
    fn default() -> Self {
        VaeSettings {
            latent_dim: l2e_core::encoder::VAE_LATENT_DIM,
            hidden: PUBLISHED_HIDDEN.to_vec(),
            beta: 1e-3,
            epochs: 50,
            batch_size: 64,
            learning_rate: 1e-3,
            holdout_fraction: 0.1,
            seed: 0,
            device: Device::Cpu,
        }
    }
}

/// What a VAE training run measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VaeReport {
    /// Training plans.
    pub train_samples: usize,
    /// Held-out plans.
    pub heldout_samples: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Mean minibatch loss (MSE + beta KL, standardised units) of each epoch.
    pub epoch_losses: Vec<f64>,
    /// Final training objective on all training plans (deterministic `z = mu`, plus beta KL).
    pub train_loss: f64,
    /// The same objective on the held-out plans.
    pub heldout_loss: f64,
    /// Reconstruction MSE (plan units, `z = mu`) of the training plans.
    pub train_recon_mse: f64,
    /// Reconstruction MSE (plan units, `z = mu`) of the held-out plans.
    pub heldout_recon_mse: f64,
    /// Mean KL per held-out plan.
    pub heldout_kl: f64,
    /// Variance of the held-out plans (per element around the training mean,
    /// averaged): the MSE of always predicting the mean plan.
    pub heldout_plan_variance: f64,
}

/// A trained plan VAE.
#[derive(Debug)]
pub struct Vae {
    scenario: Scenario,
    plan_len: usize,
    latent_dim: usize,
    hidden: Vec<usize>,
    beta: f64,
    input_mean: Tensor,
    input_std: Tensor,
    encoder: Vec<Linear>,
    mean: Linear,
    logvar: Linear,
    decoder: Vec<Linear>,
}

impl Vae {
    /// Input width L * D.
    pub fn input_dim(&self) -> usize {
        self.plan_len * self.scenario.state_dim()
    }

    /// Latent width.
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    fn standardise(&self, plans: &Tensor) -> Tensor {
        (plans - &self.input_mean) / &self.input_std
    }

    /// `(mu, logvar)` of standardised inputs.
    fn encode_std(&self, x: &Tensor) -> (Tensor, Tensor) {
        let h = forward(&self.encoder, x, true);
        (self.mean.forward(&h), self.logvar.forward(&h))
    }

    /// The latent mean `[B, Z]` of flattened plans `[B, L*D]` (plan units): the encoding.
    pub fn encode_mean(&self, plans: &Tensor) -> Tensor {
        self.encode_std(&self.standardise(plans)).0
    }

    /// Decoded plans `[B, L*D]` in plan units for latents `[B, Z]`.
    pub fn decode(&self, z: &Tensor) -> Tensor {
        forward(&self.decoder, z, false) * &self.input_std + &self.input_mean
    }

    /// Deterministic reconstruction (`z = mu`) of flattened plans, in plan units.
    pub fn reconstruct(&self, plans: &Tensor) -> Tensor {
        self.decode(&self.encode_mean(plans))
    }

    fn params(&self) -> Vec<&Tensor> {
        self.encoder
            .iter()
            .chain([&self.mean, &self.logvar])
            .chain(&self.decoder)
            .flat_map(|l| [&l.weight, &l.bias])
            .collect()
    }

    /// Named tensors in file order.
    pub fn named(&self) -> Vec<(String, &Tensor)> {
        let mut out = vec![
            ("input_mean".to_string(), &self.input_mean),
            ("input_std".to_string(), &self.input_std),
        ];
        push_named("encoder", &self.encoder, &mut out);
        out.push(("mean.weight".into(), &self.mean.weight));
        out.push(("mean.bias".into(), &self.mean.bias));
        out.push(("logvar.weight".into(), &self.logvar.weight));
        out.push(("logvar.bias".into(), &self.logvar.bias));
        push_named("decoder", &self.decoder, &mut out);
        out
    }

    /// The model as safetensors bytes (format `l2e-vae-v1`, see `l2e_core::vae`).
    pub fn safetensors(&self) -> Result<Vec<u8>> {
        let hidden: Vec<String> = self.hidden.iter().map(|h| h.to_string()).collect();
        let md = HashMap::from([
            ("format".to_string(), VAE_FORMAT.to_string()),
            ("kind".to_string(), "vae".to_string()),
            ("scenario".to_string(), self.scenario.name().to_string()),
            ("plan_len".to_string(), self.plan_len.to_string()),
            (
                "state_dim".to_string(),
                self.scenario.state_dim().to_string(),
            ),
            ("input_dim".to_string(), self.input_dim().to_string()),
            ("latent_dim".to_string(), self.latent_dim.to_string()),
            ("hidden".to_string(), hidden.join(",")),
            ("beta".to_string(), self.beta.to_string()),
            ("activation".to_string(), "relu".to_string()),
        ]);
        encode(&self.named(), md)
    }

    /// `(MSE, mean KL)` of standardised inputs with latents `mu + std * eps` (`eps = None`: `mu`).
    fn losses(&self, x: &Tensor, eps: Option<&Tensor>) -> (Tensor, Tensor) {
        let (mu, logvar) = self.encode_std(x);
        let z = match eps {
            Some(e) => &mu + (&logvar * 0.5).exp() * e,
            None => mu.shallow_clone(),
        };
        let recon = forward(&self.decoder, &z, false);
        let mse = recon.mse_loss(x, Reduction::Mean);
        let kl = ((&logvar + 1.0) - mu.square() - logvar.exp())
            .sum_dim_intlist(1, false, Kind::Float)
            .mean(Kind::Float)
            * -0.5;
        (mse, kl)
    }
}

/// Flattened plans as row-major values, checking they share scenario and length.
fn flatten(plans: &[Plan]) -> Result<(Scenario, usize, Vec<f32>)> {
    let first = plans.first().ok_or(Error::Invalid {
        name: "plans",
        reason: "no plans to train on".into(),
    })?;
    let (scenario, len) = (first.scenario(), first.len());
    let mut values = Vec::with_capacity(plans.len() * len * first.dim());
    for (i, p) in plans.iter().enumerate() {
        if p.scenario() != scenario || p.len() != len {
            return Err(Error::Invalid {
                name: "plans",
                reason: format!(
                    "plan {i} is a {} plan of {} states, plan 0 a {scenario} plan of {len}",
                    p.scenario(),
                    p.len()
                ),
            });
        }
        values.extend_from_slice(p.as_slice());
    }
    Ok((scenario, len, values))
}

/// Trains a plan VAE on `plans` (all of one scenario and length) and reports its losses.
pub fn train_vae(plans: &[Plan], settings: &VaeSettings) -> Result<(Vae, VaeReport)> {
    check_vae_settings(settings)?;
    let (scenario, plan_len, values) = flatten(plans)?;
    let input = plan_len * scenario.state_dim();
    let d = settings.device;
    let mut rng = stream(settings.seed, 11);
    let (train, held) = split(plans.len(), settings.holdout_fraction, &mut rng)?;
    let (mean, std) = column_stats(&values, input, &train);
    let vae = init_vae(scenario, plan_len, &mean, &std, settings);
    let raw_all = matrix(&values, input, d);
    let x_all = vae.standardise(&raw_all);
    let epoch_losses = fit_vae(&vae, &x_all, &train, settings);
    let _guard = tch::no_grad_guard();
    let measured = |rows: &[i64]| measure_vae(&vae, &x_all, &raw_all, rows, settings.beta);
    let (train_loss, train_recon_mse, _, _) = measured(&train);
    let (heldout_loss, heldout_recon_mse, heldout_kl, heldout_plan_variance) = measured(&held);
    let report = VaeReport {
        train_samples: train.len(),
        heldout_samples: held.len(),
        epochs: settings.epochs,
        epoch_losses,
        train_loss,
        heldout_loss,
        train_recon_mse,
        heldout_recon_mse,
        heldout_kl,
        heldout_plan_variance,
    };
    info!(
        train_loss = report.train_loss,
        heldout_loss = report.heldout_loss,
        heldout_recon_mse = report.heldout_recon_mse,
        plan_variance = report.heldout_plan_variance,
        "vae trained"
    );
    Ok((vae, report))
}

/// The VAE's own settings: a latent and layers of width >= 1, beta >= 0.
fn check_vae_settings(settings: &VaeSettings) -> Result<()> {
    check_common(settings.epochs, settings.batch_size, settings.learning_rate)?;
    if settings.latent_dim == 0 || settings.hidden.is_empty() || settings.hidden.contains(&0) {
        return Err(Error::Invalid {
            name: "hidden",
            reason: "the latent and every layer need width >= 1".into(),
        });
    }
    if !(settings.beta.is_finite() && settings.beta >= 0.0) {
        return Err(Error::Invalid {
            name: "beta",
            reason: format!("must be >= 0, got {}", settings.beta),
        });
    }
    Ok(())
}

/// An untrained VAE (seeded layers) standardising plans with `mean` and `std`.
fn init_vae(
    scenario: Scenario,
    plan_len: usize,
    mean: &[f32],
    std: &[f32],
    settings: &VaeSettings,
) -> Vae {
    let input = plan_len * scenario.state_dim();
    let d = settings.device;
    let mut init = stream(settings.seed, 12);
    let mut enc_sizes = vec![input];
    enc_sizes.extend_from_slice(&settings.hidden);
    let last = *settings.hidden.last().expect("checked non-empty");
    let mut dec_sizes = vec![settings.latent_dim];
    dec_sizes.extend(settings.hidden.iter().rev());
    dec_sizes.push(input);
    Vae {
        scenario,
        plan_len,
        latent_dim: settings.latent_dim,
        hidden: settings.hidden.clone(),
        beta: settings.beta,
        input_mean: Tensor::from_slice(mean).to_device(d),
        input_std: Tensor::from_slice(std).to_device(d),
        encoder: layers(&mut init, &enc_sizes, d),
        mean: linear(&mut init, last, settings.latent_dim, d),
        logvar: linear(&mut init, last, settings.latent_dim, d),
        decoder: layers(&mut init, &dec_sizes, d),
    }
}

/// Adam on shuffled minibatches of the standardised training plans (the
/// reparameterisation noise seeded); each epoch's mean loss.
fn fit_vae(vae: &Vae, x_all: &Tensor, train: &[i64], settings: &VaeSettings) -> Vec<f64> {
    let d = settings.device;
    let params = vae.params();
    let mut adam = Adam::new(&params, settings.learning_rate);
    let mut shuffle = stream(settings.seed, 13);
    let mut noise = NoiseRng::new(settings.seed ^ 0x7ae5);
    let mut epoch_losses = Vec::with_capacity(settings.epochs);
    for epoch in 0..settings.epochs {
        let (mut sum, mut count) = (0.0, 0usize);
        for idx in minibatches(train, settings.batch_size, &mut shuffle) {
            let rows = idx.size()[0];
            let x = x_all.index_select(0, &idx.to_device(d));
            let eps = Tensor::from_slice(&noise.normals(rows as usize * settings.latent_dim))
                .view([rows, settings.latent_dim as i64])
                .to_device(d);
            let (mse, kl) = vae.losses(&x, Some(&eps));
            let loss = mse + kl * settings.beta;
            let grads = Tensor::run_backward(&[&loss], &params, false, false);
            adam.step(&params, &grads);
            sum += scalar(&loss);
            count += 1;
        }
        let loss = sum / count.max(1) as f64;
        info!(epoch, loss, "vae epoch");
        epoch_losses.push(loss);
    }
    epoch_losses
}

/// (loss, reconstruction MSE in plan units, KL, the plans' variance) on
/// `rows` (NaN for none); call under no_grad.
fn measure_vae(
    vae: &Vae,
    x_all: &Tensor,
    raw_all: &Tensor,
    rows: &[i64],
    beta: f64,
) -> (f64, f64, f64, f64) {
    if rows.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let idx = Tensor::from_slice(rows).to_device(x_all.device());
    let x = x_all.index_select(0, &idx);
    let (mse, kl) = vae.losses(&x, None);
    let raw = raw_all.index_select(0, &idx);
    let recon = vae.decode(&vae.encode_std(&x).0);
    let recon_mse = scalar(&recon.mse_loss(&raw, Reduction::Mean));
    let variance = scalar(&(&raw - &vae.input_mean).square().mean(Kind::Float));
    let kl = scalar(&kl);
    (scalar(&mse) + beta * kl, recon_mse, kl, variance)
}
