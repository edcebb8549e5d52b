#!/usr/bin/env bash
# The Python package's tests (python/): the extension crate's formatting and
# Rust tests, the Rust reference trajectories, `pip install ./python` into a
# venv under the cache, then pytest (python/tests).
#
#   bash scripts/python-tests.sh                 # everything
#   bash scripts/python-tests.sh -k vector       # extra arguments go to pytest
#   L2E_PY_CLIPPY=1 bash scripts/python-tests.sh # clippy on the crate too
#
# The venv ($L2E_CACHE/py-package) is made once with pinned versions and
# reused; a different set of pins is installed over it (pip moves every pinned
# package to its pin; L2E_PY_FRESH_VENV=1 rebuilds it from nothing instead).
# torch comes from PyPI (its wheel in
# $L2E_CACHE/wheels is used when scripts/libtorch.sh left it there); PyPI's
# Linux wheel brings the CUDA runtime libraries it imports (about 3 GB once)
# and runs on the CPU here. The extension builds in $L2E_CACHE/target-python.
# Idempotent: a second run rebuilds nothing that has not changed.
set -euo pipefail

GYMNASIUM_VERSION=1.4.0
NUMPY_VERSION=2.4.6
SB3_VERSION=2.9.2
TORCH_VERSION=2.13.0
PYTEST_VERSION=9.2.0
MATURIN_VERSION=1.16.0
SAFETENSORS_VERSION=0.7.0
# l2e.client: grpcio and protobuf at run time; grpcio-tools (the stock protoc, as in
# scripts/py-tools.sh) regenerates python/l2e/v1 in the test that they match proto/.
GRPC_VERSION=1.85.5
PROTOBUF_VERSION=7.37.1
pins="gymnasium==$GYMNASIUM_VERSION numpy==$NUMPY_VERSION stable-baselines3==$SB3_VERSION torch==$TORCH_VERSION pytest==$PYTEST_VERSION maturin==$MATURIN_VERSION safetensors==$SAFETENSORS_VERSION grpcio==$GRPC_VERSION grpcio-tools==$GRPC_VERSION protobuf==$PROTOBUF_VERSION"

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
L2E_CACHE="${L2E_CACHE:-/var/cache/l2e}"
if ! mkdir -p "$L2E_CACHE" 2>/dev/null || [ ! -w "$L2E_CACHE" ]; then
    L2E_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    mkdir -p "$L2E_CACHE"
fi
export L2E_CACHE
export CARGO_TARGET_DIR="${L2E_PY_TARGET_DIR:-$L2E_CACHE/target-python}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
if ! command -v cargo >/dev/null 2>&1; then
    if [ -x "$HOME/.cargo/bin/cargo" ]; then
        export PATH="$HOME/.cargo/bin:$PATH"
    else
        echo "cargo not found: install a Rust toolchain (rustup) first" >&2
        exit 1
    fi
fi
python="${PYTHON:-python3}"
venv="$L2E_CACHE/py-package"

# 1. The venv, once per set of pins.
ready() { [ -f "$venv/.complete" ] && [ "$(cat "$venv/.complete")" = "$pins" ]; }
if ! ready; then
    exec 9>"$L2E_CACHE/py-package.lock"
    flock 9
    if ! ready; then
        start=$SECONDS
        if [ "${L2E_PY_FRESH_VENV:-0}" = 1 ] || [ ! -x "$venv/bin/python" ] || [ ! -f "$venv/.complete" ]; then
            rm -rf "$venv"
            "$python" -m venv "$venv"
        fi
        find_links=()
        [ -d "$L2E_CACHE/wheels" ] && find_links=(--find-links "$L2E_CACHE/wheels")
        # shellcheck disable=SC2086
        nice -n 15 "$venv/bin/python" -m pip install --quiet "${find_links[@]}" $pins
        echo "$pins" >"$venv/.complete"
        echo "python venv ready in $venv in $((SECONDS - start)) s" >&2
    fi
    exec 9>&-
fi

# 2. The extension crate: formatting, its Rust tests, optionally clippy.
cd "$repo/python"
cargo fmt -- --check
if [ "${L2E_PY_CLIPPY:-0}" = 1 ]; then
    nice -n 15 cargo clippy --release --locked --all-targets -- -D warnings
    nice -n 15 cargo clippy --release --locked --all-targets --features python -- -D warnings
fi
nice -n 15 cargo test --release --locked

# 3. The Rust reference trajectories the parity tests compare with.
reference="$(mktemp -d)"
trap 'rm -rf "$reference"' EXIT
nice -n 15 cargo run --release --locked --quiet --example trajectory -- "$reference/trajectories.json"
export L2E_REFERENCE_JSON="$reference/trajectories.json"

# 4. The package, built by maturin through pip (the build backend is the venv's maturin).
export PATH="$venv/bin:$PATH"
start=$SECONDS
nice -n 15 "$venv/bin/python" -m pip install --quiet --no-build-isolation --force-reinstall --no-deps "$repo/python"
echo "pip install ./python took $((SECONDS - start)) s" >&2

# 5. pytest, outside the source tree so that the installed package is the one imported.
# The client tests start the services' release binaries from $L2E_BIN_DIR
# (default: the root workspace's $L2E_CACHE/target/release, which
# scripts/main.sh and scripts/test.sh build); without them they skip.
export L2E_BIN_DIR="${L2E_BIN_DIR:-$L2E_CACHE/target/release}"
cd "$repo/python/tests"
OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" nice -n 15 "$venv/bin/python" -m pytest -q -p no:cacheprovider "$@" .
