//! The `l2e._l2e` extension: the actors' own environments, the planning library, the rewards and the pure-Rust policy behind the `l2e` Python package.
//!
//! Everything but [`python`] is plain Rust (tested with `cargo test`, used by
//! the `trajectory` example); [`python`] (feature `python`, turned on by
//! maturin) is the PyO3 surface.

pub mod batch;
pub mod config;
pub mod envs;
pub mod error;
pub mod reference;
pub mod rewards;
pub mod session;

#[cfg(feature = "python")]
pub mod python;

pub use error::{Error, Result};
