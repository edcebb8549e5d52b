//! l2e-replay: one shard of the sharded replay server — episodes stored once, L2E plan relabelling on insert, uniform sampling, rate limiting and a write-ahead log.
//!
//! [`Shard`] is the blocking core (validation, relabelling against the plan
//! pool, the commit path, restore, sampling); [`run`] serves it as
//! `l2e.v1.Replay` with gRPC health and reflection, relabelling on a
//! dedicated rayon pool off the async runtime. [`load`] and [`bench`] are the
//! functions behind `l2e load` and the replay keys of `l2e bench`.

#[cfg(test)]
mod bounds_tests;
pub mod config;
mod crc;
#[cfg(test)]
mod damage_tests;
pub mod error;
mod fenwick;
pub mod limits;
pub mod load;
pub mod rate;
mod server;
pub mod service;
pub mod shard;
pub mod snapshot;
pub mod stats;
pub mod store;
pub mod tables;
#[cfg(test)]
mod tests;
pub mod validate;
pub mod wal;
mod workers;

pub use config::ShardConfig;
pub use error::{Error, Result};
pub use server::{MAX_MESSAGE_BYTES, SERVICE_NAME, run, serve, serve_tables};
pub use service::ReplayService;
pub use shard::{InsertResult, Outcome, Shard};
pub use tables::Tables;
