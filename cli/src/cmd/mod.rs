//! One module per subcommand.

pub mod bench;
pub mod relabel;
pub mod reward;
