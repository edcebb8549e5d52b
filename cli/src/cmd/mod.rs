//! One module per subcommand.

pub mod bench;
pub mod eval;
pub mod plan;
pub mod relabel;
pub mod reward;
