//! Sampling and log-probabilities of the tanh-squashed Gaussian policy, with gSDE as
//! Stable-Baselines3's `StateDependentNoiseDistribution` (full_std, learned features,
//! no expln) and the diagonal Gaussian otherwise.
//!
//! gSDE: with latent features `z` (last hidden layer, `[B, L]`) and `sigma =
//! exp(log_std)` (`[L, A]`), the exploration matrix is `E = sigma * eps`, `eps ~
//! N(0, 1)^{L x A}`, drawn once per episode by an actor and once per gradient step
//! by the learner (SB3's `reset_noise` in `SAC.train`); the noise is `z E`, the
//! pre-squash action `u = mu + z E` and the action `tanh(u)`. The log-probability is
//! that of `N(mu, sqrt(z^2 sigma^2 + 1e-6))` at `u`, summed over actions, minus
//! `sum log(1 - tanh(u)^2 + 1e-6)`. SB3 recovers `u` as `atanh` of the clamped
//! action; here `u` is kept, which is the same value without the round trip.

use tch::{Kind, Tensor};

/// SB3's variance epsilon of the gSDE distribution.
pub const SDE_EPS: f64 = 1e-6;
/// SB3's epsilon of the tanh log-det correction.
pub const SQUASH_EPS: f64 = 1e-6;
pub(crate) const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// A squashed sample with its log-probability.
pub struct Sample {
    /// `tanh(u)`, `[B, A]`, in (-1, 1).
    pub action: Tensor,
    /// `log pi(action | s)`, `[B]`.
    pub log_prob: Tensor,
}

/// `log N(u; mean, std)` summed over the last dimension, with `u - mean = noise`.
fn gaussian_log_prob(noise: &Tensor, std: &Tensor) -> Tensor {
    let z = noise / std;
    (z.square() * -0.5 - std.log() - HALF_LN_2PI).sum_dim_intlist(-1, false, Kind::Float)
}

/// `sum log(1 - tanh(u)^2 + eps)` over the last dimension.
fn squash_correction(action: &Tensor) -> Tensor {
    (action.square().neg() + (1.0 + SQUASH_EPS))
        .log()
        .sum_dim_intlist(-1, false, Kind::Float)
}

/// gSDE standard deviation of the pre-squash Gaussian: `sqrt(z^2 exp(log_std)^2 + eps)`, `[B, A]`.
pub fn sde_std(latent: &Tensor, log_std: &Tensor) -> Tensor {
    let var = latent.square().matmul(&(log_std * 2.0).exp());
    (var + SDE_EPS).sqrt()
}

/// A gSDE sample given the mean `[B, A]`, the latent features `[B, L]`,
/// `log_std` `[L, A]` and the standard normal draws `eps` `[L, A]` of the
/// exploration matrix (the gradient reaches `log_std` through `exp(log_std) * eps`).
pub fn sample_sde(mean: &Tensor, latent: &Tensor, log_std: &Tensor, eps: &Tensor) -> Sample {
    let exploration = log_std.exp() * eps;
    let noise = latent.matmul(&exploration);
    let action = (mean + &noise).tanh();
    let log_prob =
        gaussian_log_prob(&noise, &sde_std(latent, log_std)) - squash_correction(&action);
    Sample { action, log_prob }
}

/// A diagonal Gaussian sample: `log_std` `[B, A]` (already clamped), `eps` `[B, A]`.
pub fn sample_diag(mean: &Tensor, log_std: &Tensor, eps: &Tensor) -> Sample {
    let std = log_std.exp();
    let noise = &std * eps;
    let action = (mean + &noise).tanh();
    let log_prob = gaussian_log_prob(&noise, &std) - squash_correction(&action);
    Sample { action, log_prob }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gSDE log-probability equals the closed form for one row, computed by hand.
    #[test]
    fn sde_log_prob_matches_the_formula() {
        let mean = Tensor::from_slice(&[0.1f32, -0.2]).view([1, 2]);
        let latent = Tensor::from_slice(&[0.5f32, 1.5, -1.0]).view([1, 3]);
        let log_std = Tensor::from_slice(&[-1.0f32, -2.0, -0.5, -1.5, -3.0, -0.7]).view([3, 2]);
        let eps = Tensor::from_slice(&[0.3f32, -1.1, 0.8, 0.2, -0.4, 1.7]).view([3, 2]);
        let s = sample_sde(&mean, &latent, &log_std, &eps);
        let z = [0.5f64, 1.5, -1.0];
        let ls = [[-1.0f64, -2.0], [-0.5, -1.5], [-3.0, -0.7]];
        let e = [[0.3f64, -1.1], [0.8, 0.2], [-0.4, 1.7]];
        let mu = [0.1f64, -0.2];
        let mut want = 0.0;
        for a in 0..2 {
            let noise: f64 = (0..3).map(|l| z[l] * ls[l][a].exp() * e[l][a]).sum();
            let var: f64 = (0..3)
                .map(|l| z[l] * z[l] * (2.0 * ls[l][a]).exp())
                .sum::<f64>()
                + SDE_EPS;
            let u = mu[a] + noise;
            want += -noise * noise / (2.0 * var) - 0.5 * var.ln() - HALF_LN_2PI;
            want -= (1.0 - u.tanh().powi(2) + SQUASH_EPS).ln();
        }
        let got = s.log_prob.double_value(&[0]);
        assert!((got - want).abs() < 1e-4, "got {got} want {want}");
    }
}
