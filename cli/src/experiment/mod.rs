//! Experiments: the published figures as manifests (`experiments/*.toml`), run arm x seed by `l2e up` clusters and baseline evaluations, and reported as the paper draws them.

pub mod baseline;
pub mod layout;
pub mod manifest;
pub mod report;
pub mod runner;
