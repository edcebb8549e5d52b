//! The SAC learner: twin critics with polyak-averaged targets, a tanh-squashed
//! Gaussian actor with gSDE, an automatically tuned entropy coefficient, and one
//! gradient step per [`Sac::update`], in Stable-Baselines3's order.
//!
//! One update: draw the exploration matrix (gSDE) or the per-row noise; sample
//! `a_pi ~ pi(s)`; step `log alpha` on `-(log alpha (log pi + H_target))`; build
//! the target `r + (1 - d) gamma (min Q_targ(s', a') - alpha log pi(a'|s'))` with
//! `a' ~ pi(s')`; step the critics on `0.5 (MSE(Q_1) + MSE(Q_2))`; step the actor
//! on `alpha log pi(a_pi|s) - min Q(s, a_pi)` (the critics after their step);
//! move the targets `theta' <- (1 - tau) theta' + tau theta`. Gradients are taken
//! with respect to each loss's own parameters only, so the actor loss does not
//! compute critic weight gradients.

use l2e_core::config::{EntCoef, RunConfig};
use tch::{Device, Kind, Tensor};

use crate::adam::Adam;
use crate::batch::Batch;
use crate::gsde::{self, Sample};
use crate::nets::{Actor, LOG_STD_BOUNDS, LogStd, Precision, TwinCritic};
use crate::rng::NoiseRng;
use crate::{Error, Result};

/// Everything that shapes a learner.
#[derive(Debug, Clone, PartialEq)]
pub struct SacSettings {
    /// Policy and critic state input (observation plus plan encoding).
    pub input_dim: usize,
    /// Action components.
    pub action_dim: usize,
    /// Hidden layers of the actor and of each critic.
    pub net_arch: Vec<usize>,
    /// Discount.
    pub gamma: f64,
    /// Polyak coefficient.
    pub tau: f64,
    /// Adam learning rate (all three optimisers).
    pub learning_rate: f64,
    /// gSDE (true) or a diagonal Gaussian.
    pub use_sde: bool,
    /// Initial log std (gSDE).
    pub log_std_init: f64,
    /// Entropy coefficient: tuned from an initial value, or fixed.
    pub ent_coef: EntCoef,
    /// Target entropy of the tuned coefficient.
    pub target_entropy: f64,
    /// Seed of network initialisation (libtorch) and of the noise stream.
    pub seed: u64,
    /// Compute device.
    pub device: Device,
    /// Arithmetic of the hidden layers (float32 by default, as SB3).
    pub precision: Precision,
}

impl SacSettings {
    /// Settings from a run configuration (`[sac]`, the scenario, the run seed).
    pub fn from_config(config: &RunConfig) -> Result<Self> {
        let sac = config.sac();
        Ok(SacSettings {
            input_dim: config.policy_input_dim(),
            action_dim: config.scenario().action_dim(),
            net_arch: sac.net_arch.clone(),
            gamma: sac.gamma,
            tau: sac.tau,
            learning_rate: sac.learning_rate,
            use_sde: sac.use_sde,
            log_std_init: sac.log_std_init,
            ent_coef: sac.ent_coef,
            target_entropy: config.target_entropy(),
            seed: config.run().seed,
            device: crate::select_device(sac.device)?,
            precision: Precision::F32,
        })
    }

    fn validate(&self) -> Result<()> {
        let bad = |name, reason: &str| {
            Err(Error::Invalid {
                name,
                reason: reason.into(),
            })
        };
        if self.net_arch.is_empty() || self.net_arch.contains(&0) {
            return bad(
                "net_arch",
                "needs at least one hidden layer and no empty layer",
            );
        }
        if self.input_dim == 0 || self.action_dim == 0 {
            return bad("input_dim", "input and action widths must be positive");
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad("tau", "must lie in [0, 1]");
        }
        Ok(())
    }
}

