//! The `l2e.v1` gRPC protocol: generated prost messages, tonic clients and
//! servers, the encoded descriptor set for reflection, the conversions to and from
//! l2e-core's types and the shape checks of messages (the runtime that serves
//! and reaches them is l2e-runtime).
//!
//! Services: [`v1::planner_server::Planner`], [`v1::replay_server::Replay`],
//! [`v1::learner_server::Learner`] and [`v1::agent_server::Agent`] (actors and
//! evaluators); every one of them answers `Status` with a [`v1::Status`].

pub mod conv;
pub mod error;
pub mod shape;
pub mod status;

/// The `Status.counters` key under which a replay shard of a run of several
/// agents reports agent `agent`'s environment steps (its table's `env_steps`).
pub fn agent_env_steps_counter(agent: u32) -> String {
    format!("agent_{agent}_env_steps")
}

pub use error::{Error, Result};

/// Generated code of the `l2e.v1` package (messages, enums, clients, servers).
pub mod v1 {
    tonic::include_proto!("l2e.v1");
}

/// The encoded `FileDescriptorSet` of every `l2e.v1` file, with source info
/// (comments), for gRPC reflection and for tools that inspect the protocol.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/l2e_v1_descriptor.bin"));
