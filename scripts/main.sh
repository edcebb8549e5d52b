#!/usr/bin/env bash
# The main job: build the release binaries (fetching libtorch on first use)
# and start a local training cluster with `l2e up` on the embedded default
# config (the maze smoke run, deploy/configs/maze-smoke.toml). Extra arguments
# go to `l2e up`, e.g. `--config deploy/configs/push-basic.toml` or
# `--max-env-steps 20000`. The benchmarks: `$CARGO_TARGET_DIR/release/l2e bench`.
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
cargo build --release --locked --bins
exec "$CARGO_TARGET_DIR/release/l2e" up "$@"
