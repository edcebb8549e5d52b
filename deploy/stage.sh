#!/usr/bin/env bash
# Prepares the build context of deploy/Dockerfile: the host-built binaries and
# every shared library they load that the base image lacks (libtorch above
# all), each at its host path under deploy/.stage/rootfs/ so that the
# binaries' rpath (/var/cache/l2e/libtorch-2.13.0/lib, or a CUDA torch's
# directory on a GPU host) resolves in the image unchanged.
#
#   bash deploy/stage.sh [--build] [--base IMAGE] [--profile release|debug] [--out DIR]
#
#   --build    build the binaries first (cargo build --release, via scripts/env.sh)
#   --base     the image the Dockerfile builds FROM (default l2e-base:bookworm,
#              or $L2E_BASE_IMAGE); its ldconfig cache says which libraries
#              it already has. Pulled or made (deploy/base-image.sh) beforehand.
#   --profile  cargo profile whose binaries to stage (default release)
#   --out      stage directory (default deploy/.stage, ignored by git)
#
# The same works on a connected machine with --base debian:bookworm-slim.
# NVIDIA driver libraries (libcuda.so.1, libnvidia-*) are never staged: the
# NVIDIA container toolkit mounts the host's at run time.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
build=0
base="${L2E_BASE_IMAGE:-l2e-base:bookworm}"
profile=release
out="$here/.stage"
while [ $# -gt 0 ]; do
    case "$1" in
        --build) build=1 ;;
        --base) base="$2"; shift ;;
        --profile) profile="$2"; shift ;;
        --out) out="$2"; shift ;;
        -h | --help) sed -n '2,19p' "$0"; exit 0 ;;
        *) echo "usage: $0 [--build] [--base IMAGE] [--profile release|debug] [--out DIR]" >&2; exit 2 ;;
    esac
    shift
done

# Required binaries, then optional ones (staged when built).
required=(l2e l2e-planner l2e-replay l2e-learner l2e-bench-learner)
optional=(l2e-actor)

start=$SECONDS
if [ "$build" = 1 ]; then
    (
        cd "$repo"
        # shellcheck source=../scripts/env.sh
        source scripts/env.sh
        flag=(--release)
        [ "$profile" = release ] || flag=(--profile "$profile")
        pkgs=(-p l2e -p l2e-planner -p l2e-replay -p l2e-learner -p l2e-bench-learner)
        if cargo build "${flag[@]}" "${pkgs[@]}" -p l2e-actor --bins >&2; then
            :
        else
            echo "stage: building with l2e-actor failed; building the others" >&2
            cargo build "${flag[@]}" "${pkgs[@]}" --bins >&2
        fi
    )
fi

if [ -z "${CARGO_TARGET_DIR:-}" ]; then
    cache="${L2E_CACHE:-/var/cache/l2e}"
    [ -d "$cache/target" ] || cache="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    CARGO_TARGET_DIR="$cache/target"
fi
bindir="$CARGO_TARGET_DIR/$([ "$profile" = dev ] && echo debug || echo "$profile")"

bins=()
for b in "${required[@]}"; do
    if [ ! -x "$bindir/$b" ]; then
        echo "stage: $bindir/$b is missing: build it (deploy/stage.sh --build)" >&2
        exit 1
    fi
    bins+=("$bindir/$b")
done
for b in "${optional[@]}"; do
    if [ -x "$bindir/$b" ]; then
        bins+=("$bindir/$b")
    else
        echo "stage: WARNING: $bindir/$b is not built; the image will lack it" >&2
    fi
done

# Sonames the base image resolves by itself.
if ! docker image inspect "$base" >/dev/null 2>&1; then
    case "$base" in
        l2e-base:*) echo "stage: base image $base is missing: run deploy/base-image.sh" >&2; exit 1 ;;
        *) docker pull "$base" >&2 ;;
    esac
fi
base_sonames="$(docker run --rm --entrypoint /sbin/ldconfig "$base" -p |
    awk 'NR > 1 { print $1 }' | sort -u)"
[ -n "$base_sonames" ] || { echo "stage: no ldconfig cache in $base" >&2; exit 1; }

tmp="$out.tmp"
rm -rf "$tmp"
mkdir -p "$tmp/rootfs/usr/local/bin"
# place SRC DEST: a hard link when possible (same file system, no copy), else a copy.
place() {
    mkdir -p "$(dirname "$2")"
    ln -f "$(readlink -f "$1")" "$2" 2>/dev/null || cp -fL --preserve=mode "$1" "$2"
}

declare -A staged=()
manifest="$tmp/manifest.txt"
{
    echo "# deploy/stage.sh: $(date -u +%Y-%m-%dT%H:%M:%SZ), profile $profile, base $base"
} >"$manifest"
for b in "${bins[@]}"; do
    # Without debug info (line tables only; symbols stay for backtraces): a quarter of the size.
    dest="$tmp/rootfs/usr/local/bin/$(basename "$b")"
    if command -v strip >/dev/null 2>&1; then
        strip --strip-debug -o "$dest" "$b"
    else
        place "$b" "$dest"
    fi
    echo "bin /usr/local/bin/$(basename "$b")" >>"$manifest"
    ldd_out="$(ldd "$b")"
    if grep -q 'not found' <<<"$ldd_out"; then
        echo "stage: $b has unresolved libraries on this host:" >&2
        grep 'not found' <<<"$ldd_out" >&2
        exit 1
    fi
    while read -r soname arrow path _; do
        [ "$arrow" = "=>" ] && [ -n "$path" ] && [ "${path#/}" != "$path" ] || continue
        case "$soname" in
            libcuda.so* | libnvidia-* | libdxcore.so*) continue ;;
        esac
        if grep -qxF "$soname" <<<"$base_sonames"; then
            continue
        fi
        [ -z "${staged[$path]:-}" ] || continue
        staged[$path]=1
        place "$path" "$tmp/rootfs$path"
        echo "lib $path" >>"$manifest"
    done <<<"$ldd_out"
done

rm -rf "$out"
mv "$tmp" "$out"
echo "stage: ${#bins[@]} binaries and ${#staged[@]} libraries in $out ($(du -shL "$out" | cut -f1)) in $((SECONDS - start)) s" >&2
echo "$out"
