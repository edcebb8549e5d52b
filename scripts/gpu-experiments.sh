#!/usr/bin/env bash
# The GPU check (the experiments issue), for a host with one NVIDIA GPU, an
# installed PyTorch with CUDA (2.11 or newer) and no network or Rust: the
# binaries come prepared in .gpu/ (scripts/gpu-bundle.sh, run where Rust is)
# and use the host PyTorch's libraries. Within 8 minutes it
#   1. runs the learner's tests with L2E_TEST_DEVICE=cuda,
#   2. times SAC gradient steps per second with the paper's networks on CUDA
#      (l2e-bench-learner --device cuda) next to Stable-Baselines3 on
#      CUDA in the same run, and every backend and group size (G = 1, 10):
#      tch on CUDA, tch and native on the host's CPU, SB3 beside each,
#   3. runs figure 1b's L2E arm at paper scale (deploy/configs/push-basic.toml,
#      published settings, learner on CUDA) for the minutes left and prints
#      environment steps/s, updates/s and GPU utilisation (nvidia-smi).
# Everything it measures goes to stdout and, where $OUT is set, to $OUT/.
#
#   bash scripts/gpu-experiments.sh [BUDGET_S]    (default 450)
set -uo pipefail
cd "$(dirname "$0")/.."
budget="${1:-450}"
start=$SECONDS
left() { echo $((budget - (SECONDS - start))); }
out="${OUT:-/tmp/l2e-gpu-out}"
mkdir -p "$out"
log() { echo "gpu: $*" | tee -a "$out/summary.txt"; }

command -v nvidia-smi >/dev/null && nvidia-smi -L >/dev/null 2>&1 || { echo "gpu: no NVIDIA GPU here" >&2; exit 2; }
[ -f .gpu/bundle.tar.xz ] || { echo "gpu: .gpu/bundle.tar.xz is missing (run scripts/gpu-bundle.sh where Rust is)" >&2; exit 2; }
root=/tmp/l2e-gpu
rm -rf "$root" && mkdir -p "$root" && tar -C "$root" -xJf .gpu/bundle.tar.xz
# The learner's tests start l2e-learner and l2e-train at the path cargo built
# them at (CARGO_BIN_EXE_*): that path, made here, points at the bundle's.
built="$(cat "$root/built-bin-dir")"
if mkdir -p "$built" 2>/dev/null; then
    for b in l2e-learner l2e-train; do
        [ -e "$built/$b" ] || ln -s "$root/bin/$b" "$built/$b"
    done
else
    echo "gpu: cannot create $built: the learner tests that start its binaries will fail" >&2
fi
torch_dir="$(python3 -c 'import os, torch; print(os.path.dirname(torch.__file__))')"
torch_version="$(python3 -c 'import torch; print(torch.__version__)')"
export LD_LIBRARY_PATH="$torch_dir/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export OMP_WAIT_POLICY=PASSIVE
log "device: $(nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader)"
log "host torch $torch_version; binaries built against torch $(cat "$root/torch-version"), $(wc -l < "$root/torch-sys-stubbed-ops" 2>/dev/null || echo 0) of tch's ops stubbed for it"

