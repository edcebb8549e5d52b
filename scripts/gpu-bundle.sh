#!/usr/bin/env bash
# Prepares, on a machine with Rust and network, what scripts/gpu-experiments.sh
# needs on a GPU host that has neither (only an installed PyTorch with CUDA):
#
#   .gpu/bundle.tar.xz  stripped release binaries (l2e, l2e-planner, l2e-replay,
#                       l2e-actor), the learner (l2e-learner, l2e-train) with its test
#                       binaries and its benchmark (l2e-bench-learner), built
#                       against the GPU host's PyTorch version (default
#                       2.11.0), whose libraries they use there;
#                       torch-sys-stubbed-ops lists the ops of tch that the
#                       older libtorch lacks (scripts/torch-sys-compat.py)
#   .gpu/whl/           Stable-Baselines3 and Gymnasium wheels for the anchor
#   .gpu/anchors/       the SB3 timing script (bench-learner/python/sb3_sac_updates.py)
#
#   bash scripts/gpu-bundle.sh [TORCH_VERSION]
#
# Then, on the GPU host, from the repository root (carry .gpu):
#   bash scripts/gpu-experiments.sh
#
# tch 0.26 is made for libtorch 2.13; building it against an older libtorch's
# headers needs LIBTORCH_BYPASS_VERSION_CHECK and a torch-sys whose wrappers of
# ops the older libtorch lacks are stubbed (step 2; anything else that does not
# compile there fails the build loudly). libtorch_cuda's own CUDA libraries
# are not present at link time here; they are resolved on the GPU host from
# PyTorch's install, so undefined symbols of shared libraries are allowed at
# link time.
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
torch_version="${1:-2.11.0}"
out=.gpu
# Not committed: the bundle is ignored through git's own exclude file (a
# worktree's .git is a file, so ask git where it is).
exclude="$(git rev-parse --git-path info/exclude 2>/dev/null || echo .git/info/exclude)"
mkdir -p "$(dirname "$exclude")"
grep -qxF "/$out/" "$exclude" 2>/dev/null || echo "/$out/" >> "$exclude"
mkdir -p "$out/whl" "$out/anchors"

# 1. The host's libtorch (headers and libraries) from PyPI's torch wheel.
torch_dir="$L2E_CACHE/torch-$torch_version"
if [ ! -f "$torch_dir/.complete" ]; then
    mkdir -p "$L2E_CACHE/wheels"
    python3 -m pip download --quiet --no-deps --only-binary=:all: \
        --python-version 3.12 --implementation cp \
        --platform manylinux_2_28_x86_64 --platform manylinux2014_x86_64 \
        -d "$L2E_CACHE/wheels" "torch==$torch_version"
    wheel="$(ls "$L2E_CACHE"/wheels/torch-"$torch_version"-*.whl | head -n 1)"
    tmp="$(mktemp -d "$L2E_CACHE/torch-unpack.XXXXXX")"
    python3 -m zipfile -e "$wheel" "$tmp"
    rm -rf "$torch_dir"
    mv "$tmp/torch" "$torch_dir"
    rm -rf "$tmp"
    touch "$torch_dir/.complete"
fi

