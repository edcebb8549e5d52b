//! Networks: ReLU MLPs, the SAC actor (tanh-squashed Gaussian, gSDE or diagonal) and the twin critics.
//!
//! Parameters are plain leaf tensors (not a `VarStore`) so that the optimiser,
//! the polyak update, checkpoints and the weight export all walk one ordered,
//! named list. Initialisation is PyTorch's `nn.Linear` default (uniform in
//! ±1/sqrt(fan_in) for weights and biases), as Stable-Baselines3's SAC uses.

use l2e_core::formats::policy;
use tch::{Device, Kind, Tensor};

/// The gSDE actor's mean clipping ([`policy::CLIP_MEAN`]) as tch's scalar.
pub(crate) const CLIP_MEAN: f64 = policy::CLIP_MEAN as f64;
/// The diagonal actor's log-std bounds ([`policy::LOG_STD_BOUNDS`]) as tch's scalars.
pub(crate) const LOG_STD_BOUNDS: (f64, f64) = (
    policy::LOG_STD_BOUNDS.0 as f64,
    policy::LOG_STD_BOUNDS.1 as f64,
);

/// Arithmetic of the hidden layers' matrix products.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// float32 throughout (Stable-Baselines3's arithmetic).
    #[default]
    F32,
    /// bfloat16 matrix products and activations inside the MLPs (AMX / tensor cores),
    /// float32 master weights, heads, losses and optimiser state (autocast-style
    /// mixed precision; gradients pass through bf16).
    Bf16,
}

/// A fully connected layer `y = x W^T + b`, `W: [out, in]`.
#[derive(Debug)]
pub struct Linear {
    /// `[out, in]`.
    pub weight: Tensor,
    /// `[out]`.
    pub bias: Tensor,
}

impl Linear {
    fn new(input: usize, output: usize, device: Device) -> Self {
        let bound = 1.0 / (input as f64).sqrt();
        let init = |shape: &[i64]| {
            let mut t = Tensor::empty(shape, (Kind::Float, device));
            let _ = t.uniform_(-bound, bound);
            t.set_requires_grad(true)
        };
        Linear {
            weight: init(&[output as i64, input as i64]),
            bias: init(&[output as i64]),
        }
    }

    /// Applies the layer: `[B, in] -> [B, out]`, or for the stacked layer of
    /// an agent group (`W: [G, out, in]`, `b: [G, out]`) `[G, B, in] -> [G, B, out]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        affine(x, &self.weight, &self.bias)
    }

    /// The layers of `agents` stacked along a new first dimension (an agent group's layer).
    fn stack(agents: &[&Linear]) -> Linear {
        Linear {
            weight: stack_leaf(agents.iter().map(|l| &l.weight)),
            bias: stack_leaf(agents.iter().map(|l| &l.bias)),
        }
    }
}

/// `x W^T + b`; with a stacked `W` (`[G, out, in]`) one batched matrix product.
fn affine(x: &Tensor, weight: &Tensor, bias: &Tensor) -> Tensor {
    if weight.dim() == 3 {
        bias.unsqueeze(1)
            .baddbmm(x, &weight.transpose(1, 2), 1.0, 1.0)
    } else {
        x.linear(weight, Some(bias))
    }
}

/// A new leaf tensor that requires grad: `tensors` stacked along a new first dimension.
fn stack_leaf<'a>(tensors: impl Iterator<Item = &'a Tensor>) -> Tensor {
    let parts: Vec<Tensor> = tensors.map(Tensor::detach).collect();
    Tensor::stack(&parts, 0).set_requires_grad(true)
}

/// Linear layers with ReLU after each but (optionally) the last.
#[derive(Debug)]
pub struct Mlp {
    /// The layers in order.
    pub layers: Vec<Linear>,
    relu_last: bool,
    precision: Precision,
}

