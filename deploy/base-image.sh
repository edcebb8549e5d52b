#!/usr/bin/env bash
# Makes the offline base image for deploy/Dockerfile from Debian's own packages
# (debootstrap, minbase variant) and imports it into docker, for machines that
# cannot pull images. A connected machine needs none of this: it builds with
# the default BASE=debian:bookworm-slim.
#
#   bash deploy/base-image.sh                 # l2e-base:bookworm
#   bash deploy/base-image.sh my-base:tag     # another name
#   DEBIAN_MIRROR=http://mirror/debian bash deploy/base-image.sh
#
# Idempotent: does nothing when the image already exists (--force rebuilds).
# Needs root (debootstrap), docker, and the Debian mirror over HTTP (~30 s).
set -euo pipefail

force=0
image=""
for arg in "$@"; do
    case "$arg" in
        --force) force=1 ;;
        -h | --help) sed -n '2,13p' "$0"; exit 0 ;;
        -*) echo "usage: $0 [--force] [IMAGE]" >&2; exit 2 ;;
        *) image="$arg" ;;
    esac
done
image="${image:-${L2E_BASE_IMAGE:-l2e-base:bookworm}}"
suite="${DEBIAN_SUITE:-bookworm}"
mirror="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"

if [ "$force" = 0 ] && docker image inspect "$image" >/dev/null 2>&1; then
    echo "base image $image exists" >&2
    echo "$image"
    exit 0
fi

if ! command -v debootstrap >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "installing debootstrap" >&2
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q debootstrap >&2
    else
        echo "debootstrap not found: install it (apt-get install debootstrap)" >&2
        exit 1
    fi
fi

# One builder at a time (tests may run this concurrently).
lock="${TMPDIR:-/tmp}/l2e-base-image.lock"
exec 9>"$lock"
flock 9
if [ "$force" = 0 ] && docker image inspect "$image" >/dev/null 2>&1; then
    echo "base image $image exists" >&2
    echo "$image"
    exit 0
fi

root="$(mktemp -d "${TMPDIR:-/tmp}/l2e-base.XXXXXX")"
trap 'rm -rf "$root"' EXIT
start=$SECONDS
echo "debootstrap --variant=minbase $suite from $mirror" >&2
debootstrap --variant=minbase "$suite" "$root" "$mirror" >"$root.log" 2>&1 || {
    tail -n 30 "$root.log" >&2
    rm -f "$root.log"
    exit 1
}
rm -f "$root.log"
# Smaller and reproducible-ish: no package lists or caches, no logs.
rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* \
    "$root"/var/log/* "$root"/tmp/* "$root"/dev/* 2>/dev/null || true
tar -C "$root" --numeric-owner -c . |
    docker import \
        --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
        --change 'CMD ["/bin/bash"]' \
        --message "debootstrap --variant=minbase $suite $mirror" \
        - "$image" >&2
echo "base image $image made in $((SECONDS - start)) s" >&2
echo "$image"
