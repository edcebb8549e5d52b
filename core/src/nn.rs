//! Small dense ReLU networks in pure Rust (f32 weights, f64 accumulation) read from safetensors: the forward passes of the learned plan encoder and the inverse dynamics model.
//!
//! Layers are stored as `nn.Linear` stores them: `{prefix}.{i}.weight`
//! `[out, in]` row-major and `{prefix}.{i}.bias` `[out]`, all F32. The
//! trainer (l2e-learner's `supervised` module) writes these files; every
//! reading error names the tensor (or `metadata.<key>`) at fault.

use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors};

use crate::error::{Error, Result};

/// A weights error naming the tensor or metadata key.
pub fn weights_error(tensor: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Weights {
        tensor: tensor.into(),
        reason: reason.into(),
    }
}

/// The F32 values of tensor `name`, which must have `shape` and hold only finite numbers.
pub fn read_f32(st: &SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
    let view = st
        .tensor(name)
        .map_err(|e| weights_error(name, format!("missing: {e}")))?;
    if view.dtype() != Dtype::F32 {
        return Err(weights_error(
            name,
            format!("dtype {:?}, expected F32", view.dtype()),
        ));
    }
    if view.shape() != shape {
        return Err(weights_error(
            name,
            format!("shape {:?}, expected {shape:?}", view.shape()),
        ));
    }
    let values: Vec<f32> = view
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(weights_error(
            name,
            format!("non-finite value {} at index {i}", values[i]),
        ));
    }
    Ok(values)
}

/// The metadata of a safetensors file and the parsed file (errors name `what`).
pub fn open<'a>(bytes: &'a [u8], what: &str) -> Result<(HashMap<String, String>, SafeTensors<'a>)> {
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| weights_error(what, format!("not a safetensors file: {e}")))?;
    let metadata = header
        .metadata()
        .clone()
        .ok_or_else(|| weights_error("metadata", "missing"))?;
    let st = SafeTensors::deserialize(bytes)
        .map_err(|e| weights_error(what, format!("not a safetensors file: {e}")))?;
    Ok((metadata, st))
}

/// Metadata value `key`, parsed.
pub fn meta<T: std::str::FromStr>(metadata: &HashMap<String, String>, key: &str) -> Result<T> {
    let v = metadata
        .get(key)
        .ok_or_else(|| weights_error(format!("metadata.{key}"), "missing"))?;
    v.trim()
        .parse()
        .map_err(|_| weights_error(format!("metadata.{key}"), format!("cannot parse {v:?}")))
}

/// A comma-separated list of positive layer widths in metadata `key`.
pub fn meta_sizes(metadata: &HashMap<String, String>, key: &str) -> Result<Vec<usize>> {
    let v: String = meta(metadata, key)?;
    let sizes = v
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|_| weights_error(format!("metadata.{key}"), format!("cannot parse {v:?}")))?;
    if sizes.is_empty() || sizes.contains(&0) {
        return Err(weights_error(format!("metadata.{key}"), "empty layer"));
    }
    Ok(sizes)
}

/// One fully connected layer `y = W x + b`, `W` row-major `[out, in]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    input: usize,
    output: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    /// Reads `{prefix}.weight` `[output, input]` and `{prefix}.bias` `[output]`.
    pub fn read(st: &SafeTensors<'_>, prefix: &str, input: usize, output: usize) -> Result<Self> {
        Ok(Dense {
            input,
            output,
            weight: read_f32(st, &format!("{prefix}.weight"), &[output, input])?,
            bias: read_f32(st, &format!("{prefix}.bias"), &[output])?,
        })
    }

    /// Input width.
    pub fn input(&self) -> usize {
        self.input
    }

    /// Output width.
    pub fn output(&self) -> usize {
        self.output
    }

    /// `y = W x + b` (optionally followed by ReLU) into `y` (resized to the output width).
    pub fn apply(&self, x: &[f32], relu: bool, y: &mut Vec<f32>) {
        debug_assert_eq!(x.len(), self.input);
        y.clear();
        y.extend(
            self.weight
                .chunks_exact(self.input)
                .zip(&self.bias)
                .map(|(row, &b)| {
                    let s = row.iter().zip(x).fold(f64::from(b), |acc, (&w, &v)| {
                        acc + f64::from(w) * f64::from(v)
                    });
                    let s = s as f32;
                    if relu { s.max(0.0) } else { s }
                }),
        );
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
        self.layers[0].input
    }

    /// Output width.
    pub fn output(&self) -> usize {
        self.layers[self.layers.len() - 1].output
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