impl Mlp {
    fn new(sizes: &[usize], relu_last: bool, precision: Precision, device: Device) -> Self {
        let layers = sizes
            .windows(2)
            .map(|w| Linear::new(w[0], w[1], device))
            .collect();
        Mlp {
            layers,
            relu_last,
            precision,
        }
    }

    /// Applies the layers (float32 in and out, whatever the precision inside).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let n = self.layers.len();
        let mut h = match self.precision {
            Precision::F32 => x.shallow_clone(),
            Precision::Bf16 => x.to_kind(Kind::BFloat16),
        };
        for (i, layer) in self.layers.iter().enumerate() {
            let y = match self.precision {
                Precision::F32 => layer.forward(&h),
                Precision::Bf16 => affine(
                    &h,
                    &layer.weight.to_kind(Kind::BFloat16),
                    &layer.bias.to_kind(Kind::BFloat16),
                ),
            };
            h = if i + 1 < n || self.relu_last {
                y.relu()
            } else {
                y
            };
        }
        match self.precision {
            Precision::F32 => h,
            Precision::Bf16 => h.to_kind(Kind::Float),
        }
    }

    fn stack(agents: &[&Mlp]) -> Mlp {
        Mlp {
            layers: (0..agents[0].layers.len())
                .map(|i| Linear::stack(&agents.iter().map(|m| &m.layers[i]).collect::<Vec<_>>()))
                .collect(),
            relu_last: agents[0].relu_last,
            precision: agents[0].precision,
        }
    }

    fn push_params<'a>(&'a self, prefix: &str, out: &mut Vec<(String, &'a Tensor)>) {
        for (i, l) in self.layers.iter().enumerate() {
            out.push((format!("{prefix}.{i}.weight"), &l.weight));
            out.push((format!("{prefix}.{i}.bias"), &l.bias));
        }
    }
}

/// How the actor's standard deviation is parameterised.
#[derive(Debug)]
pub enum LogStd {
    /// gSDE with `full_std`: one log std per (latent feature, action) pair, `[latent, action]`.
    Sde(Tensor),
    /// Diagonal Gaussian: a linear head on the latent features, clamped to [`LOG_STD_BOUNDS`].
    Head(Linear),
}

/// The policy: latent MLP, mean head, log std.
#[derive(Debug)]
pub struct Actor {
    /// ReLU MLP from the input to the last hidden layer (the gSDE features).
    pub latent: Mlp,
    /// Mean of the pre-squash Gaussian.
    pub mu: Linear,
    /// Standard deviation parameters.
    pub log_std: LogStd,
}

/// What the actor computes for a batch of inputs.
pub struct ActorOut {
    /// Pre-squash mean `[B, A]` (clipped to ±[`CLIP_MEAN`] with gSDE).
    pub mean: Tensor,
    /// Last hidden layer `[B, L]`.
    pub latent: Tensor,
}

impl Actor {
    /// A freshly initialised actor.
    pub fn new(
        input: usize,
        net_arch: &[usize],
        action: usize,
        use_sde: bool,
        log_std_init: f64,
        precision: Precision,
        device: Device,
    ) -> Self {
        let mut sizes = vec![input];
        sizes.extend_from_slice(net_arch);
        let last = *sizes.last().expect("non-empty");
        let latent = Mlp::new(&sizes, true, precision, device);
        let mu = Linear::new(last, action, device);
        let log_std = if use_sde {
            let t = Tensor::full(
                [last as i64, action as i64],
                log_std_init,
                (Kind::Float, device),
            );
            LogStd::Sde(t.set_requires_grad(true))
        } else {
            LogStd::Head(Linear::new(last, action, device))
        };
        Actor {
            latent,
            mu,
            log_std,
        }
    }

    /// Latent features and (clipped) mean.
    pub fn forward(&self, x: &Tensor) -> ActorOut {
        let latent = self.latent.forward(x);
        let mut mean = self.mu.forward(&latent);
        if matches!(self.log_std, LogStd::Sde(_)) {
            mean = mean.clamp(-CLIP_MEAN, CLIP_MEAN);
        }
        ActorOut { mean, latent }
    }

