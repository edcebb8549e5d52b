#!/usr/bin/env bash
# Python tools of the deploy tests, in a venv under the cache (made once, then
# reused): kubernetes-validate (schema checks of the rendered Kubernetes
# manifests, offline: the package ships the schemas), PyYAML (YAML to JSON),
# the stock Python gRPC tools the protocol tests use (grpcio-tools'
# protoc, grpcio-reflection's v1alpha client), and TensorBoard (its event
# reader checks the run directories' event files).
# Prints the venv's bin directory on its last stdout line.
#
#   bin="$(bash scripts/py-tools.sh | tail -n 1)"
#   "$bin/kubernetes-validate" --strict manifests.yaml
#
# Idempotent: a finished venv carries a .complete marker naming the pinned
# versions; a different pin rebuilds it. Work happens under a lock.
set -euo pipefail

KUBERNETES_VALIDATE_VERSION=1.37.0
PYYAML_VERSION=6.0.2
GRPC_VERSION=1.85.5
TENSORBOARD_VERSION=2.20.0
pins="kubernetes-validate==$KUBERNETES_VALIDATE_VERSION pyyaml==$PYYAML_VERSION grpcio-tools==$GRPC_VERSION grpcio-reflection==$GRPC_VERSION tensorboard==$TENSORBOARD_VERSION"

L2E_CACHE="${L2E_CACHE:-/var/cache/l2e}"
if ! mkdir -p "$L2E_CACHE" 2>/dev/null || [ ! -w "$L2E_CACHE" ]; then
    L2E_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    mkdir -p "$L2E_CACHE"
fi
venv="$L2E_CACHE/py-tools"
python="${PYTHON:-python3}"

ready() { [ -f "$venv/.complete" ] && [ "$(cat "$venv/.complete")" = "$pins" ]; }
if ready; then
    echo "$venv/bin"
    exit 0
fi

exec 9>"$L2E_CACHE/py-tools.lock"
flock 9
if ready; then
    echo "$venv/bin"
    exit 0
fi

start=$SECONDS
rm -rf "$venv"
"$python" -m venv "$venv" >&2
# shellcheck disable=SC2086
"$venv/bin/python" -m pip install --quiet $pins >&2
"$venv/bin/kubernetes-validate" --version >&2
echo "$pins" >"$venv/.complete"
echo "python tools ready in $venv in $((SECONDS - start)) s" >&2
echo "$venv/bin"
