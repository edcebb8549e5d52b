//! Where each parameter of the native networks lives in its network's flat buffer, under the tch backend's names, so exports and checkpoints are one format.

use l2e_core::formats::policy::{LATENT, LOG_STD, MU};

/// A dense layer `y = x W^T + b` inside a flat buffer: `W` `[output, input]` at `w`, `b` `[output]` at `b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layer {
    pub input: usize,
    pub output: usize,
    pub w: usize,
    pub b: usize,
}

/// One named tensor of a flat buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Entry {
    pub name: String,
    pub shape: Vec<usize>,
    pub offset: usize,
}

impl Entry {
    /// Values of the tensor.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
}

/// Allocates the tensors of one flat buffer in order.
#[derive(Debug, Default)]
struct Alloc {
    entries: Vec<Entry>,
    len: usize,
}

impl Alloc {
    fn tensor(&mut self, name: String, shape: Vec<usize>) -> usize {
        let offset = self.len;
        self.len += shape.iter().product::<usize>();
        self.entries.push(Entry {
            name,
            shape,
            offset,
        });
        offset
    }

    fn layer(&mut self, prefix: &str, input: usize, output: usize) -> Layer {
        let w = self.tensor(format!("{prefix}.weight"), vec![output, input]);
        let b = self.tensor(format!("{prefix}.bias"), vec![output]);
        Layer {
            input,
            output,
            w,
            b,
        }
    }

    fn mlp(&mut self, prefix: &str, sizes: &[usize]) -> Vec<Layer> {
        sizes
            .windows(2)
            .enumerate()
            .map(|(i, w)| self.layer(&format!("{prefix}.{i}"), w[0], w[1]))
            .collect()
    }
}

/// How the actor's standard deviation is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StdLayout {
    /// gSDE: `log_std` `[latent, action]` at this offset.
    Sde(usize),
    /// Diagonal: a linear head on the latent features.
    Head(Layer),
}

/// The actor's flat buffer: hidden layers, mean head, standard deviation.
#[derive(Debug, Clone)]
pub(crate) struct ActorLayout {
    pub hidden: Vec<Layer>,
    pub mu: Layer,
    pub std: StdLayout,
    pub entries: Vec<Entry>,
    pub len: usize,
}

impl ActorLayout {
    /// The layout of an actor from `input` through `net_arch` to `action` outputs.
    pub fn new(input: usize, net_arch: &[usize], action: usize, use_sde: bool) -> Self {
        let mut a = Alloc::default();
        let mut sizes = vec![input];
        sizes.extend_from_slice(net_arch);
        let hidden = a.mlp(LATENT, &sizes);
        let latent = *sizes.last().expect("at least the input");
        let mu = a.layer(MU, latent, action);
        let std = if use_sde {
            StdLayout::Sde(a.tensor(LOG_STD.to_string(), vec![latent, action]))
        } else {
            StdLayout::Head(a.layer(LOG_STD, latent, action))
        };
        ActorLayout {
            hidden,
            mu,
            std,
            entries: a.entries,
            len: a.len,
        }
    }

    /// Width of the last hidden layer (the gSDE features).
    pub fn latent(&self) -> usize {
        self.mu.input
    }
}

/// One Q network's flat buffer: ReLU layers from `[obs, action]` to one output.
#[derive(Debug, Clone)]
pub(crate) struct CriticLayout {
    pub layers: Vec<Layer>,
    pub entries: Vec<Entry>,
    pub len: usize,
}

impl CriticLayout {
    /// Q network `k` (names `q{k}.{i}.weight`, as the tch twin critic).
    pub fn new(k: usize, input: usize, net_arch: &[usize], action: usize) -> Self {
        let mut a = Alloc::default();
        let mut sizes = vec![input + action];
        sizes.extend_from_slice(net_arch);
        sizes.push(1);
        let layers = a.mlp(&format!("q{k}"), &sizes);
        CriticLayout {
            layers,
            entries: a.entries,
            len: a.len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tensors tile their buffer in order, named as the policy format names them.
    #[test]
    fn tensors_tile_the_buffer() {
        let a = ActorLayout::new(14, &[64, 32], 3, true);
        let names: Vec<&str> = a.entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "latent.0.weight",
                "latent.0.bias",
                "latent.1.weight",
                "latent.1.bias",
                "mu.weight",
                "mu.bias",
                "log_std"
            ]
        );
        let mut at = 0;
        for e in &a.entries {
            assert_eq!(e.offset, at);
            at += e.len();
        }
        assert_eq!(at, a.len);
        assert_eq!(a.len, 14 * 64 + 64 + 64 * 32 + 32 + 32 * 3 + 3 + 32 * 3);
        let c = CriticLayout::new(1, 14, &[64], 3);
        assert_eq!(c.entries[0].name, "q1.0.weight");
        assert_eq!(c.entries[0].shape, vec![64, 17]);
        assert_eq!(c.layers[1].output, 1);
    }
}