/// Scalars of one gradient step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// `0.5 (MSE(Q_1) + MSE(Q_2))`.
    pub critic: f64,
    /// `mean(alpha log pi - min Q)`.
    pub actor: f64,
    /// Entropy coefficient used in this step (before its own update).
    pub ent_coef: f64,
    /// Entropy-coefficient loss (0 when fixed).
    pub ent_coef_loss: f64,
    /// `-mean(log pi(a_pi | s))`, the entropy estimate.
    pub entropy: f64,
    /// Mean of `Q_1(s, a)` over the batch.
    pub q_mean: f64,
}

/// The learner's networks, optimisers, coefficient, counters and noise stream.
#[derive(Debug)]
pub struct Sac {
    pub(crate) settings: SacSettings,
    pub(crate) actor: Actor,
    pub(crate) critic: TwinCritic,
    pub(crate) critic_target: TwinCritic,
    pub(crate) log_alpha: Tensor,
    pub(crate) actor_opt: Adam,
    pub(crate) critic_opt: Adam,
    pub(crate) alpha_opt: Adam,
    pub(crate) rng: NoiseRng,
    pub(crate) steps: u64,
}

impl Sac {
    /// Freshly initialised networks (seeded with `tch::manual_seed(settings.seed)`).
    pub fn new(settings: SacSettings) -> Result<Self> {
        settings.validate()?;
        tch::manual_seed(settings.seed as i64);
        let d = settings.device;
        let (i, a, arch) = (
            settings.input_dim,
            settings.action_dim,
            settings.net_arch.as_slice(),
        );
        let p = settings.precision;
        let actor = Actor::new(i, arch, a, settings.use_sde, settings.log_std_init, p, d);
        let critic = TwinCritic::new(i, arch, a, p, d);
        let critic_target = critic.detached_copy();
        let init = match settings.ent_coef {
            EntCoef::Auto { init } | EntCoef::Fixed(init) => init,
        };
        if init <= 0.0 {
            return Err(Error::Invalid {
                name: "ent_coef",
                reason: format!("must be positive, got {init}"),
            });
        }
        let log_alpha = Tensor::full([1], init.ln(), (Kind::Float, d)).set_requires_grad(true);
        let lr = settings.learning_rate;
        let actor_opt = Adam::new(&tensors(&actor.params()), lr);
        let critic_opt = Adam::new(&tensors(&critic.params()), lr);
        let alpha_opt = Adam::new(&[&log_alpha], lr);
        let rng = NoiseRng::new(settings.seed);
        Ok(Sac {
            settings,
            actor,
            critic,
            critic_target,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            rng,
            steps: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &SacSettings {
        &self.settings
    }

    /// Gradient steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The current entropy coefficient.
    pub fn ent_coef(&self) -> f64 {
        self.log_alpha.double_value(&[0]).exp()
    }

    /// The actor (for the weight export and parity tests).
    pub fn actor(&self) -> &Actor {
        &self.actor
    }

    /// The online critics.
    pub fn critic(&self) -> &TwinCritic {
        &self.critic
    }

    /// The target critics.
    pub fn critic_target(&self) -> &TwinCritic {
        &self.critic_target
    }

    fn normals(&mut self, shape: &[i64]) -> Tensor {
        let n = shape.iter().product::<i64>() as usize;
        let v = self.rng.normals(n);
        Tensor::from_slice(&v)
            .view(shape)
            .to_device(self.settings.device)
    }

    fn sample(&self, obs: &Tensor, eps: &Tensor) -> Sample {
        let out = self.actor.forward(obs);
        match &self.actor.log_std {
            LogStd::Sde(log_std) => gsde::sample_sde(&out.mean, &out.latent, log_std, eps),
            LogStd::Head(head) => {
                let log_std = head
                    .forward(&out.latent)
                    .clamp(LOG_STD_BOUNDS.0, LOG_STD_BOUNDS.1);
                gsde::sample_diag(&out.mean, &log_std, eps)
            }
        }
    }

    /// One gradient step on `batch`.
    pub fn update(&mut self, batch: &Batch) -> Result<Losses> {
        let (obs_dim, action_dim) = (
            batch.obs.size()[1] as usize,
            batch.action.size()[1] as usize,
        );
        if obs_dim != self.settings.input_dim || action_dim != self.settings.action_dim {
            return Err(Error::BatchShape {
                obs_dim,
                action_dim,
                want_obs: self.settings.input_dim,
                want_action: self.settings.action_dim,
            });
        }
        let b = batch.len() as i64;
        let a = self.settings.action_dim as i64;
        // Noise: one exploration matrix for the step (SB3 `reset_noise`), or per row.
        let (eps_pi, eps_next) = match &self.actor.log_std {
            LogStd::Sde(t) => {
                let m = self.normals(&t.size());
                (m.shallow_clone(), m)
            }
            LogStd::Head(_) => (self.normals(&[b, a]), self.normals(&[b, a])),
        };

        let pi = self.sample(&batch.obs, &eps_pi);

        // Entropy coefficient.
        let ent_coef = self.log_alpha.detach().exp();
        let mut ent_coef_loss = 0.0;
        if let EntCoef::Auto { .. } = self.settings.ent_coef {
            let target = pi.log_prob.detach() + self.settings.target_entropy;
            let loss = (&self.log_alpha * target).mean(Kind::Float).neg();
            ent_coef_loss = loss.double_value(&[]);
            let grads = Tensor::run_backward(&[&loss], &[&self.log_alpha], false, false);
            self.alpha_opt.step(&[&self.log_alpha], &grads);
        }

        // Critic target.
        let target_q = tch::no_grad(|| {
            let next = self.sample(&batch.next_obs, &eps_next);
            let q_next = self.critic_target.min_q(&batch.next_obs, &next.action);
            let soft = q_next - &ent_coef * next.log_prob.unsqueeze(1);
            &batch.reward + (batch.done.neg() + 1.0) * soft * self.settings.gamma
        });

        // Critics.
        let (q1, q2) = self.critic.forward(&batch.obs, &batch.action);
        let critic_loss = (q1.mse_loss(&target_q, tch::Reduction::Mean)
            + q2.mse_loss(&target_q, tch::Reduction::Mean))
            * 0.5;
        let critic_params = tensors(&self.critic.params());
        let grads = Tensor::run_backward(&[&critic_loss], &critic_params, false, false);
        self.critic_opt.step(&critic_params, &grads);

        // Actor, against the updated critics.
        let q_pi = self.critic.min_q(&batch.obs, &pi.action);
        let actor_loss = (&ent_coef * pi.log_prob.unsqueeze(1) - q_pi).mean(Kind::Float);
        let actor_params = tensors(&self.actor.params());
        let grads = Tensor::run_backward(&[&actor_loss], &actor_params, false, false);
        self.actor_opt.step(&actor_params, &grads);

        self.polyak();
        self.steps += 1;

        Ok(Losses {
            critic: critic_loss.double_value(&[]),
            actor: actor_loss.double_value(&[]),
            ent_coef: ent_coef.double_value(&[0]),
            ent_coef_loss,
            entropy: -pi.log_prob.detach().mean(Kind::Float).double_value(&[]),
            q_mean: q1.detach().mean(Kind::Float).double_value(&[]),
        })
    }

    /// `theta' <- (1 - tau) theta' + tau theta` for every critic parameter.
    pub fn polyak(&mut self) {
        let _guard = tch::no_grad_guard();
        let tau = self.settings.tau;
        for ((_, target), (_, online)) in self
            .critic_target
            .params()
            .into_iter()
            .zip(self.critic.params())
        {
            let _ = target.shallow_clone().lerp_(online, tau);
        }
    }

    /// Deterministic actions `tanh(mean)` for a batch of inputs `[B, input_dim]`.
    pub fn act_deterministic(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| self.actor.forward(obs).mean.tanh())
    }
}

/// The tensors of a named parameter list.
pub(crate) fn tensors<'a>(named: &[(String, &'a Tensor)]) -> Vec<&'a Tensor> {
    named.iter().map(|(_, t)| *t).collect()
}
