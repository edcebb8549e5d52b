//! The policy MLP in pure Rust (nalgebra, f32): loads the learner's safetensors
//! export and computes deterministic and gSDE-exploring actions without libtorch.
//!
//! The format is `l2e-policy-v1` (declared in `l2e_core::formats::policy`):
//! ReLU hidden layers `latent.{i}`, the mean head `mu` (clamped to ±`clip_mean`
//! with gSDE), and either the gSDE `log_std` `[L, A]` or the diagonal head
//! `log_std.{weight,bias}`. The deterministic action is `tanh(mu)`; the gSDE
//! action is `tanh(mu + z E)` with `z` the last hidden layer and
//! `E = exp(log_std) * eps`, `eps ~ N(0, 1)^{L x A}` drawn once per episode
//! ([`ExplorationMatrix`], SB3's `full_std` gSDE).
//! A forward pass allocates nothing: every layer writes into a scratch vector.

use l2e_core::formats::policy::{CLIP_MEAN, LATENT, LOG_STD, LOG_STD_BOUNDS, MU, PolicyHeader};
use l2e_core::formats::tensors::{f32_bytes, open, read_f32, write_f32};
use l2e_core::nn::{Dense, DenseMlp};
use nalgebra::{DMatrix, DVectorView, DVectorViewMut};
use rand::RngCore;
use safetensors::SafeTensors;

use crate::{Error, Result};

/// How exploration noise is parameterised.
#[derive(Debug, Clone)]
enum Std {
    /// gSDE: `log_std` `[L, A]`, column-major.
    Sde(DMatrix<f32>),
    /// Diagonal Gaussian: a linear head on the latent features.
    Head(Dense),
}

/// The policy network with its scratch buffers.
#[derive(Debug, Clone)]
pub struct Policy {
    header: PolicyHeader,
    latent: DenseMlp,
    mu: Dense,
    std: Std,
    /// The latent features `z` of the last forward pass.
    z: Vec<f32>,
    scratch: Vec<f32>,
    mean: Vec<f32>,
    extra: Vec<f32>,
}

/// A gSDE exploration matrix `E = exp(log_std) * eps` (`[L, A]`), drawn once per episode.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorationMatrix {
    e: DMatrix<f32>,
}

fn invalid(field: &str, reason: impl Into<String>) -> Error {
    Error::invalid(field, reason)
}

/// Core's weights error as this crate's, naming the same tensor or key.
fn weights(e: l2e_core::Error) -> Error {
    match e {
        l2e_core::Error::Weights { tensor, reason } => invalid(&tensor, reason),
        other => invalid("policy", other.to_string()),
    }
}

/// The tensor of `st` that a policy with `header` does not have, if any.
fn unexpected_tensor(st: &SafeTensors<'_>, header: &PolicyHeader) -> Option<String> {
    let expected = header.tensor_names();
    st.names()
        .into_iter()
        .find(|n| !expected.iter().any(|e| e == *n))
        .map(str::to_string)
}

