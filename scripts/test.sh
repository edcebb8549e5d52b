#!/usr/bin/env bash
# The test command: formatting, lints and the whole workspace's tests.
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
