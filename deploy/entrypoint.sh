#!/bin/bash
# Entrypoint of the l2e image: the first argument picks the role.
#
#   planner   ARGS...  l2e-planner ARGS
#   replay    ARGS...  l2e-replay ARGS; `--shard auto` takes the index from the
#                      host name's trailing -N (a StatefulSet pod: replay-1 -> 1)
#   learner   ARGS...  l2e-learner ARGS; `--resume-if-present DIR` becomes
#                      `--resume DIR` when DIR holds a checkpoint, else nothing;
#                      `--replay auto` (learner, actor, evaluator) becomes every shard's
#                      endpoint: L2E_CLUSTER_REPLAY_SHARDS of L2E_SHARD_ENDPOINT
#                      (default replay-{i}.replay:50061, {i} the shard index)
#   actor     ARGS...  l2e-actor ARGS; `--id auto` (or no --id) becomes the host
#                      name, unique per container / pod (compose --scale, k8s replicas);
#                      `--shard auto` the host name's trailing -N modulo the --replay
#                      endpoints (a StatefulSet pod: actor-5 with 2 shards -> 1)
#   evaluator ARGS...  l2e-actor --evaluate ARGS (same --id handling, default `evaluator`)
#   health    ADDR     exit 0 when the service at ADDR answers Status and reports SERVING
#                      (gRPC health), over TLS and with the token when they are on
#   status    ARGS...  l2e status ARGS with the TLS and token flags (so does `l2e status`)
#   anything else      run as given (l2e certs ..., l2e bench, l2e-bench-learner, bash)
set -euo pipefail

host="${HOSTNAME:-$(cat /etc/hostname 2>/dev/null || echo l2e)}"
bin="${L2E_BIN_DIR:-/usr/local/bin}"

# Security (deploy/README.md, "Security"):
#   L2E_TLS_DIR     TLS on: the directory holds tls.crt, tls.key and ca.crt (`l2e certs`).
#                   Servers get --tls-cert/--tls-key, every client side --tls-ca (the
#                   binaries' own clients: actor -> planner/replay/learner, learner ->
#                   replay; and `health`, `status`, `l2e status`). Set but incomplete:
#                   exit 2. Unset or empty: plaintext.
#   L2E_TOKEN_FILE  the shared token's file, passed as --token-file (must be readable);
#                   otherwise the binaries read L2E_TOKEN themselves.
#   L2E_TLS_DOMAIN  the name `health` and `status` check the certificate for (default:
#                   each endpoint's host; certificates from `l2e certs` hold 127.0.0.1).
# Flags given explicitly are not added a second time.
server_security=()
client_security=()
security() { # security server|client ARGS...: fills the array, checking the files
    local side="$1" f
    shift
    local -n into="${side}_security"
    into=()
    if [ -n "${L2E_TLS_DIR:-}" ]; then
        for f in tls.crt tls.key ca.crt; do
            if [ ! -r "$L2E_TLS_DIR/$f" ]; then
                echo "l2e-entrypoint: L2E_TLS_DIR=$L2E_TLS_DIR has no readable $f: TLS is switched on but its material is missing (make it with \`l2e certs --out DIR --hosts ...\`; unset L2E_TLS_DIR to run plaintext)" >&2
                exit 2
            fi
        done
        if [ "$side" = server ]; then
            has_flag --tls-cert "$@" || into+=(--tls-cert "$L2E_TLS_DIR/tls.crt")
            has_flag --tls-key "$@" || into+=(--tls-key "$L2E_TLS_DIR/tls.key")
        elif [ -n "${L2E_TLS_DOMAIN:-}" ] && ! has_flag --tls-domain "$@"; then
            into+=(--tls-domain "$L2E_TLS_DOMAIN")
        fi
        has_flag --tls-ca "$@" || into+=(--tls-ca "$L2E_TLS_DIR/ca.crt")
    fi
    if [ -n "${L2E_TOKEN_FILE:-}" ]; then
        if [ ! -r "$L2E_TOKEN_FILE" ]; then
            echo "l2e-entrypoint: L2E_TOKEN_FILE=$L2E_TOKEN_FILE is not a readable file" >&2
            exit 2
        fi
        has_flag --token-file "$@" || into+=(--token-file "$L2E_TOKEN_FILE")
    fi
}

# has_flag FLAG ARGS...: whether ARGS hold FLAG or FLAG=...
has_flag() {
    local flag="$1" a
    shift
    for a in "$@"; do
        case "$a" in "$flag" | "$flag"=*) return 0 ;; esac
    done
    return 1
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

