#!/usr/bin/env bash
# Builds the l2e image end to end: base image, host build, stage, docker build;
# then the Prometheus image of the compose file (<name>-prometheus:<tag>).
#
#   bash deploy/build-image.sh [--base IMAGE] [--tag TAG] [--no-build] [--profile release|debug]
#
# The base is --base, else $L2E_BASE_IMAGE, else debian:bookworm-slim when it
# is present or can be pulled, else one made from Debian's packages by
# deploy/base-image.sh (l2e-base:bookworm; machines without a registry).
# --no-build stages the binaries already built instead of running cargo;
# --profile picks whose (default release; the tests stage their debug build).
# Prints the image tag on its last stdout line.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
base="${L2E_BASE_IMAGE:-}"
tag="${L2E_IMAGE:-l2e:latest}"
build=(--build)
profile=release
while [ $# -gt 0 ]; do
    case "$1" in
        --base) base="$2"; shift ;;
        --tag) tag="$2"; shift ;;
        --no-build) build=() ;;
        --profile) profile="$2"; shift ;;
        -h | --help) sed -n '2,11p' "$0"; exit 0 ;;
        *) echo "usage: $0 [--base IMAGE] [--tag TAG] [--no-build] [--profile release|debug]" >&2; exit 2 ;;
    esac
    shift
done

start=$SECONDS
if [ -z "$base" ]; then
    if docker image inspect debian:bookworm-slim >/dev/null 2>&1 ||
        timeout 120 docker pull -q debian:bookworm-slim >/dev/null 2>&1; then
        base=debian:bookworm-slim
    else
        echo "build-image: no registry; making the base from Debian's packages" >&2
        base="$(bash "$here/base-image.sh" | tail -n 1)"
    fi
elif [ "${base#l2e-base:}" != "$base" ]; then
    bash "$here/base-image.sh" "$base" >/dev/null
fi
bash "$here/stage.sh" "${build[@]}" --profile "$profile" --base "$base" >/dev/null
echo "build-image: docker build FROM $base as $tag" >&2
docker build -q --build-arg BASE="$base" -t "$tag" -f "$here/Dockerfile" "$here" >&2
# The Kubernetes manifests name the workspace version (l2e:0.1.0): tag it too.
version="$(sed -n 's/^version = "\(.*\)"$/\1/p' "$here/../Cargo.toml" | head -n 1)"
if [ "$tag" = l2e:latest ] && [ -n "$version" ]; then
    docker tag "$tag" "l2e:$version"
fi
# Prometheus for the compose file, on the same base: l2e:TAG -> l2e-prometheus:TAG.
prom_tag="${tag%:*}-prometheus:${tag##*:}"
[ "${tag#*:}" = "$tag" ] && prom_tag="$tag-prometheus"
echo "build-image: docker build FROM $base as $prom_tag" >&2
docker build -q --build-arg BASE="$base" -t "$prom_tag" "$here/prometheus" >&2
# Untagged leftovers of earlier builds of this image only (the check stage, replaced tags).
docker image prune -f --filter label=l2e.build=1 >/dev/null || true
echo "build-image: $tag ready in $((SECONDS - start)) s" >&2
echo "$tag"
