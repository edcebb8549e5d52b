//! One module per subcommand.

pub mod bench;
pub mod certs;
pub mod collect;
pub mod eval;
pub mod experiment;
pub mod load;
pub mod plan;
pub mod plot;
pub mod relabel;
pub mod reward;
pub mod status;
pub mod up;
