//! The inverse dynamics model phi(s, s') -> a of the plan-execution baseline (reference section 7): a ReLU MLP on the concatenated observation pair, trained with MSE.
//!
//! Forward pass: the pair enters as `u = [s, s' - s]` (a fixed linear map of
//! the concatenated pair: the displacement the model must invert is small next
//! to the state, and standardising the difference instead of s' makes it a
//! well-conditioned input), `x = (u - input_mean) / input_std`, `h_{i+1} =
//! relu(W_i h_i + b_i)` for the hidden layers, `y = W h + b` for the last
//! layer, then `a = y * output_std + output_mean`. The loss is the MSE of
//! `y` against the standardised action; reported losses are MSEs in action
//! units (mean over rows and components).
//!
//! The file (`l2e-idm-v1`) is declared in `l2e_core::formats::idm` and read
//! in pure Rust by `l2e_actor::baseline::idm`.

use tch::{Device, Kind, Reduction, Tensor};
use tracing::info;

use super::{
    check_common, column_stats, forward, layers, matrix, minibatches, push_named, scalar, split,
    stream,
};
use crate::adam::Adam;
use crate::nets::Linear;
use crate::weights::encode;
use crate::{Error, Result};
use l2e_core::formats::idm::{IDM_LAYERS, IdmData, IdmHeader};

/// How an inverse dynamics model is trained.
#[derive(Debug, Clone, PartialEq)]
pub struct IdmSettings {
    /// Hidden layer widths (default [256, 256]).
    pub hidden: Vec<usize>,
    /// Passes over the training rows (default 50).
    pub epochs: usize,
    /// Rows per minibatch (default 256).
    pub batch_size: usize,
    /// Adam learning rate (default 3e-4).
    pub learning_rate: f64,
    /// Fraction of the rows held out for the reported held-out loss (default 0.1).
    pub holdout_fraction: f64,
    /// Seed of initialisation, split and shuffles.
    pub seed: u64,
    /// Compute device.
    pub device: Device,
}

impl Default for IdmSettings {
    fn default() -> Self {
        IdmSettings {
            hidden: vec![256, 256],
            epochs: 50,
            batch_size: 256,
            learning_rate: 3e-4,
            holdout_fraction: 0.1,
            seed: 0,
            device: Device::Cpu,
        }
    }
}

/// What an IDM training run measured (MSEs in action units).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IdmReport {
    /// Training rows.
    pub train_samples: usize,
    /// Held-out rows.
    pub heldout_samples: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Mean minibatch loss (standardised units) of each epoch.
    pub epoch_losses: Vec<f64>,
    /// Final MSE on the training rows.
    pub train_mse: f64,
    /// Final MSE on the held-out rows.
    pub heldout_mse: f64,
    /// MSE on the held-out rows of predicting the training rows' mean action.
    pub heldout_mean_baseline_mse: f64,
}

/// A trained inverse dynamics model.
#[derive(Debug)]
pub struct Idm {
    obs_dim: usize,
    action_dim: usize,
    hidden: Vec<usize>,
    input_mean: Tensor,
    input_std: Tensor,
    output_mean: Tensor,
    output_std: Tensor,
    layers: Vec<Linear>,
    epochs: usize,
    seed: u64,
}

impl Idm {
    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The standardised prediction `y` for `[B, 2 O]` inputs `u = [s, s' - s]`.
    fn raw(&self, x: &Tensor) -> Tensor {
        let x = (x - &self.input_mean) / &self.input_std;
        forward(&self.layers, &x, false)
    }

    /// The predicted actions `[B, A]` for observations `[B, O]` and next observations `[B, O]`.
    pub fn forward(&self, obs: &Tensor, next_obs: &Tensor) -> Tensor {
        let x = Tensor::cat(&[obs, &(next_obs - obs)], 1);
        self.raw(&x) * &self.output_std + &self.output_mean
    }

    /// Named tensors in file order.
    pub fn named(&self) -> Vec<(String, &Tensor)> {
        let mut out = vec![
            ("input_mean".to_string(), &self.input_mean),
            ("input_std".to_string(), &self.input_std),
            ("output_mean".to_string(), &self.output_mean),
            ("output_std".to_string(), &self.output_std),
        ];
        push_named(IDM_LAYERS, &self.layers, &mut out);
        out
    }

    /// The model as safetensors bytes (names and metadata in the module docs).
    pub fn safetensors(&self) -> Result<Vec<u8>> {
        let header = IdmHeader {
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            hidden: self.hidden.clone(),
        };
        let md = header.metadata(&[
            ("epochs", self.epochs.to_string()),
            ("seed", self.seed.to_string()),
        ]);
        encode(&self.named(), md)
    }
}