# host_ordinal: sets `ordinal` to the host name's trailing -N (a StatefulSet
# pod: replay-1 -> 1), or exits 2 (called in this shell, never in a subshell).
host_ordinal() {
    ordinal="${host##*-}"
    case "$ordinal" in
        '' | *[!0-9]*)
            echo "l2e-entrypoint: --shard auto: host name $host does not end in -N" >&2
            exit 2
            ;;
    esac
}
# shard_auto ARGS...: fills shard_args with ARGS, `--shard auto` replaced by
# the host name's trailing ordinal (a StatefulSet pod: actor-5 -> 5) modulo
# the number of --replay endpoints, so that shards get actors evenly.
shard_auto() {
    local replay="" next_is_replay=0 next_is_shard=0 a n
    for a in "$@"; do
        if [ "$next_is_replay" = 1 ]; then
            next_is_replay=0
            replay="$a"
        fi
        case "$a" in
            --replay) next_is_replay=1 ;;
            --replay=*) replay="${a#--replay=}" ;;
        esac
    done
    shard_args=()
    for a in "$@"; do
        if [ "$next_is_shard" = 1 ]; then
            next_is_shard=0
            if [ "$a" = auto ]; then
                host_ordinal
                if [ -z "$replay" ]; then
                    echo "l2e-entrypoint: --shard auto needs --replay" >&2
                    exit 2
                fi
                n="$(awk -F, '{ print NF }' <<<"$replay")"
                a="$((10#$ordinal % n))"
            fi
        elif [ "$a" = --shard ]; then
            next_is_shard=1
        fi
        shard_args+=("$a")
    done
}
# replay_list: sets `list` to every shard's endpoint, L2E_CLUSTER_REPLAY_SHARDS
# of them, each L2E_SHARD_ENDPOINT with {i} the shard index (default
# replay-{i}.replay:50061: the StatefulSet's pods behind its headless
# Service), or exits 2 (called in this shell, never in a subshell).
replay_list() {
    local n="${L2E_CLUSTER_REPLAY_SHARDS:-}" pattern="${L2E_SHARD_ENDPOINT:-}" i
    [ -n "$pattern" ] || pattern='replay-{i}.replay:50061'
    case "$n" in
        '' | *[!0-9]* | 0 | 0*)
            echo "l2e-entrypoint: --replay auto needs L2E_CLUSTER_REPLAY_SHARDS, the shard count (a positive integer), got '$n'" >&2
            exit 2
            ;;
    esac
    if [ "${#n}" -gt 4 ] || [ "$n" -gt 1024 ]; then
        echo "l2e-entrypoint: L2E_CLUSTER_REPLAY_SHARDS=$n is above the limit of 1024 shards" >&2
        exit 2
    fi
    case "$pattern" in
        *'{i}'*) ;;
        *)
            echo "l2e-entrypoint: L2E_SHARD_ENDPOINT=$pattern has no {i} for the shard index" >&2
            exit 2
            ;;
    esac
    list=""
    for ((i = 0; i < n; i++)); do
        list+="${list:+,}${pattern//\{i\}/$i}"
    done
}
# replay_auto ARGS...: fills replay_args with ARGS, `--replay auto` (or
# `--replay=auto`) replaced by the list of every shard (replay_list), so the
# shard count is one setting.
replay_auto() {
    local next_is_replay=0 a
    replay_args=()
    for a in "$@"; do
        if [ "$next_is_replay" = 1 ]; then
            next_is_replay=0
            if [ "$a" = auto ]; then
                replay_list
                a="$list"
            fi
        elif [ "$a" = --replay ]; then
            next_is_replay=1
        elif [ "$a" = --replay=auto ]; then
            replay_list
            a="--replay=$list"
        fi
        replay_args+=("$a")
    done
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
        security server "$@"
        exec "$bin"/l2e-planner "$@" ${server_security[@]+"${server_security[@]}"}
        ;;
    replay)
        args=()
        next_is_shard=0
        for a in "$@"; do
            if [ "$next_is_shard" = 1 ]; then
                next_is_shard=0
                if [ "$a" = auto ]; then
                    host_ordinal
                    a="$ordinal"
                fi
            elif [ "$a" = --shard ]; then
                next_is_shard=1
            fi
            args+=("$a")
        done
        security server "${args[@]}"
        exec "$bin"/l2e-replay "${args[@]}" ${server_security[@]+"${server_security[@]}"}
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
        replay_auto ${args[@]+"${args[@]}"}
        args=(${replay_args[@]+"${replay_args[@]}"})
        security server ${args[@]+"${args[@]}"}
        exec "$bin"/l2e-learner ${args[@]+"${args[@]}"} ${server_security[@]+"${server_security[@]}"}
        ;;
    actor)
        mapfile -d '' args < <(with_id "$host" "$@")
        replay_auto "${args[@]}"
        shard_auto "${replay_args[@]}"
        args=(${shard_args[@]+"${shard_args[@]}"})
        security server "${args[@]}"
        exec "$bin"/l2e-actor "${args[@]}" ${server_security[@]+"${server_security[@]}"}
        ;;
    evaluator)
        mapfile -d '' args < <(with_id evaluator "$@")
        replay_auto "${args[@]}"
        args=("${replay_args[@]}")
        security server "${args[@]}"
        exec "$bin"/l2e-actor --evaluate "${args[@]}" ${server_security[@]+"${server_security[@]}"}
        ;;
    health)
        security client
        exec "$bin"/l2e status --timeout-s "${L2E_HEALTH_TIMEOUT_S:-3}" --endpoint "${1:?health ADDR}" \
            ${client_security[@]+"${client_security[@]}"} >/dev/null
        ;;
    status)
        security client "$@"
        exec "$bin"/l2e status "$@" ${client_security[@]+"${client_security[@]}"}
        ;;
    help | -h | --help)
        sed -n '2,19p' "$0"
        ;;
    l2e | "$bin"/l2e)
        # `l2e status ...` as a command: the same client flags as `status`
        if [ "${1:-}" = status ]; then
            shift
            security client "$@"
            exec "$bin"/l2e status "$@" ${client_security[@]+"${client_security[@]}"}
        fi
        exec "$role" "$@"
        ;;
    *)
        exec "$role" "$@"
        ;;
esac
