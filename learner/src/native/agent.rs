//! One agent of the native backend: its networks, optimiser moments, entropy coefficient and noise stream, and the SAC gradient step in the tch backend's order (see [`crate::sac`]).

use super::dense::{Acts, Wanted, mlp_backward, mlp_forward};
use super::layout::{ActorLayout, CriticLayout, StdLayout};
use super::policy::{self, OutputGrads, PassNoise, PolicyPass, SdeMats};
use crate::adam::{StepConsts, fused_update};
use crate::batch::HostBatch;
use crate::rng::NoiseRng;
use crate::sac::Losses;

/// A network's parameters, gradient and Adam moments, each one flat buffer of one layout.
#[derive(Debug, Clone)]
pub(crate) struct Net {
    pub p: Vec<f32>,
    pub g: Vec<f32>,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Net {
    /// A network with these parameters and zero optimiser state.
    pub fn new(p: Vec<f32>) -> Self {
        let n = p.len();
        Net {
            p,
            g: vec![0.0; n],
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    fn adam(&mut self, c: StepConsts) {
        fused_update(&mut self.p, &self.g, &mut self.m, &mut self.v, c);
    }
}

/// What every agent of a learner shares: the layouts and the SAC settings.
#[derive(Debug)]
pub(crate) struct Shape {
    pub actor: ActorLayout,
    pub critics: [CriticLayout; 2],
    pub input: usize,
    pub action: usize,
    pub gamma: f32,
    pub tau: f32,
    pub target_entropy: f32,
    /// The entropy coefficient is tuned (else fixed at its initial value).
    pub tune_alpha: bool,
}

impl Shape {
    fn sde(&self) -> bool {
        matches!(self.actor.std, StdLayout::Sde(_))
    }
}

/// The optimisers' scalars of one step (actor, critics, entropy coefficient).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepAdam {
    pub actor: StepConsts,
    pub critic: StepConsts,
    pub alpha: StepConsts,
}

/// One critic's buffers for a step.
#[derive(Debug, Default)]
struct CriticWork {
    acts: Acts,
    q_next: Vec<f32>,
    q: Vec<f32>,
    q_pi: Vec<f32>,
    g_q: Vec<f32>,
    g_action: Vec<f32>,
}

/// Every buffer of one agent's step, sized for `rows` rows.
#[derive(Debug, Default)]
pub(crate) struct Workspace {
    rows: usize,
    sde: SdeMats,
    eps_pi: Vec<f32>,
    eps_next: Vec<f32>,
    pi: PolicyPass,
    next: PolicyPass,
    xa_next: Vec<f32>,
    xa: Vec<f32>,
    xa_pi: Vec<f32>,
    y: Vec<f32>,
    g_action: Vec<f32>,
    critic: [CriticWork; 2],
}

impl Workspace {
    /// Resizes every buffer for `rows` rows (a no-op when it already fits).
    pub fn fit(&mut self, shape: &Shape, rows: usize) {
        if self.rows == rows && !self.y.is_empty() {
            return;
        }
        let (i, a) = (shape.input, shape.action);
        let zeros = |n: usize| vec![0.0f32; n];
        *self = Workspace {
            rows,
            sde: SdeMats::default(),
            eps_pi: Vec::new(),
            eps_next: Vec::new(),
            pi: PolicyPass::new(&shape.actor, rows),
            next: PolicyPass::new(&shape.actor, rows),
            xa_next: zeros(rows * (i + a)),
            xa: zeros(rows * (i + a)),
            xa_pi: zeros(rows * (i + a)),
            y: zeros(rows),
            g_action: zeros(rows * a),
            critic: std::array::from_fn(|k| CriticWork {
                acts: Acts::new(&shape.critics[k].layers, rows),
                q_next: zeros(rows),
                q: zeros(rows),
                q_pi: zeros(rows),
                g_q: zeros(rows),
                g_action: zeros(rows * a),
            }),
        };
    }
}

/// Runs `a` and `b`, on two threads of the current pool when `par`.
fn join<RA: Send, RB: Send>(
    par: bool,
    a: impl FnOnce() -> RA + Send,
    b: impl FnOnce() -> RB + Send,
) -> (RA, RB) {
    if par { rayon::join(a, b) } else { (a(), b()) }
}

/// `[obs | action]` rows for the critics.
fn concat(obs: &[f32], action: &[f32], i: usize, a: usize, out: &mut [f32]) {
    for ((row, o), act) in out
        .chunks_exact_mut(i + a)
        .zip(obs.chunks_exact(i))
        .zip(action.chunks_exact(a))
    {
        row[..i].copy_from_slice(o);
        row[i..].copy_from_slice(act);
    }
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
}

/// One agent's learner state.
#[derive(Debug)]
pub(crate) struct Agent {
    pub actor: Net,
    pub critics: [Net; 2],
    pub targets: [Vec<f32>; 2],
    pub log_alpha: f32,
    pub alpha_m: f32,
    pub alpha_v: f32,
    pub rng: NoiseRng,
    /// The latest step's gradient of `log alpha` (0 when fixed).
    pub alpha_grad: f32,
    pub ws: Workspace,
}

impl Agent {
    /// An agent from its networks, targets, `[log alpha, its Adam m, v]` and noise stream.
    pub fn from_parts(
        actor: Net,
        critics: [Net; 2],
        targets: [Vec<f32>; 2],
        alpha: [f32; 3],
        rng: NoiseRng,
    ) -> Self {
        let [log_alpha, alpha_m, alpha_v] = alpha;
        Agent {
            actor,
            critics,
            targets,
            log_alpha,
            alpha_m,
            alpha_v,
            rng,
            alpha_grad: 0.0,
            ws: Workspace::default(),
        }
    }

    /// The step's noise, drawn as the tch backend draws it: one exploration
    /// matrix (gSDE), or per-row draws for the policy's and the target's pass.
    fn draw_noise(&mut self, shape: &Shape) {
        let rows = self.ws.rows;
        match shape.actor.std {
            StdLayout::Sde(at) => {
                let n = shape.actor.latent() * shape.action;
                self.ws.sde.eps = self.rng.normals(n);
                self.ws.sde.refresh(&self.actor.p[at..at + n]);
            }
            StdLayout::Head(_) => {
                self.ws.eps_pi = self.rng.normals(rows * shape.action);
                self.ws.eps_next = self.rng.normals(rows * shape.action);
            }
        }
    }

    /// One gradient step on `batch` (see [`crate::sac`] for the order); `par`
    /// runs independent passes on two threads of the current pool.
    pub fn step(&mut self, shape: &Shape, batch: &HostBatch, adam: StepAdam, par: bool) -> Losses {
        self.ws.fit(shape, batch.rows);
        self.draw_noise(shape);
        self.policy_and_targets(shape, batch, par);
        let ent_coef = self.log_alpha.exp();
        let ent_coef_loss = self.entropy_step(shape, adam.alpha);
        self.critic_target(shape, batch, ent_coef);
        let critic = self.critic_step(shape, batch, adam.critic, par);
        let actor = self.actor_step(shape, batch, adam.actor, ent_coef, par);
        let ws = &self.ws;
        Losses {
            critic,
            actor,
            ent_coef: ent_coef as f64,
            ent_coef_loss,
            entropy: -mean(&ws.pi.log_prob),
            q_mean: mean(&ws.critic[0].q),
        }
    }

    /// The policy on `s` (kept for the actor's backward pass) and on `s'`, and the target critics on `(s', a')`.
    fn policy_and_targets(&mut self, shape: &Shape, batch: &HostBatch, par: bool) {
        let rows = self.ws.rows;
        let (i, a) = (shape.input, shape.action);
        let sde = shape.sde();
        let Agent {
            actor, targets, ws, ..
        } = self;
        let (obs, next_obs) = (&batch.obs, &batch.next_obs);
        let Workspace {
            sde: mats,
            eps_pi,
            eps_next,
            pi,
            next,
            xa_next,
            critic,
            ..
        } = ws;
        let (noise_pi, noise_next) = if sde {
            (PassNoise::Sde(mats), PassNoise::Sde(mats))
        } else {
            (PassNoise::Diag(eps_pi), PassNoise::Diag(eps_next))
        };
        let p = &actor.p;
        join(
            par,
            || policy::forward(p, &shape.actor, obs, rows, noise_pi, pi),
            || {
                policy::forward(p, &shape.actor, next_obs, rows, noise_next, next);
                concat(next_obs, &next.action, i, a, xa_next);
                let [w0, w1] = critic;
                let [t0, t1] = targets;
                let xa = &*xa_next;
                let run = |t: &[f32], layout: &CriticLayout, w: &mut CriticWork| {
                    mlp_forward(t, &layout.layers, false, xa, rows, &mut w.acts);
                    w.q_next.copy_from_slice(w.acts.out());
                };
                join(
                    par,
                    || run(t0, &shape.critics[0], w0),
                    || run(t1, &shape.critics[1], w1),
                );
            },
        );
    }

    /// Steps `log alpha` on `-mean(log alpha (log pi + H_target))`; returns that loss (0 when fixed).
    fn entropy_step(&mut self, shape: &Shape, c: StepConsts) -> f64 {
        if !shape.tune_alpha {
            return 0.0;
        }
        let lp = &self.ws.pi.log_prob;
        let n = lp.len() as f32;
        let (mut loss, mut grad) = (0.0f32, 0.0f32);
        for &l in lp {
            let target = l + shape.target_entropy;
            loss += self.log_alpha * target;
            grad += -(1.0 / n) * target;
        }
        let loss = -(loss / n);
        self.alpha_grad = grad;
        let (mut p, mut m, mut v) = ([self.log_alpha], [self.alpha_m], [self.alpha_v]);
        fused_update(&mut p, &[grad], &mut m, &mut v, c);
        (self.log_alpha, self.alpha_m, self.alpha_v) = (p[0], m[0], v[0]);
        loss as f64
    }

    /// `y = r + (1 - d) gamma (min Q_targ(s', a') - alpha log pi(a'|s'))`.
    fn critic_target(&mut self, shape: &Shape, batch: &HostBatch, ent_coef: f32) {
        let ws = &mut self.ws;
        let [w0, w1] = &ws.critic;
        for r in 0..ws.rows {
            let q = w0.q_next[r].min(w1.q_next[r]);
            let soft = q - ent_coef * ws.next.log_prob[r];
            ws.y[r] = batch.reward[r] + (-batch.done[r] + 1.0) * soft * shape.gamma;
        }
    }

    /// The critics' step on `0.5 (MSE(Q_1, y) + MSE(Q_2, y))`, each followed by
    /// its target's polyak move; returns the loss.
    fn critic_step(&mut self, shape: &Shape, batch: &HostBatch, c: StepConsts, par: bool) -> f64 {
        let rows = self.ws.rows;
        let (i, a) = (shape.input, shape.action);
        let Agent {
            critics,
            targets,
            ws,
            ..
        } = self;
        concat(&batch.obs, &batch.action, i, a, &mut ws.xa);
        let (xa, y) = (&ws.xa, &ws.y);
        let [w0, w1] = &mut ws.critic;
        let [c0, c1] = critics;
        let [t0, t1] = targets;
        let tau = shape.tau;
        let run =
            |net: &mut Net, target: &mut [f32], layout: &CriticLayout, w: &mut CriticWork| -> f64 {
                mlp_forward(&net.p, &layout.layers, false, xa, rows, &mut w.acts);
                w.q.copy_from_slice(w.acts.out());
                let scale = (2.0 / rows as f32) * 0.5;
                let mut sq = 0.0f64;
                for ((g, &q), &t) in w.g_q.iter_mut().zip(&w.q).zip(y) {
                    *g = (q - t) * scale;
                    sq += ((q - t) as f64).powi(2);
                }
                let wanted = Wanted {
                    weights: Some(&mut net.g),
                    input: None,
                };
                mlp_backward(
                    &net.p,
                    &layout.layers,
                    xa,
                    rows,
                    &mut w.acts,
                    &w.g_q,
                    wanted,
                );
                net.adam(c);
                for (t, &p) in target.iter_mut().zip(&net.p) {
                    *t += tau * (p - *t);
                }
                sq / rows as f64
            };
        let (l0, l1) = join(
            par,
            || run(c0, t0, &shape.critics[0], w0),
            || run(c1, t1, &shape.critics[1], w1),
        );
        0.5 * (l0 + l1)
    }

    /// The actor's step on `mean(alpha log pi(a_pi|s) - min Q(s, a_pi))` against
    /// the updated critics; returns the loss.
    fn actor_step(
        &mut self,
        shape: &Shape,
        batch: &HostBatch,
        c: StepConsts,
        ent_coef: f32,
        par: bool,
    ) -> f64 {
        let rows = self.ws.rows;
        let (i, a) = (shape.input, shape.action);
        let sde = shape.sde();
        let Agent {
            actor, critics, ws, ..
        } = self;
        concat(&batch.obs, &ws.pi.action, i, a, &mut ws.xa_pi);
        let xa = &ws.xa_pi;
        let [w0, w1] = &mut ws.critic;
        let [c0, c1] = &*critics;
        let fwd = |net: &Net, layout: &CriticLayout, w: &mut CriticWork| {
            mlp_forward(&net.p, &layout.layers, false, xa, rows, &mut w.acts);
            w.q_pi.copy_from_slice(w.acts.out());
        };
        join(
            par,
            || fwd(c0, &shape.critics[0], w0),
            || fwd(c1, &shape.critics[1], w1),
        );
        let loss = min_q_grads(w0, w1, &ws.pi.log_prob, ent_coef, rows);
        let bwd = |net: &Net, layout: &CriticLayout, w: &mut CriticWork| {
            let wanted = Wanted {
                weights: None,
                input: Some((i..i + a, &mut w.g_action)),
            };
            mlp_backward(
                &net.p,
                &layout.layers,
                xa,
                rows,
                &mut w.acts,
                &w.g_q,
                wanted,
            );
        };
        join(
            par,
            || bwd(c0, &shape.critics[0], w0),
            || bwd(c1, &shape.critics[1], w1),
        );
        for ((g, &g0), &g1) in ws.g_action.iter_mut().zip(&w0.g_action).zip(&w1.g_action) {
            *g = g0 + g1;
        }
        let noise = if sde {
            PassNoise::Sde(&ws.sde)
        } else {
            PassNoise::Diag(&ws.eps_pi)
        };
        let out = OutputGrads {
            log_prob: ent_coef / rows as f32,
            action: &ws.g_action,
        };
        policy::backward(
            &actor.p,
            &shape.actor,
            &batch.obs,
            rows,
            noise,
            &mut ws.pi,
            out,
            &mut actor.g,
        );
        actor.adam(c);
        loss
    }
}

/// The actor loss `mean(alpha log pi - min(Q_1, Q_2))` and its gradient with
/// respect to each critic's output (libtorch's `minimum`: ties split it in half).
fn min_q_grads(
    w0: &mut CriticWork,
    w1: &mut CriticWork,
    log_prob: &[f32],
    ent_coef: f32,
    rows: usize,
) -> f64 {
    let g = -1.0 / rows as f32;
    let mut loss = 0.0f64;
    for (r, &lp) in log_prob.iter().enumerate().take(rows) {
        let (q0, q1) = (w0.q_pi[r], w1.q_pi[r]);
        let (g0, g1) = if q0 < q1 {
            (g, 0.0)
        } else if q0 > q1 {
            (0.0, g)
        } else {
            (g / 2.0, g / 2.0)
        };
        w0.g_q[r] = g0;
        w1.g_q[r] = g1;
        loss += (ent_coef * lp - q0.min(q1)) as f64;
    }
    loss / rows as f64
}
