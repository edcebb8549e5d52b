#!/bin/bash
# Entrypoint of the l2e image: the first argument picks the role.
#
#   planner   ARGS...  l2e-planner ARGS
#   replay    ARGS...  l2e-replay ARGS; `--shard auto` takes the index from the
#                      host name's trailing -N (a StatefulSet pod: replay-1 -> 1)
#   learner   ARGS...  l2e-learner ARGS; `--resume-if-present DIR` becomes
#                      `--resume DIR` when DIR holds a checkpoint, else nothing
#   actor     ARGS...  l2e-actor ARGS; `--id auto` (or no --id) becomes the host
#                      name, unique per container / pod (compose --scale, k8s replicas)
#   evaluator ARGS...  l2e-actor --evaluate ARGS (same --id handling, default `evaluator`)
#   health    ADDR     exit 0 when the service at ADDR reports SERVING (gRPC health)
#   anything else      run as given (l2e status ..., l2e-learner --bench, bash)
set -euo pipefail

host="${HOSTNAME:-$(cat /etc/hostname 2>/dev/null || echo l2e)}"
bin="${L2E_BIN_DIR:-/usr/local/bin}"

# PLACEHOLDER: TLS and the shared token. The deployments pass L2E_TOKEN and
# mount TLS material at $L2E_TLS_DIR (tls.crt, tls.key, ca.crt); the role's
# binary is not given TLS flags here yet. Warn while a binary lacks the options.
security_note() { # security_note BINARY
    local help
    help="$("$1" --help 2>/dev/null || true)"
    if [ -n "${L2E_TOKEN:-}" ] && ! grep -q -- --token-file <<<"$help"; then
        echo "l2e-entrypoint: WARNING: L2E_TOKEN is set but $(basename "$1") does not check tokens; RPCs are NOT authenticated" >&2
    fi
    if [ -n "${L2E_TLS_DIR:-}" ] && [ -e "$L2E_TLS_DIR/tls.crt" ]; then
        echo "l2e-entrypoint: WARNING: TLS material in $L2E_TLS_DIR is not passed to $(basename "$1") yet; traffic is plaintext" >&2
    fi
}

# with_id DEFAULT ARGS...: prints ARGS NUL-separated with `--id auto` replaced
# by the host name, and `--id DEFAULT` added when no --id is given.
with_id() {
    local default="$1" seen=0 next_is_id=0 a
    shift
    for a in "$@"; do
        if [ "$next_is_id" = 1 ]; then
            next_is_id=0
            [ "$a" = auto ] && a="$host"
        elif [ "$a" = --id ]; then
            seen=1 next_is_id=1
        fi
        printf '%s\0' "$a"
    done
    [ "$seen" = 1 ] || printf '%s\0' --id "$default"
}

role="${1:-help}"
[ $# -gt 0 ] && shift
# `--flag=value` -> `--flag value` for the flags rewritten below.
split=()
for a in "$@"; do
    case "$a" in
        --id=* | --shard=* | --resume-if-present=*) split+=("${a%%=*}" "${a#*=}") ;;
        *) split+=("$a") ;;
    esac
done
set -- ${split[@]+"${split[@]}"}
case "$role" in
    planner)
        security_note "$bin"/l2e-planner
        exec "$bin"/l2e-planner "$@"
        ;;
    replay)
        args=()
        next_is_shard=0
        for a in "$@"; do
            if [ "$next_is_shard" = 1 ]; then
                next_is_shard=0
                if [ "$a" = auto ]; then
                    a="${host##*-}"
                    case "$a" in
                        '' | *[!0-9]*)
                            echo "l2e-entrypoint: --shard auto: host name $host does not end in -N" >&2
                            exit 2
                            ;;
                    esac
                fi
            elif [ "$a" = --shard ]; then
                next_is_shard=1
            fi
            args+=("$a")
        done
        security_note "$bin"/l2e-replay
        exec "$bin"/l2e-replay "${args[@]}"
        ;;
    learner)
        args=()
        resume_dir=""
        next_is_resume=0
        for a in "$@"; do
            if [ "$next_is_resume" = 1 ]; then
                next_is_resume=0
                resume_dir="$a"
                continue
            elif [ "$a" = --resume-if-present ]; then
                next_is_resume=1
                continue
            fi
            args+=("$a")
        done
        if [ -n "$resume_dir" ] && [ -f "$resume_dir/sac.safetensors" ]; then
            echo "l2e-entrypoint: resuming from the checkpoint in $resume_dir" >&2
            args+=(--resume "$resume_dir")
        fi
        security_note "$bin"/l2e-learner
        exec "$bin"/l2e-learner "${args[@]}"
        ;;
    actor)
        mapfile -d '' args < <(with_id "$host" "$@")
        security_note "$bin"/l2e-actor
        exec "$bin"/l2e-actor "${args[@]}"
        ;;
    evaluator)
        mapfile -d '' args < <(with_id evaluator "$@")
        security_note "$bin"/l2e-actor
        exec "$bin"/l2e-actor --evaluate "${args[@]}"
        ;;
    health)
        exec "$bin"/l2e status --timeout-s "${L2E_HEALTH_TIMEOUT_S:-3}" --endpoint "${1:?health ADDR}" >/dev/null
        ;;
    help | -h | --help)
        sed -n '2,15p' "$0"
        ;;
    *)
        exec "$role" "$@"
        ;;
esac