    /// The actors of an agent group stacked along a new first dimension (all
    /// of one shape).
    pub fn stack(agents: &[&Actor]) -> Actor {
        let log_std = match &agents[0].log_std {
            LogStd::Sde(_) => LogStd::Sde(stack_leaf(agents.iter().map(|a| match &a.log_std {
                LogStd::Sde(t) => t,
                LogStd::Head(_) => unreachable!("agents of one group share their settings"),
            }))),
            LogStd::Head(_) => LogStd::Head(Linear::stack(
                &agents
                    .iter()
                    .map(|a| match &a.log_std {
                        LogStd::Head(l) => l,
                        LogStd::Sde(_) => unreachable!("agents of one group share their settings"),
                    })
                    .collect::<Vec<_>>(),
            )),
        };
        Actor {
            latent: Mlp::stack(&agents.iter().map(|a| &a.latent).collect::<Vec<_>>()),
            mu: Linear::stack(&agents.iter().map(|a| &a.mu).collect::<Vec<_>>()),
            log_std,
        }
    }

    /// Named parameters in a fixed order (the names of the weight export).
    pub fn params(&self) -> Vec<(String, &Tensor)> {
        let mut out = Vec::new();
        self.latent.push_params("latent", &mut out);
        out.push(("mu.weight".into(), &self.mu.weight));
        out.push(("mu.bias".into(), &self.mu.bias));
        match &self.log_std {
            LogStd::Sde(t) => out.push(("log_std".into(), t)),
            LogStd::Head(l) => {
                out.push(("log_std.weight".into(), &l.weight));
                out.push(("log_std.bias".into(), &l.bias));
            }
        }
        out
    }
}

/// Two Q networks `Q_k(s, a)`, each a ReLU MLP ending in one output.
#[derive(Debug)]
pub struct TwinCritic {
    /// The two networks.
    pub q: [Mlp; 2],
}

impl TwinCritic {
    /// Freshly initialised critics.
    pub fn new(
        input: usize,
        net_arch: &[usize],
        action: usize,
        precision: Precision,
        device: Device,
    ) -> Self {
        let mut sizes = vec![input + action];
        sizes.extend_from_slice(net_arch);
        sizes.push(1);
        let mlp = || Mlp::new(&sizes, false, precision, device);
        TwinCritic { q: [mlp(), mlp()] }
    }

    /// The critics of an agent group stacked along a new first dimension.
    pub fn stack(agents: &[&TwinCritic]) -> TwinCritic {
        let q = |k: usize| Mlp::stack(&agents.iter().map(|c| &c.q[k]).collect::<Vec<_>>());
        TwinCritic { q: [q(0), q(1)] }
    }

    /// `(Q_1, Q_2)`, each `[B, 1]` (`[G, B, 1]` for a group).
    pub fn forward(&self, obs: &Tensor, action: &Tensor) -> (Tensor, Tensor) {
        let x = Tensor::cat(&[obs, action], -1);
        (self.q[0].forward(&x), self.q[1].forward(&x))
    }

    /// `min(Q_1, Q_2)`.
    pub fn min_q(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        let (a, b) = self.forward(obs, action);
        a.minimum(&b)
    }

    /// Named parameters in a fixed order.
    pub fn params(&self) -> Vec<(String, &Tensor)> {
        let mut out = Vec::new();
        self.q[0].push_params("q0", &mut out);
        self.q[1].push_params("q1", &mut out);
        out
    }

    /// A copy that does not require grad (the target networks).
    pub fn detached_copy(&self) -> Self {
        let copy = |m: &Mlp| Mlp {
            layers: m
                .layers
                .iter()
                .map(|l| Linear {
                    weight: l.weight.detach().copy(),
                    bias: l.bias.detach().copy(),
                })
                .collect(),
            relu_last: m.relu_last,
            precision: m.precision,
        };
        TwinCritic {
            q: [copy(&self.q[0]), copy(&self.q[1])],
        }
    }
}