impl Policy {
    /// Reads and validates a policy export: metadata, tensor names, dtypes, shapes
    /// and finite values; an error names the tensor or `metadata.<key>` at fault.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Policy> {
        let (metadata, st) = open(bytes, "policy").map_err(weights)?;
        let header = PolicyHeader::from_metadata(&metadata).map_err(weights)?;
        let (last, actions) = (header.latent_dim(), header.action_dim);
        let latent = DenseMlp::read(&st, LATENT, &header.latent_sizes(), true).map_err(weights)?;
        let mu = Dense::read(&st, MU, last, actions).map_err(weights)?;
        let std = if header.use_sde {
            let v = read_f32(&st, LOG_STD, &[last, actions]).map_err(weights)?;
            // Row-major [L, A] on disk: the column-major [A, L] transposed.
            Std::Sde(DMatrix::from_column_slice(actions, last, &v).transpose())
        } else {
            Std::Head(Dense::read(&st, LOG_STD, last, actions).map_err(weights)?)
        };
        if let Some(extra) = unexpected_tensor(&st, &header) {
            return Err(invalid(&extra, "unexpected tensor"));
        }
        Ok(Policy {
            latent,
            mu,
            std,
            z: Vec::with_capacity(last),
            scratch: Vec::new(),
            mean: Vec::with_capacity(actions),
            extra: vec![0.0; actions],
            header,
        })
    }

    /// The learner step count the weights were exported at.
    pub fn version(&self) -> u64 {
        self.header.version
    }

    /// Input width (observation plus plan encoding).
    pub fn input_dim(&self) -> usize {
        self.header.input_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.header.action_dim
    }

    /// Hidden layer widths.
    pub fn net_arch(&self) -> &[usize] {
        &self.header.net_arch
    }

    /// Width of the last hidden layer (the gSDE features).
    pub fn latent_dim(&self) -> usize {
        self.header.latent_dim()
    }

    /// Whether the policy explores with gSDE (else a diagonal Gaussian).
    pub fn use_sde(&self) -> bool {
        matches!(self.std, Std::Sde(_))
    }

    fn check(&self, obs: &[f32], out: &[f32]) -> Result<()> {
        if obs.len() != self.input_dim() {
            return Err(Error::BadLength {
                what: "observation",
                expected: self.input_dim(),
                got: obs.len(),
            });
        }
        if out.len() != self.action_dim() {
            return Err(Error::BadLength {
                what: "action",
                expected: self.action_dim(),
                got: out.len(),
            });
        }
        Ok(())
    }

    /// Latent features into `z` and the (clipped with gSDE) mean into `mean`.
    fn forward(&mut self, obs: &[f32]) {
        self.latent.forward(obs, &mut self.scratch, &mut self.z);
        self.mu.apply(&self.z, false, &mut self.mean);
        if let Std::Sde(_) = self.std {
            let c = self.header.clip_mean;
            self.mean.iter_mut().for_each(|v| *v = v.clamp(-c, c));
        }
    }

    /// The deterministic action `tanh(mu(obs))` into `out` (SB3's `deterministic=True`).
    pub fn deterministic_action(&mut self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        self.check(obs, out)?;
        self.forward(obs);
        for (o, m) in out.iter_mut().zip(self.mean.iter()) {
            *o = m.tanh();
        }
        Ok(())
    }

    /// The gSDE action `tanh(mu(obs) + z(obs) E)` into `out` for the episode's matrix `E`.
    pub fn explore_action(
        &mut self,
        obs: &[f32],
        matrix: &ExplorationMatrix,
        out: &mut [f32],
    ) -> Result<()> {
        self.check(obs, out)?;
        let (l, a) = (self.latent_dim(), self.action_dim());
        if !self.use_sde() || matrix.e.shape() != (l, a) {
            return Err(invalid(
                "exploration_matrix",
                format!(
                    "shape {:?} does not fit a gSDE policy with {l} features and {a} actions",
                    matrix.e.shape()
                ),
            ));
        }
        self.forward(obs);
        let z = DVectorView::from_slice(&self.z, l);
        DVectorViewMut::from_slice(&mut self.extra, a).gemv_tr(1.0, &matrix.e, &z, 0.0);
        for ((o, m), n) in out.iter_mut().zip(self.mean.iter()).zip(self.extra.iter()) {
            *o = (m + n).tanh();
        }
        Ok(())
    }

    /// The diagonal-Gaussian action `tanh(mu + exp(clamp(log_std(z), -20, 2)) * eps)`
    /// for a policy exported without gSDE; `eps` are `action_dim` standard normals.
    pub fn explore_action_diag(&mut self, obs: &[f32], eps: &[f32], out: &mut [f32]) -> Result<()> {
        self.check(obs, out)?;
        if eps.len() != self.action_dim() {
            return Err(Error::BadLength {
                what: "eps",
                expected: self.action_dim(),
                got: eps.len(),
            });
        }
        if self.use_sde() {
            return Err(invalid("eps", "the policy explores with gSDE"));
        }
        self.forward(obs);
        if let Std::Head(head) = &self.std {
            head.apply(&self.z, false, &mut self.extra);
        }
        let (lo, hi) = LOG_STD_BOUNDS;
        for (((o, m), s), e) in out
            .iter_mut()
            .zip(self.mean.iter())
            .zip(self.extra.iter())
            .zip(eps)
        {
            *o = (m + s.clamp(lo, hi).exp() * e).tanh();
        }
        Ok(())
    }
}

