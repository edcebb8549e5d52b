//! Adam (PyTorch's update rule) over an ordered list of parameter tensors, with its
//! moments and step count exposed so a checkpoint can save and restore them exactly.
//! tch's `nn::Optimizer` keeps its state inside libtorch where it cannot be saved.
//!
//! On the CPU the update is one fused pass over each parameter's memory (the
//! tensor-op form below makes about seven passes and was a quarter of a step);
//! on other devices it is the tensor-op form. Over parameters that live in one
//! buffer ([`crate::flat`]) a step is one such pass (or one tensor-op form) in all.

use tch::{Device, Kind, Tensor};

use crate::flat;

/// Whether the fused CPU pass can update `p` with `g`, `m`, `v`.
fn fusable(tensors: [&Tensor; 4]) -> bool {
    let numel = tensors[0].numel();
    tensors.iter().all(|t| {
        t.device() == Device::Cpu
            && t.kind() == Kind::Float
            && t.is_contiguous()
            && t.numel() == numel
    })
}

/// Scalars of one Adam step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepConsts {
    one_minus_b1: f32,
    b2: f32,
    one_minus_b2: f32,
    inv_bc2_sqrt: f32,
    eps: f32,
    step_size: f32,
}

impl StepConsts {
    /// The scalars of step `t` (1-based) of PyTorch's Adam.
    pub(crate) fn new(lr: f64, beta1: f64, beta2: f64, eps: f64, t: u64) -> Self {
        let t = t as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2_sqrt = (1.0 - beta2.powi(t)).sqrt();
        StepConsts {
            one_minus_b1: (1.0 - beta1) as f32,
            b2: beta2 as f32,
            one_minus_b2: (1.0 - beta2) as f32,
            inv_bc2_sqrt: (1.0 / bc2_sqrt) as f32,
            eps: eps as f32,
            step_size: (lr / bc1) as f32,
        }
    }
}

/// The one fused Adam update over f32 memory: `m = lerp(m, g, 1 - b1)`,
/// `v = b2 v + (1 - b2) g^2`, `p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
pub(crate) fn fused_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: StepConsts) {
    assert!(p.len() == g.len() && p.len() == m.len() && p.len() == v.len());
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let mm = *m + c.one_minus_b1 * (g - *m);
        let vv = c.b2 * *v + c.one_minus_b2 * (g * g);
        *m = mm;
        *v = vv;
        *p -= c.step_size * mm / (vv.sqrt() * c.inv_bc2_sqrt + c.eps);
    }
}

/// The fused update over tensors' memory.
///
/// # Safety
/// `p`, `g`, `m`, `v` are distinct contiguous CPU f32 tensors of equal length that
/// no other thread touches during the call, and no autograd graph still to be
/// differentiated saved `p` (the update bypasses the version counter).
unsafe fn fused_step(p: &Tensor, g: &Tensor, m: &Tensor, v: &Tensor, c: StepConsts) {
    let n = p.numel();
    // SAFETY: per the contract, four distinct live buffers of n f32 values each.
    let (p, g, m, v) = unsafe {
        (
            std::slice::from_raw_parts_mut(p.data_ptr() as *mut f32, n),
            std::slice::from_raw_parts(g.data_ptr() as *const f32, n),
            std::slice::from_raw_parts_mut(m.data_ptr() as *mut f32, n),
            std::slice::from_raw_parts_mut(v.data_ptr() as *mut f32, n),
        )
    };
    fused_update(p, g, m, v, c);
}

/// Adam hyper-parameters and state for one parameter group.
#[derive(Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay (0.9).
    pub beta1: f64,
    /// Second-moment decay (0.999).
    pub beta2: f64,
    /// Denominator epsilon (1e-8).
    pub eps: f64,
    /// Steps taken.
    pub step: u64,
    /// First moments, one per parameter (views into one buffer when flat).
    pub m: Vec<Tensor>,
    /// Second moments, one per parameter (views into one buffer when flat).
    pub v: Vec<Tensor>,
    /// Whether CPU float tensors take the fused pass (true; false forces tensor ops).
    pub fused: bool,
    /// The parameters' and moments' buffers when the parameters live in one
    /// ([`Adam::over_flat`]): a step is then one pass over each.
    flat: Option<Flat>,
}

