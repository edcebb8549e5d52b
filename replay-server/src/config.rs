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
    /// The agent whose table this is (0 to `run.agents - 1`; see [`ShardConfig::table`]).
    pub agent: u32,
    /// Where the write-ahead log lives; `None` keeps everything in memory only.
    pub data_dir: Option<PathBuf>,
    /// Relabelling worker threads.
    pub workers: usize,
    /// The bounds on what clients can make the shard hold.
    pub limits: Limits,
    /// TLS and the token check of the server (default: plain).
    pub security: l2e_runtime::security::ServerSecurity,
}

impl ShardConfig {
    /// Shard `shard_id` of a run, in memory, with the default workers and limits.
    pub fn new(run: RunConfig, shard_id: u32) -> Self {
        ShardConfig {
            run,
            shard_id,
            agent: 0,
            data_dir: None,
            workers: DEFAULT_WORKERS,
            limits: Limits::default(),
            security: l2e_runtime::security::ServerSecurity::plain(),
        }
    }

    /// The same, with its log in `dir`.
    pub fn with_data_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.data_dir = Some(dir.into());
        self
    }

    /// The configuration of agent `agent`'s table of this shard: in a run of
    /// several agents each table keeps its log in `DATA_DIR/agent-<g>` (a
    /// one-agent run's log stays in `DATA_DIR` itself).
    pub fn table(&self, agent: u32) -> ShardConfig {
        let grouped = self.run.run().agents > 1;
        ShardConfig {
            agent,
            data_dir: self.data_dir.as_ref().map(|d| {
                if grouped {
                    d.join(format!("agent-{agent}"))
                } else {
                    d.clone()
                }
            }),
            ..self.clone()
        }
    }

    /// Seed of this table's relabelling draws: its agent's seed (`run.seed + agent`).
    pub fn seed(&self) -> u64 {
        self.run.run().agent_seed(self.agent as usize)
    }

    /// This shard's share of `replay.capacity` (the capacity is over all shards,
    /// and every agent's table has the whole of it).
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
        if self.agent as usize >= self.run.run().agents {
            return Err(Error::Config {
                reason: format!(
                    "table of agent {} does not exist: run.agents is {}",
                    self.agent,
                    self.run.run().agents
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
