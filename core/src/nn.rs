//! Small dense ReLU networks in pure Rust (nalgebra, f32) read from safetensors: the one forward pass of the actors' policy, the learned plan encoder and the inverse dynamics model.
//!
//! Layers are stored as `nn.Linear` stores them: `{prefix}.{i}.weight`
//! `[out, in]` row-major and `{prefix}.{i}.bias` `[out]`, all F32; reading
//! goes through [`crate::formats::tensors`], so every error names the tensor
//! at fault. A forward pass allocates nothing once its buffers have grown.

use nalgebra::{DMatrix, DVector, DVectorView, DVectorViewMut};
use safetensors::SafeTensors;

use crate::error::Result;
use crate::formats::tensors::{read_f32, weights_error};

/// One fully connected layer `y = W x + b`, `W` held transposed (`[in, out]`
/// column-major, which is the row-major `[out, in]` of the file).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    wt: DMatrix<f32>,
    bias: DVector<f32>,
}

impl Dense {
    /// Reads `{prefix}.weight` `[output, input]` and `{prefix}.bias` `[output]`.
    pub fn read(st: &SafeTensors<'_>, prefix: &str, input: usize, output: usize) -> Result<Self> {
        let weight = read_f32(st, &format!("{prefix}.weight"), &[output, input])?;
        let bias = read_f32(st, &format!("{prefix}.bias"), &[output])?;
        Ok(Dense {
            wt: DMatrix::from_column_slice(input, output, &weight),
            bias: DVector::from_vec(bias),
        })
    }

    /// Input width.
    pub fn input(&self) -> usize {
        self.wt.nrows()
    }

    /// Output width.
    pub fn output(&self) -> usize {
        self.wt.ncols()
    }

    /// `y = W x + b` (optionally followed by ReLU) into `y` (resized to the output width).
    pub fn apply(&self, x: &[f32], relu: bool, y: &mut Vec<f32>) {
        debug_assert_eq!(x.len(), self.input());
        y.resize(self.output(), 0.0);
        let mut out = DVectorViewMut::from_slice(y, self.output());
        out.copy_from(&self.bias);
        out.gemv_tr(1.0, &self.wt, &DVectorView::from_slice(x, x.len()), 1.0);
        if relu {
            out.apply(|v| *v = v.max(0.0));
        }
    }
}

/// Dense layers with ReLU after every layer but (optionally) the last.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseMlp {
    layers: Vec<Dense>,
    relu_last: bool,
}

impl DenseMlp {
    /// Reads layers `{prefix}.{i}` for `sizes` = [input, hidden..., output].
    pub fn read(
        st: &SafeTensors<'_>,
        prefix: &str,
        sizes: &[usize],
        relu_last: bool,
    ) -> Result<Self> {
        if sizes.len() < 2 {
            return Err(weights_error(prefix, "a network needs at least one layer"));
        }
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(i, w)| Dense::read(st, &format!("{prefix}.{i}"), w[0], w[1]))
            .collect::<Result<Vec<_>>>()?;
        Ok(DenseMlp { layers, relu_last })
    }

    /// Input width.
    pub fn input(&self) -> usize {
        self.layers[0].input()
    }

    /// Output width.
    pub fn output(&self) -> usize {
        self.layers[self.layers.len() - 1].output()
    }

    /// The forward pass into `out` (resized); `scratch` is reused between calls.
    pub fn forward(&self, x: &[f32], scratch: &mut Vec<f32>, out: &mut Vec<f32>) {
        let n = self.layers.len();
        scratch.clear();
        scratch.extend_from_slice(x);
        for (i, layer) in self.layers.iter().enumerate() {
            layer.apply(scratch, i + 1 < n || self.relu_last, out);
            if i + 1 < n {
                std::mem::swap(scratch, out);
            }
        }
    }
}

/// Per-feature standardisation `(x - mean) / std` (std > 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Standardise {
    /// Feature means.
    pub mean: Vec<f32>,
    /// Feature standard deviations (all > 0).
    pub std: Vec<f32>,
}

impl Standardise {
    /// Reads tensors `{prefix}_mean` and `{prefix}_std`, each `[dim]`.
    pub fn read(st: &SafeTensors<'_>, prefix: &str, dim: usize) -> Result<Self> {
        let mean = read_f32(st, &format!("{prefix}_mean"), &[dim])?;
        let name = format!("{prefix}_std");
        let std = read_f32(st, &name, &[dim])?;
        if let Some(i) = std.iter().position(|&s| s <= 0.0) {
            return Err(weights_error(
                name,
                format!("must be > 0, got {} at index {i}", std[i]),
            ));
        }
        Ok(Standardise { mean, std })
    }

    /// `(x - mean) / std` into `out`.
    pub fn apply(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend(
            x.iter()
                .zip(&self.mean)
                .zip(&self.std)
                .map(|((&v, &m), &s)| (v - m) / s),
        );
    }

    /// `y * std + mean` in place.
    pub fn invert(&self, y: &mut [f32]) {
        for ((v, &m), &s) in y.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = *v * s + m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::tensors::{f32_bytes, write_f32};

    /// A 2 -> 3 -> 1 network: `layers.0` and `layers.1`.
    fn file() -> Vec<u8> {
        let t = |name: &str, shape: Vec<usize>, v: &[f32]| (name.to_string(), shape, f32_bytes(v));
        let tensors = [
            t(
                "layers.0.weight",
                vec![3, 2],
                &[1.0, 0.0, 0.0, 1.0, 1.0, -1.0],
            ),
            t("layers.0.bias", vec![3], &[0.0, -5.0, 0.5]),
            t("layers.1.weight", vec![1, 3], &[2.0, 3.0, -1.0]),
            t("layers.1.bias", vec![1], &[0.25]),
        ];
        write_f32(&tensors, Default::default()).unwrap()
    }

    #[test]
    fn forward_matches_a_hand_computation() {
        let bytes = file();
        let st = SafeTensors::deserialize(&bytes).unwrap();
        let net = DenseMlp::read(&st, "layers", &[2, 3, 1], false).unwrap();
        assert_eq!((net.input(), net.output()), (2, 1));
        let (mut scratch, mut out) = (Vec::new(), Vec::new());
        // h = relu([2, 1 - 5, 2 - 1 + 0.5]) = [2, 0, 1.5]; y = 4 + 0 - 1.5 + 0.25.
        net.forward(&[2.0, 1.0], &mut scratch, &mut out);
        assert_eq!(out, [2.75]);
        let relu_last = DenseMlp::read(&st, "layers", &[2, 3, 1], true).unwrap();
        relu_last.forward(&[-2.0, 0.0], &mut scratch, &mut out);
        // h = relu([-2, -5, -1.5]) = 0; y = relu(0.25).
        assert_eq!(out, [0.25]);
        let e = DenseMlp::read(&st, "layers", &[2, 4, 1], false).unwrap_err();
        assert!(e.to_string().contains("layers.0.weight"), "{e}");
    }
}
