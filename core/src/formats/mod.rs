//! The files the processes hand each other, each declared once with its one reader and writer: the policy export, the inverse dynamics model and its training data, the checkpoint folder's names, and the safetensors helpers they share.

pub mod files;
pub mod idm;
pub mod policy;
pub mod tensors;

pub use files::{CHECKPOINT_FILE, policy_file};