/// Two standard normals from two uniform draws (Box-Muller; f64 inside).
pub(crate) fn normal_pair(rng: &mut impl RngCore) -> (f32, f32) {
    let mut uniform = || ((rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
    let r = (-2.0 * uniform().ln()).sqrt();
    let theta = std::f64::consts::TAU * uniform();
    ((r * theta.cos()) as f32, (r * theta.sin()) as f32)
}

impl ExplorationMatrix {
    /// `E = exp(log_std) * eps` for given standard normals `eps`, row-major `[L, A]`
    /// (the layout of the learner's noise tensor).
    pub fn from_normals(policy: &Policy, eps: &[f32]) -> Result<Self> {
        let Std::Sde(log_std) = &policy.std else {
            return Err(invalid(
                "exploration_matrix",
                "the policy does not use gSDE",
            ));
        };
        let (l, a) = log_std.shape();
        if eps.len() != l * a {
            return Err(Error::BadLength {
                what: "eps",
                expected: l * a,
                got: eps.len(),
            });
        }
        let e = DMatrix::from_fn(l, a, |i, j| log_std[(i, j)].exp() * eps[i * a + j]);
        Ok(ExplorationMatrix { e })
    }

    /// A fresh matrix for a new episode, `eps` drawn from `rng` (row-major order).
    pub fn sample(policy: &Policy, rng: &mut impl RngCore) -> Result<Self> {
        let Std::Sde(log_std) = &policy.std else {
            return Err(invalid(
                "exploration_matrix",
                "the policy does not use gSDE",
            ));
        };
        let mut m = ExplorationMatrix {
            e: DMatrix::zeros(log_std.nrows(), log_std.ncols()),
        };
        m.resample(policy, rng)?;
        Ok(m)
    }

    /// Redraws this matrix in place (no allocation) for the next episode.
    pub fn resample(&mut self, policy: &Policy, rng: &mut impl RngCore) -> Result<()> {
        let Std::Sde(log_std) = &policy.std else {
            return Err(invalid(
                "exploration_matrix",
                "the policy does not use gSDE",
            ));
        };
        if self.e.shape() != log_std.shape() {
            self.e = DMatrix::zeros(log_std.nrows(), log_std.ncols());
        }
        let (l, a) = log_std.shape();
        let mut pending = None;
        for i in 0..l {
            for j in 0..a {
                let n = match pending.take() {
                    Some(n) => n,
                    None => {
                        let (x, y) = normal_pair(rng);
                        pending = Some(y);
                        x
                    }
                };
                self.e[(i, j)] = log_std[(i, j)].exp() * n;
            }
        }
        Ok(())
    }

    /// `(L, A)`.
    pub fn shape(&self) -> (usize, usize) {
        self.e.shape()
    }

    /// Entry `E[l, a]`.
    pub fn get(&self, l: usize, a: usize) -> f32 {
        self.e[(l, a)]
    }
}

/// A policy export in the learner's format with random weights (uniform in
/// ±1/sqrt(fan_in), as `nn.Linear` initialises them; gSDE `log_std` filled with
/// `log_std_init`), for benchmarks and tests that need the paper's network sizes
/// without a learner.
pub fn synthetic_export(
    input_dim: usize,
    action_dim: usize,
    net_arch: &[usize],
    log_std_init: f32,
    version: u64,
    seed: u64,
) -> Result<Vec<u8>> {
    use rand::{Rng, SeedableRng};
    let header = PolicyHeader {
        version,
        input_dim,
        action_dim,
        net_arch: net_arch.to_vec(),
        use_sde: true,
        clip_mean: CLIP_MEAN,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    let mut dense = |name: &str, input: usize, output: usize| {
        let bound = 1.0 / (input as f32).sqrt();
        let mut values =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
        let (w, b) = (values(output * input), values(output));
        tensors.push((format!("{name}.weight"), vec![output, input], f32_bytes(&w)));
        tensors.push((format!("{name}.bias"), vec![output], f32_bytes(&b)));
    };
    let sizes = header.latent_sizes();
    for (i, w) in sizes.windows(2).enumerate() {
        dense(&format!("{LATENT}.{i}"), w[0], w[1]);
    }
    let last = header.latent_dim();
    dense(MU, last, action_dim);
    let log_std = vec![log_std_init; last * action_dim];
    tensors.push((LOG_STD.into(), vec![last, action_dim], f32_bytes(&log_std)));
    write_f32(&tensors, header.metadata()).map_err(weights)
}

/// A policy export for the maze with its plan given whole (`plan.encoding =
/// "none"`, `plan_len` states) that heads straight for the plan's last state:
/// `tanh(gain * (goal - position))` per axis, through one hidden layer of
/// four ReLUs (`relu(±gain * (goal - position))` per axis). It reaches goals
/// that no obstacle hides and stalls behind the others, so its test episodes
/// both succeed and fail: for tests of the evaluation, which need a policy
/// whose success is neither 0 nor 1 without a learner.
pub fn maze_goal_seeker(plan_len: usize, gain: f32, version: u64) -> Result<Vec<u8>> {
    let input_dim = 2 + 2 * plan_len;
    let header = PolicyHeader {
        version,
        input_dim,
        action_dim: 2,
        net_arch: vec![4],
        use_sde: true,
        clip_mean: CLIP_MEAN,
    };
    // the goal's x, y: the last plan state, after the position
    let goal = 2 + 2 * (plan_len - 1);
    let mut w = vec![0.0f32; 4 * input_dim];
    for axis in 0..2 {
        for (row, sign) in [(2 * axis, 1.0f32), (2 * axis + 1, -1.0)] {
            w[row * input_dim + goal + axis] = sign * gain;
            w[row * input_dim + axis] = -sign * gain;
        }
    }
    let mu = [1.0f32, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0];
    let tensors = vec![
        (
            format!("{LATENT}.0.weight"),
            vec![4, input_dim],
            f32_bytes(&w),
        ),
        (format!("{LATENT}.0.bias"), vec![4], f32_bytes(&[0.0; 4])),
        (format!("{MU}.weight"), vec![2, 4], f32_bytes(&mu)),
        (format!("{MU}.bias"), vec![2], f32_bytes(&[0.0; 2])),
        (LOG_STD.into(), vec![4, 2], f32_bytes(&[-3.0; 8])),
    ];
    write_f32(&tensors, header.metadata()).map_err(weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::formats::policy::POLICY_FORMAT;
    use rand::SeedableRng;
    use safetensors::Dtype;

    #[test]
    fn the_maze_goal_seeker_heads_for_the_plans_last_state() {
        let mut p = Policy::from_safetensors(&maze_goal_seeker(3, 5.0, 7).unwrap()).unwrap();
        assert_eq!((p.input_dim(), p.action_dim(), p.version()), (8, 2, 7));
        // at (0.2, 0.8), plan (junk, junk, goal (0.6, 0.7))
        let input = [0.2, 0.8, 9.0, 9.0, -9.0, 9.0, 0.6, 0.7];
        let mut out = [0.0; 2];
        p.deterministic_action(&input, &mut out).unwrap();
        assert!((out[0] - (5.0f32 * 0.4).tanh()).abs() < 1e-6, "{out:?}");
        assert!((out[1] - (5.0f32 * -0.1).tanh()).abs() < 1e-6, "{out:?}");
    }

    #[test]
    fn synthetic_exports_load() {
        let bytes = synthetic_export(14, 3, &[64, 32], -3.0, 5, 1).unwrap();
        let mut p = Policy::from_safetensors(&bytes).unwrap();
        assert_eq!((p.version(), p.input_dim(), p.latent_dim()), (5, 14, 32));
        let mut out = [0.0f32; 3];
        p.deterministic_action(&[0.1; 14], &mut out).unwrap();
        assert!(out.iter().all(|a| a.abs() <= 1.0));
    }
    use std::collections::HashMap;

    /// A tiny gSDE policy export written by hand: 2 inputs, one hidden layer of 3, 2 actions.
    fn tiny(metadata_edit: impl FnOnce(&mut HashMap<String, String>)) -> Vec<u8> {
        let f = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let tensors = [
            (
                "latent.0.weight",
                vec![3, 2],
                f(&[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
            ),
            ("latent.0.bias", vec![3], f(&[0.0, 0.0, -1.0])),
            ("mu.weight", vec![2, 3], f(&[0.5, 0.0, 0.0, 0.0, 0.5, 1.0])),
            ("mu.bias", vec![2], f(&[0.1, -0.1])),
            (
                "log_std",
                vec![3, 2],
                f(&[-1.0, -2.0, -0.5, -1.5, -3.0, -0.7]),
            ),
        ];
        let views: Vec<_> = tensors
            .iter()
            .map(|(n, s, b)| {
                (
                    *n,
                    safetensors::tensor::TensorView::new(Dtype::F32, s.clone(), b).unwrap(),
                )
            })
            .collect();
        let mut metadata: HashMap<String, String> = [
            ("format", POLICY_FORMAT),
            ("version", "7"),
            ("input_dim", "2"),
            ("action_dim", "2"),
            ("net_arch", "3"),
            ("use_sde", "true"),
            ("clip_mean", "2"),
            ("activation", "relu"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        metadata_edit(&mut metadata);
        safetensors::serialize(views, Some(metadata)).unwrap()
    }

    #[test]
    fn hand_computed_actions() {
        let mut p = Policy::from_safetensors(&tiny(|_| {})).unwrap();
        assert_eq!(p.version(), 7);
        let obs = [2.0f32, -1.0];
        // h = relu([2, -1, 0]) = [2, 0, 0]; mu = [0.5 * 2 + 0.1, -0.1] = [1.1, -0.1].
        let mut out = [0.0f32; 2];
        p.deterministic_action(&obs, &mut out).unwrap();
        assert!((out[0] - 1.1f32.tanh()).abs() < 1e-7 && (out[1] + 0.1f32.tanh()).abs() < 1e-7);
        let eps = [0.3f32, -1.1, 0.8, 0.2, -0.4, 1.7];
        let m = ExplorationMatrix::from_normals(&p, &eps).unwrap();
        p.explore_action(&obs, &m, &mut out).unwrap();
        // noise = z E = 2 * E[0, :] = 2 * [exp(-1) * 0.3, exp(-2) * -1.1].
        let want = [
            (1.1 + 2.0 * (-1.0f32).exp() * 0.3).tanh(),
            (-0.1 + 2.0 * (-2.0f32).exp() * -1.1).tanh(),
        ];
        assert!((out[0] - want[0]).abs() < 1e-6 && (out[1] - want[1]).abs() < 1e-6);
    }

    #[test]
    fn sampled_matrices_are_seeded_and_scaled() {
        let p = Policy::from_safetensors(&tiny(|_| {})).unwrap();
        let mut r1 = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut r2 = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let a = ExplorationMatrix::sample(&p, &mut r1).unwrap();
        let b = ExplorationMatrix::sample(&p, &mut r2).unwrap();
        assert_eq!(a, b);
        let mut c = a.clone();
        c.resample(&p, &mut r1).unwrap();
        assert_ne!(a, c);
        assert_eq!(a.shape(), (3, 2));
    }

    #[test]
    fn bad_metadata_is_rejected_by_key() {
        let err = |edit: fn(&mut HashMap<String, String>)| {
            Policy::from_safetensors(&tiny(edit))
                .unwrap_err()
                .to_string()
        };
        assert!(
            err(|m| {
                m.insert("format".into(), "x".into());
            })
            .contains("metadata.format")
        );
        assert!(
            err(|m| {
                m.remove("version");
            })
            .contains("metadata.version")
        );
        assert!(
            err(|m| {
                m.insert("net_arch".into(), "4".into());
            })
            .contains("latent.0.weight")
        );
        assert!(
            err(|m| {
                m.insert("activation".into(), "tanh".into());
            })
            .contains("activation")
        );
    }

    #[test]
    fn wrong_lengths_are_errors() {
        let mut p = Policy::from_safetensors(&tiny(|_| {})).unwrap();
        let mut out = [0.0f32; 2];
        assert!(p.deterministic_action(&[1.0], &mut out).is_err());
        assert!(p.deterministic_action(&[1.0, 2.0], &mut out[..1]).is_err());
    }
}
