//! The integration tests of l2e-actor, one test binary with a module per area (and shared helpers), so that the workspace is linked once per crate.

mod batch;
mod cluster;
mod common;
mod evaluation;
mod maze;
mod push_env;
mod push_physics;
mod runtime;
