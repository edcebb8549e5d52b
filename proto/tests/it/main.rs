//! The integration tests of l2e-proto, one test binary with a module per area (and shared helpers), so that the workspace is linked once per crate.

mod protoc;
mod protocol;
