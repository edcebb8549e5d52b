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

/// The bin directory of the cached Python tools' venv (`scripts/py-tools.sh`:
/// made once, then reused).
#[allow(dead_code)]
pub fn py_tools() -> PathBuf {
    let out = Command::new("bash")
        .arg(repo().join("scripts/py-tools.sh"))
        .stderr(std::process::Stdio::inherit())
        .output()
        .expect("running scripts/py-tools.sh");
    assert!(out.status.success(), "scripts/py-tools.sh failed");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    PathBuf::from(text.lines().last().expect("a bin directory").trim())
}