# 2. The learner and its tests against that libtorch (own target directory).
#    tch 0.26's torch-sys wraps ops that an older libtorch lacks, so it is
#    built from a copy whose wrappers for those ops throw instead
#    (scripts/torch-sys-compat.py), patched in through a copy of the sources so
#    that the checkout's Cargo.lock stays as committed.
read -r torch_sys_version torch_sys_src < <(cargo metadata --format-version 1 --locked | python3 -c '
import json, os, sys
p = next(p for p in json.load(sys.stdin)["packages"] if p["name"] == "torch-sys")
print(p["version"], os.path.dirname(p["manifest_path"]))')
torch_sys="$L2E_CACHE/torch-sys-$torch_sys_version-for-$torch_version"
if [ ! -f "$torch_sys/.complete" ]; then
    python3 scripts/torch-sys-compat.py "$torch_sys_src" "$torch_dir" "$torch_sys" "$torch_version" \
        > "$L2E_CACHE/stubbed-ops.tmp"
    mv "$L2E_CACHE/stubbed-ops.tmp" "$torch_sys/stubbed-ops"
    touch "$torch_sys/.complete"
fi
gpu_src="$L2E_CACHE/gpu-src-$torch_version"
rm -rf "$gpu_src" && mkdir -p "$gpu_src"
# (A fresh copy each run, so the workspace's own crates are rebuilt each time:
# a few minutes; the dependencies stay built in the target directory.)
git ls-files -co --exclude-standard -z | tar --null --ignore-failed-read -T - -cf - | tar -C "$gpu_src" -xf -
gpu_target="$L2E_CACHE/target-gpu-$torch_version"
learner_env=(env LIBTORCH="$torch_dir" LIBTORCH_BYPASS_VERSION_CHECK=1
    CARGO_TARGET_DIR="$gpu_target"
    RUSTFLAGS="-C link-arg=-Wl,--allow-shlib-undefined")
patch=(--config "patch.crates-io.torch-sys.path=\"$torch_sys\"")
(cd "$gpu_src" && "${learner_env[@]}" cargo build --release "${patch[@]}" \
    -p l2e-learner --bin l2e-learner --bin l2e-train -p l2e-bench-learner --bin l2e-bench-learner)
tests_json="$(cd "$gpu_src" && "${learner_env[@]}" cargo test --release "${patch[@]}" \
    -p l2e-learner --no-run --message-format=json 2>/dev/null)"

# 3. The binaries that do not link libtorch, from the ordinary release build.
cargo build --release --locked --bin l2e --bin l2e-planner --bin l2e-replay --bin l2e-actor

stage="$(mktemp -d)"
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/bin" "$stage/tests"
for b in l2e l2e-planner l2e-replay l2e-actor; do
    cp "$CARGO_TARGET_DIR/release/$b" "$stage/bin/"
done
for b in l2e-learner l2e-train l2e-bench-learner; do
    cp "$gpu_target/release/$b" "$stage/bin/"
done
# The learner's tests start its binaries where cargo built them
# (CARGO_BIN_EXE_*); gpu-experiments.sh links that path to the bundle's.
echo "$gpu_target/release" > "$stage/built-bin-dir"
echo "$tests_json" | python3 -c '
import json, shutil, sys, os
for line in sys.stdin:
    try:
        m = json.loads(line)
    except ValueError:
        continue
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["profile"]["test"]:
        name = m["target"]["name"] + ("-unit" if m["target"]["kind"] == ["lib"] else "")
        shutil.copy(m["executable"], os.path.join(sys.argv[1], name))
' "$stage/tests"
strip "$stage"/bin/* "$stage"/tests/*
echo "$torch_version" > "$stage/torch-version"
cp "$torch_sys/stubbed-ops" "$stage/torch-sys-stubbed-ops"
tar -C "$stage" -cJf "$out/bundle.tar.xz" .

# 4. The Stable-Baselines3 timing script (this project's) and its wheels (the host has torch, numpy, pandas, matplotlib).
cp bench-learner/python/sb3_sac_updates.py "$out/anchors/"
python3 -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux2014_x86_64 \
    -d "$out/whl" stable-baselines3==2.7.0 gymnasium==1.2.0 cloudpickle==3.1.1 \
    farama-notifications==0.0.4
size="$(du -sm "$out" | cut -f1)"
echo "gpu bundle: $(du -sh "$out/bundle.tar.xz" | cut -f1) binaries, ${size} MiB in $out (at most 64 MiB travel)"
if [ "$size" -gt 60 ]; then
    echo "gpu bundle: $out is too large to carry" >&2
    exit 1
fi
