//! One contiguous buffer per network: its parameters re-homed as views into it, so that Adam and Polyak averaging are a handful of operations over flat memory instead of a few per tensor.

use tch::{Kind, Tensor};

/// Moves every tensor of `params` into one new 1-D buffer (in their order)
/// and points each at its own slice of it; returns the buffer.
///
/// The tensors stay the same autograd leaves (their handles, `requires_grad`
/// and names are unchanged); only their storage moves. Writing the buffer in
/// place writes the parameters.
pub(crate) fn rehome(params: &[&Tensor]) -> Tensor {
    let _guard = tch::no_grad_guard();
    let parts: Vec<Tensor> = params.iter().map(|p| p.detach()).collect();
    let flat = Tensor::flatten_dense_tensors(&parts);
    for (p, view) in params.iter().zip(views(&flat, params)) {
        p.shallow_clone().set_data(&view);
    }
    flat
}

/// Views of `flat` shaped as `like`, in order (an optimiser's moments beside its parameters).
pub(crate) fn views(flat: &Tensor, like: &[&Tensor]) -> Vec<Tensor> {
    let mut offset = 0;
    like.iter()
        .map(|p| {
            let n = p.numel() as i64;
            let v = flat.narrow(0, offset, n).view(p.size().as_slice());
            offset += n;
            v
        })
        .collect()
}

/// Zeros of `flat`'s length, kind and device, holding no autograd state.
pub(crate) fn zeros_like(flat: &Tensor) -> Tensor {
    Tensor::zeros([flat.numel() as i64], (Kind::Float, flat.device()))
}

/// The gradients `grads` (one per parameter, any layout) as one 1-D buffer in the same order.
pub(crate) fn concat(grads: &[Tensor]) -> Tensor {
    Tensor::flatten_dense_tensors(grads)
}

/// Whether `params` are, in order, exactly the slices of `flat` that [`rehome`] made.
pub(crate) fn is_rehomed(flat: &Tensor, params: &[&Tensor]) -> bool {
    let base = flat.data_ptr() as usize;
    let elem = flat.kind().elt_size_in_bytes();
    let mut offset = 0usize;
    for p in params {
        if p.data_ptr() as usize != base + offset * elem || !p.is_contiguous() {
            return false;
        }
        offset += p.numel();
    }
    offset == flat.numel()
}