/// Trains an inverse dynamics model on `data` (a seeded split into training
/// and held-out rows, standardisation from the training rows, Adam on
/// shuffled minibatches) and reports its losses.
pub fn train_idm(data: &IdmData, settings: &IdmSettings) -> Result<(Idm, IdmReport)> {
    check_common(settings.epochs, settings.batch_size, settings.learning_rate)?;
    if settings.hidden.contains(&0) {
        return Err(Error::Invalid {
            name: "hidden",
            reason: "layer widths must be >= 1".into(),
        });
    }
    let (o, a, d) = (data.obs_dim, data.action_dim, settings.device);
    let mut rng = stream(settings.seed, 1);
    let (train, held) = split(data.len(), settings.holdout_fraction, &mut rng)?;
    let inputs = idm_inputs(data);
    let x_all = matrix(&inputs, 2 * o, d);
    let y_all = matrix(&data.action, a, d);
    let idm = init_idm(data, &inputs, &train, settings);
    let epoch_losses = fit_idm(&idm, &x_all, &y_all, &train, settings);
    let report = IdmReport {
        train_samples: train.len(),
        heldout_samples: held.len(),
        epochs: settings.epochs,
        epoch_losses,
        train_mse: idm_mse(&idm, &x_all, &y_all, &train),
        heldout_mse: idm_mse(&idm, &x_all, &y_all, &held),
        heldout_mean_baseline_mse: mean_baseline_mse(&idm, &y_all, &held),
    };
    info!(
        train_mse = report.train_mse,
        heldout_mse = report.heldout_mse,
        baseline_mse = report.heldout_mean_baseline_mse,
        "idm trained"
    );
    Ok((idm, report))
}

/// The model's input rows: each state and its change, `[s, s' - s]`.
fn idm_inputs(data: &IdmData) -> Vec<f32> {
    let o = data.obs_dim;
    data.obs
        .chunks_exact(o)
        .zip(data.next_obs.chunks_exact(o))
        .flat_map(|(s, s2)| {
            let delta = s2.iter().zip(s).map(|(b, a)| b - a);
            s.iter().copied().chain(delta).collect::<Vec<_>>()
        })
        .collect()
}

/// An untrained model (seeded layers) standardising with the training rows' statistics.
fn init_idm(data: &IdmData, inputs: &[f32], train: &[i64], settings: &IdmSettings) -> Idm {
    let (o, a, d) = (data.obs_dim, data.action_dim, settings.device);
    let (in_mean, in_std) = column_stats(inputs, 2 * o, train);
    let (out_mean, out_std) = column_stats(&data.action, a, train);
    let mut sizes = vec![2 * o];
    sizes.extend_from_slice(&settings.hidden);
    sizes.push(a);
    let mut init = stream(settings.seed, 2);
    Idm {
        obs_dim: o,
        action_dim: a,
        hidden: settings.hidden.clone(),
        input_mean: Tensor::from_slice(&in_mean).to_device(d),
        input_std: Tensor::from_slice(&in_std).to_device(d),
        output_mean: Tensor::from_slice(&out_mean).to_device(d),
        output_std: Tensor::from_slice(&out_std).to_device(d),
        layers: layers(&mut init, &sizes, d),
        epochs: settings.epochs,
        seed: settings.seed,
    }
}

/// Adam on shuffled minibatches of the training rows, on standardised
/// actions; each epoch's mean loss.
fn fit_idm(
    idm: &Idm,
    x_all: &Tensor,
    y_all: &Tensor,
    train: &[i64],
    settings: &IdmSettings,
) -> Vec<f64> {
    let d = settings.device;
    let y_norm = (y_all - &idm.output_mean) / &idm.output_std;
    let params: Vec<&Tensor> = idm
        .layers
        .iter()
        .flat_map(|l| [&l.weight, &l.bias])
        .collect();
    let mut adam = Adam::new(&params, settings.learning_rate);
    let mut shuffle = stream(settings.seed, 3);
    let mut epoch_losses = Vec::with_capacity(settings.epochs);
    for epoch in 0..settings.epochs {
        let (mut sum, mut count) = (0.0, 0usize);
        for idx in minibatches(train, settings.batch_size, &mut shuffle) {
            let idx = idx.to_device(d);
            let x = x_all.index_select(0, &idx);
            let y = y_norm.index_select(0, &idx);
            let loss = idm.raw(&x).mse_loss(&y, Reduction::Mean);
            let grads = Tensor::run_backward(&[&loss], &params, false, false);
            adam.step(&params, &grads);
            sum += scalar(&loss);
            count += 1;
        }
        let loss = sum / count.max(1) as f64;
        info!(epoch, loss, "idm epoch");
        epoch_losses.push(loss);
    }
    epoch_losses
}

/// The model's mean squared error in action units on `rows` (NaN for none).
fn idm_mse(idm: &Idm, x_all: &Tensor, y_all: &Tensor, rows: &[i64]) -> f64 {
    if rows.is_empty() {
        return f64::NAN;
    }
    let _guard = tch::no_grad_guard();
    let idx = Tensor::from_slice(rows).to_device(x_all.device());
    let x = x_all.index_select(0, &idx);
    let y = y_all.index_select(0, &idx);
    let pred = idm.raw(&x) * &idm.output_std + &idm.output_mean;
    scalar(&pred.mse_loss(&y, Reduction::Mean))
}

/// The error of always answering the training rows' mean action, on `held` (NaN for none).
fn mean_baseline_mse(idm: &Idm, y_all: &Tensor, held: &[i64]) -> f64 {
    if held.is_empty() {
        return f64::NAN;
    }
    let _guard = tch::no_grad_guard();
    let idx = Tensor::from_slice(held).to_device(y_all.device());
    let y = y_all.index_select(0, &idx);
    scalar(&(&y - &idm.output_mean).square().mean(Kind::Float))
}