/// An optimiser's three flat buffers: parameters, first and second moments.
#[derive(Debug)]
struct Flat {
    p: Tensor,
    m: Tensor,
    v: Tensor,
}

impl Adam {
    /// Zero state for parameters of these tensors' shapes (PyTorch defaults for betas and eps).
    pub fn new(params: &[&Tensor], lr: f64) -> Self {
        let zeros = || {
            params
                .iter()
                .map(|p| Tensor::zeros_like(p).set_requires_grad(false))
                .collect()
        };
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            step: 0,
            m: zeros(),
            v: zeros(),
            fused: true,
            flat: None,
        }
    }

    /// Zero state for `params` that [`crate::flat::rehome`] moved into
    /// `flat_params`: the moments are two buffers of the same layout (the
    /// per-parameter `m` and `v` are views into them), and each step updates
    /// the three buffers at once. The same arithmetic as [`Adam::new`],
    /// element for element.
    pub(crate) fn over_flat(flat_params: &Tensor, params: &[&Tensor], lr: f64) -> Self {
        assert!(
            flat::is_rehomed(flat_params, params),
            "the parameters live in the buffer, in order"
        );
        let m = flat::zeros_like(flat_params);
        let v = flat::zeros_like(flat_params);
        Adam {
            m: flat::views(&m, params),
            v: flat::views(&v, params),
            flat: Some(Flat {
                p: flat_params.shallow_clone(),
                m,
                v,
            }),
            ..Adam::new(&[], lr)
        }
    }

    /// One update of `params` (in place) with `grads` (same order).
    ///
    /// PyTorch's single-tensor Adam: `m = lerp(m, g, 1 - b1)`, `v = b2 v + (1 - b2)
    /// g^2`, `p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
    pub fn step(&mut self, params: &[&Tensor], grads: &[Tensor]) {
        assert_eq!(params.len(), grads.len(), "one gradient per parameter");
        assert_eq!(params.len(), self.m.len(), "parameters of the optimiser");
        let _guard = tch::no_grad_guard();
        self.step += 1;
        let consts = StepConsts::new(self.lr, self.beta1, self.beta2, self.eps, self.step);
        if let Some(f) = &self.flat {
            debug_assert!(flat::is_rehomed(&f.p, params));
            let g = flat::concat(grads);
            self.update(&f.p, &g, &f.m, &f.v, consts);
            return;
        }
        for ((p, g), (m, v)) in params.iter().zip(grads).zip(self.m.iter().zip(&self.v)) {
            let g = if g.is_contiguous() {
                g.shallow_clone()
            } else {
                g.contiguous()
            };
            self.update(p, &g, m, v, consts);
        }
    }

    /// The update of one parameter tensor (or of a flat buffer of them) with its contiguous gradient.
    fn update(&self, p: &Tensor, g: &Tensor, m: &Tensor, v: &Tensor, consts: StepConsts) {
        if self.fused && fusable([p, g, m, v]) {
            // SAFETY: layout checked; m and v are this optimiser's own buffers, g a
            // fresh gradient, p a parameter whose graphs backward has consumed.
            unsafe { fused_step(p, g, m, v, consts) };
            return;
        }
        let t = self.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2_sqrt = (1.0 - self.beta2.powi(t)).sqrt();
        let neg_step = -self.lr / bc1;
        let (mut m, mut v) = (m.shallow_clone(), v.shallow_clone());
        let _ = m.lerp_(g, 1.0 - self.beta1);
        let _ = v.g_mul_scalar_(self.beta2);
        let _ = v.addcmul_(g, &(g * (1.0 - self.beta2)));
        let mut denom = v.sqrt();
        let _ = denom.g_div_scalar_(bc2_sqrt);
        let _ = denom.g_add_scalar_(self.eps);
        let _ = denom.g_div_scalar_(neg_step);
        let mut p = p.shallow_clone();
        let _ = p.addcdiv_(&m, &denom);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fused CPU pass and the tensor-op form agree to float rounding over steps.
    #[test]
    fn fused_pass_matches_tensor_ops() {
        tch::manual_seed(3);
        let p0 = Tensor::randn([37, 5], (Kind::Float, Device::Cpu));
        let (pa, pb) = (p0.copy(), p0.copy());
        let mut a = Adam::new(&[&pa], 1e-2);
        let mut b = Adam::new(&[&pb], 1e-2);
        b.fused = false;
        for _ in 0..20 {
            let g = Tensor::randn([37, 5], (Kind::Float, Device::Cpu));
            a.step(&[&pa], std::slice::from_ref(&g));
            b.step(&[&pb], &[g]);
        }
        let diff = (&pa - &pb).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "fused and tensor-op Adam differ by {diff}");
        assert!(
            (&pa - &p0).abs().max().double_value(&[]) > 1e-2,
            "parameters moved"
        );
    }

    fn refs(v: &[Tensor]) -> Vec<&Tensor> {
        v.iter().collect()
    }

    /// Parameters re-homed into one buffer step exactly as the same tensors
    /// held apart, in the fused pass and in the tensor-op form, and stay the
    /// buffer's slices.
    #[test]
    fn one_flat_buffer_steps_as_its_tensors_apart() {
        tch::manual_seed(11);
        let shapes: [&[i64]; 4] = [&[6, 5], &[6], &[2, 3, 4], &[1]];
        for fused in [true, false] {
            let apart: Vec<Tensor> = shapes
                .iter()
                .map(|s| Tensor::randn(*s, (Kind::Float, Device::Cpu)).set_requires_grad(true))
                .collect();
            let together: Vec<Tensor> = apart
                .iter()
                .map(|t| t.detach().copy().set_requires_grad(true))
                .collect();
            let buffer = crate::flat::rehome(&refs(&together));
            assert!(crate::flat::is_rehomed(&buffer, &refs(&together)));
            let mut a = Adam::new(&refs(&apart), 1e-2);
            let mut b = Adam::over_flat(&buffer, &refs(&together), 1e-2);
            a.fused = fused;
            b.fused = fused;
            for _ in 0..15 {
                // gradients of any layout, a transposed one among them
                let grads: Vec<Tensor> = shapes
                    .iter()
                    .map(|s| Tensor::randn(*s, (Kind::Float, Device::Cpu)))
                    .collect();
                let mut grads_b: Vec<Tensor> = grads.iter().map(Tensor::copy).collect();
                grads_b[0] = grads[0].transpose(0, 1).contiguous().transpose(0, 1);
                a.step(&refs(&apart), &grads);
                b.step(&refs(&together), &grads_b);
            }
            for ((x, y), (ma, mb)) in apart.iter().zip(&together).zip(a.m.iter().zip(&b.m)) {
                let diff = (x - y).abs().max().double_value(&[]);
                assert!(diff <= 1e-7, "fused {fused}: parameters differ by {diff}");
                let diff = (ma - mb).abs().max().double_value(&[]);
                assert!(diff <= 1e-7, "fused {fused}: moments differ by {diff}");
            }
            // the parameters are still the buffer's slices, and moved
            let joined = Tensor::flatten_dense_tensors(
                &together.iter().map(Tensor::detach).collect::<Vec<_>>(),
            );
            assert_eq!((&joined - &buffer).abs().max().double_value(&[]), 0.0);
            assert!(crate::flat::is_rehomed(&buffer, &refs(&together)));
        }
    }
}
