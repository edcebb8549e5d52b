#!/usr/bin/env bash
# The main job. At this stage of the project: build the release binaries and run
# the micro-benchmarks (`l2e bench`). Later issues make this `l2e up` on the
# embedded default config. Extra arguments go to `l2e bench`.
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
cargo build --release -p l2e
exec "$CARGO_TARGET_DIR/release/l2e" bench "$@"
