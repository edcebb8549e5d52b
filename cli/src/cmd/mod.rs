//! One module per subcommand.

pub mod bench;
pub mod eval;
pub mod load;
pub mod plan;
pub mod relabel;
pub mod reward;
pub mod status;
