# Shared set-up for scripts/main.sh and scripts/test.sh (sourced, not run).
# Installs what the project needs on a fresh machine and points cargo at a
# target directory kept outside the clone so that repeated runs and CI reuse it.
set -euo pipefail

L2E_CACHE="${L2E_CACHE:-/var/cache/l2e}"
if ! mkdir -p "$L2E_CACHE" 2>/dev/null || [ ! -w "$L2E_CACHE" ]; then
    L2E_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    mkdir -p "$L2E_CACHE"
fi
export L2E_CACHE
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$L2E_CACHE/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"

if ! command -v cargo >/dev/null 2>&1; then
    if [ -x "$HOME/.cargo/bin/cargo" ]; then
        export PATH="$HOME/.cargo/bin:$PATH"
    else
        echo "cargo not found: install a Rust toolchain (rustup) first" >&2
        exit 1
    fi
fi
for component in rustfmt clippy; do
    if ! cargo "${component/rustfmt/fmt}" --version >/dev/null 2>&1; then
        rustup component add "$component"
    fi
done

# libtorch 2.13.0 for tch (crate l2e-learner): fetched from PyPI into the cache
# once, then reused. The learner's build.rs sets an rpath to it, so binaries run
# without LD_LIBRARY_PATH. Do not set LIBTORCH_BYPASS_VERSION_CHECK (torch-sys
# skips its check whenever the variable exists).
if [ -z "${LIBTORCH:-}" ]; then
    LIBTORCH="$(bash "$(dirname "${BASH_SOURCE[0]}")/libtorch.sh" | tail -n 1)"
fi
export LIBTORCH
# libgomp's spinning worker threads starve everything else on a small machine.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
