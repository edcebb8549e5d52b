//! The shard's configuration: the run configuration plus the shard's index, data directory, workers and limits.

use crate::error::{Error, Result};
use crate::limits::Limits;
use l2e_core::config::RunConfig;
use std::path::PathBuf;

/// Default relabelling workers.
pub const DEFAULT_WORKERS: usize = 2;

/// Everything [`crate::run`] and [`crate::Shard::open`] need.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardConfig {
    /// The run configuration (scenario, `[replay]`, `[plan]`, `[reward]`; its digest is in Status).
    pub run: RunConfig,
    /// Index of this shard, 0 to `cluster.replay_shards - 1`.
    pub shard_id: u32,
    /// Where the write-ahead log lives; `None` keeps everything in memory only.
    pub data_dir: Option<PathBuf>,
    /// Relabelling worker threads.
    pub workers: usize,
    /// The bounds on what clients can make the shard hold.
    pub limits: Limits,
    /// TLS and the token check of the server (default: plain).
    pub security: l2e_proto::security::ServerSecurity,
}

impl ShardConfig {
    /// Shard `shard_id` of a run, in memory, with the default workers and limits.
    pub fn new(run: RunConfig, shard_id: u32) -> Self {
        ShardConfig {
            run,
            shard_id,
            data_dir: None,
            workers: DEFAULT_WORKERS,
            limits: Limits::default(),
            security: l2e_proto::security::ServerSecurity::plain(),
        }
    }

    /// The same, with its log in `dir`.
    pub fn with_data_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.data_dir = Some(dir.into());
        self
    }

    /// This shard's share of `replay.capacity` (the capacity is over all shards).
    pub fn shard_capacity(&self) -> usize {
        let shards = self.run.cluster().replay_shards.max(1);
        (self.run.replay().capacity / shards).max(1)
    }

    /// Checks the values a run configuration does not cover.
    pub fn validate(&self) -> Result<()> {
        let shards = self.run.cluster().replay_shards;
        if self.shard_id as usize >= shards.max(1) {
            return Err(Error::Config {
                reason: format!(
                    "shard {} does not exist: cluster.replay_shards is {shards}",
                    self.shard_id
                ),
            });
        }
        if self.workers == 0 {
            return Err(Error::Config {
                reason: "workers must be >= 1".into(),
            });
        }
        self.limits.validate()
    }
}