# 1. the learner's tests on CUDA
tests_ok=0; tests_failed=0
for t in "$root"/tests/*; do
    name="$(basename "$t")"
    if L2E_TEST_DEVICE=cuda timeout 120 "$t" --test-threads 2 > "$out/test-$name.log" 2>&1; then
        tests_ok=$((tests_ok + 1))
    else
        tests_failed=$((tests_failed + 1))
        log "test binary $name failed: $(grep -E '^test .* FAILED|panicked' "$out/test-$name.log" | head -n 3 | tr '\n' ' ')"
    fi
    log "tests $name: $(grep -E '^test result' "$out/test-$name.log" | tail -n 1)"
done
log "learner test binaries: $tests_ok passed, $tests_failed failed"

# 2. SAC updates/s, paper networks, CUDA: ours and SB3's in the same run
ours="$(timeout 120 "$root/bin/l2e-bench-learner" --device cuda --steps 300 2>>"$out/bench.log")"
log "ours: $ours"
sb3_python=""
if [ -d .gpu/whl ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .gpu/whl/*.whl >>"$out/bench.log" 2>&1
    export PYTHONPATH=/tmp/site
    sb3_python=python3
    sb3="$(timeout 120 python3 .gpu/anchors/sb3_sac_updates.py 300 1024,512,256,128,64,32 2 cuda 2>>"$out/bench.log" | tail -n 1)"
fi
log "sb3: ${sb3:-not run}"
ours_rate="$(echo "$ours" | python3 -c 'import json,sys; print(json.load(sys.stdin)["sac_updates_per_s_paper_nets"])' 2>/dev/null)"
sb3_rate="$(echo "${sb3:-}" | python3 -c 'import json,sys; print(json.load(sys.stdin)["updates_per_s"])' 2>/dev/null)"
if [ -n "$ours_rate" ] && [ -n "$sb3_rate" ]; then
    log "sac_speedup_vs_sb3_cuda: $(python3 -c "print(round($ours_rate / $sb3_rate, 2))")"
fi

# 2b. every backend and group size: tch on CUDA with SB3 on CUDA in the same
#     run, then both backends on this host's CPU (all its cores) with SB3 on the CPU
sb3_flags=()
[ -n "$sb3_python" ] && sb3_flags=(--sb3-python "$sb3_python" --sb3-script .gpu/anchors/sb3_sac_updates.py)
groups="$(timeout 150 "$root/bin/l2e-bench-learner" --device cuda --backends tch --agents 1,10 --steps 100 "${sb3_flags[@]}" 2>>"$out/bench.log")"
log "agent groups, CUDA (tch): ${groups:-not run}"
groups_cpu="$(timeout 150 "$root/bin/l2e-bench-learner" --device cpu --backends tch,native --agents 1,10 --nets small,medium --threads "$(nproc)" --steps 100 "${sb3_flags[@]}" 2>>"$out/bench.log")"
log "agent groups, host CPU ($(nproc) threads): ${groups_cpu:-not run}"

# 3. figure 1b's L2E arm at paper scale for the time left
run_s=$(( $(left) - 40 ))
if [ "$run_s" -lt 60 ]; then
    log "no time left for the paper-scale run"
    exit 0
fi
cores="$(nproc)"
actors=$(( cores > 8 ? 4 : 2 ))
run="/tmp/l2e-gpu-run"
rm -rf "$run"
( while sleep 5; do nvidia-smi --query-gpu=utilization.gpu,memory.used --format=csv,noheader,nounits; done ) > "$out/gpu-util.csv" 2>/dev/null &
sampler=$!
timeout --signal=INT --kill-after=40 "$run_s" "$root/bin/l2e" up --config deploy/configs/push-basic.toml \
    --run-dir "$run" --bin-dir "$root/bin" --progress-every-s 10 \
    --set sac.device=cuda --set "cluster.actors=$actors" --set run.eval_interval=50000 \
    > "$out/fig1b-l2e-paper.log" 2>&1
kill "$sampler" 2>/dev/null
cp "$run/curve.csv" "$out/fig1b-l2e-paper-curve.csv" 2>/dev/null
last="$(grep 'env steps' "$out/fig1b-l2e-paper.log" | tail -n 1)"
log "paper-scale L2E (figure 1b arm, $actors actors x 8 envs, learner on CUDA, ${run_s} s): $last"
log "GPU utilisation % (mean of 5 s samples): $(awk -F', ' '{u+=$1; m=$2>m?$2:m; n++} END {if (n) printf "%.1f, peak memory %d MiB, %d samples", u/n, m, n}' "$out/gpu-util.csv")"
log "done in $((SECONDS - start)) s"
