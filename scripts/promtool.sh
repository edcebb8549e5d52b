#!/usr/bin/env bash
# Provides `promtool` (Prometheus' own checker of the text exposition format,
# for the metrics tests) and prints its path on the last stdout line.
#
#   promtool="$(bash scripts/promtool.sh | tail -n 1)"
#   curl -s http://127.0.0.1:9464/metrics | "$promtool" check metrics
#
# Order of preference: $PROMTOOL; promtool on PATH; otherwise the binary of
# Debian's `prometheus` package, downloaded with `apt-get download` (no root,
# nothing installed or started) and unpacked into ${L2E_CACHE}/promtool once.
# Idempotent: the unpack carries a .complete marker; work happens under a lock.
set -euo pipefail

if [ -n "${PROMTOOL:-}" ] && [ -x "$PROMTOOL" ]; then
    echo "$PROMTOOL"
    exit 0
fi
if command -v promtool >/dev/null 2>&1; then
    command -v promtool
    exit 0
fi

L2E_CACHE="${L2E_CACHE:-/var/cache/l2e}"
if ! mkdir -p "$L2E_CACHE" 2>/dev/null || [ ! -w "$L2E_CACHE" ]; then
    L2E_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    mkdir -p "$L2E_CACHE"
fi
dir="$L2E_CACHE/promtool"
bin="$dir/usr/bin/promtool"
if [ -f "$dir/.complete" ] && [ -x "$bin" ]; then
    echo "$bin"
    exit 0
fi
exec 9>"$L2E_CACHE/promtool.lock"
flock 9
if ! { [ -f "$dir/.complete" ] && [ -x "$bin" ]; }; then
    work="$(mktemp -d "$L2E_CACHE/promtool.XXXXXX")"
    trap 'rm -rf "$work"' EXIT
    (cd "$work" && apt-get download prometheus >&2) || {
        echo "apt-get download prometheus failed: install Debian's prometheus package or set PROMTOOL" >&2
        exit 1
    }
    dpkg-deb -x "$work"/prometheus_*.deb "$work/root"
    rm -rf "$dir"
    mkdir -p "$dir/usr/bin"
    mv "$work/root/usr/bin/promtool" "$bin"
    touch "$dir/.complete"
fi
echo "$bin"
