//! The learner's error type.

/// Errors of the learner library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A libtorch call failed.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// CUDA was asked for but is not available.
    #[error("device cuda requested but cuda is not available")]
    CudaUnavailable,
    /// A batch column does not have the size its header announces.
    #[error("batch column {column}: expected {expected} bytes, got {actual}")]
    BatchColumn {
        /// Column name.
        column: &'static str,
        /// Bytes expected from batch_size and widths.
        expected: usize,
        /// Bytes received.
        actual: usize,
    },
    /// A batch's widths do not match the networks.
    #[error(
        "batch widths obs {obs_dim} action {action_dim}, networks expect obs {want_obs} action {want_action}"
    )]
    BatchShape {
        /// Observation width of the batch.
        obs_dim: usize,
        /// Action width of the batch.
        action_dim: usize,
        /// Observation width of the networks.
        want_obs: usize,
        /// Action width of the networks.
        want_action: usize,
    },
    /// safetensors encoding or decoding failed.
    #[error("safetensors: {0}")]
    Safetensors(#[from] safetensors::SafeTensorError),
    /// A checkpoint does not fit the learner it is loaded into.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// Checkpoint file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// File IO failed.
    #[error("io on {path}: {source}")]
    Io {
        /// File or directory.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// Publishing weights failed.
    #[error("publishing weights over {transport}: {reason}")]
    Publish {
        /// `shm` or `grpc`.
        transport: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// The gRPC server or a client failed.
    #[error("grpc: {0}")]
    Grpc(String),
    /// An invalid setting.
    #[error("invalid setting {name}: {reason}")]
    Invalid {
        /// Setting.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// A supervised training data file that cannot be used; `tensor` names the tensor at fault.
    #[error("dataset tensor {tensor}: {reason}")]
    Dataset {
        /// Tensor name (or `file`).
        tensor: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The planner could not produce the training plans.
    #[error("planner: {reason}")]
    Planner {
        /// The planner's message.
        reason: String,
    },
}

/// Result alias of the learner library.
pub type Result<T, E = Error> = std::result::Result<T, E>;
