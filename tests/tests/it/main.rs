//! The integration tests of l2e-tests, one test binary with a module per area (and shared helpers), so that the workspace is linked once per crate.

mod agent_group;
mod deploy;
mod idm_baseline;
mod learning_smoke;
mod multihost;
mod policy_parity;
