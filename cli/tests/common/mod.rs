//! What the `l2e` binary's integration tests share: the binary, the folder of the service binaries, the repository root.

#![allow(dead_code, reason = "each test file uses its own part")]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `l2e` binary under test.
pub fn l2e() -> Command {
    Command::new(env!("CARGO_BIN_EXE_l2e"))
}

/// The folder holding `l2e` and the service binaries of the same build.
pub fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_l2e"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The repository root (configs are found relative to it).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}
