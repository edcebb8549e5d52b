//! l2e-planner: crude plans as a service — Manhattan push plans (reference 5) and RRT* maze plans (reference 4.3) over gRPC.
//!
//! The planners are l2e-planning's pure functions (`manhattan::plan`,
//! `rrt::plan`) of a problem, a plan length and a random stream; [`run`] serves them as
//! `l2e.v1.Planner` with gRPC health and reflection, planning on a rayon
//! pool of `cluster.planner_workers` threads off the async runtime.

pub mod config;
pub mod error;
mod server;
pub mod service;
mod stats;

pub use config::PlannerConfig;
pub use error::{Error, Result};
pub use server::{MAX_REQUEST_BYTES, SERVICE_NAME, run};
pub use service::PlannerService;
