//! The integration tests of l2e-learner, one test binary with a module per area (and shared helpers), so that the workspace is linked once per crate.

mod binary;
mod native;
mod observability;
mod sac;
mod service;
mod supervised;
