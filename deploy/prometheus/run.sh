#!/bin/bash
# Starts Prometheus on the l2e scrape configuration. The services' metrics
# endpoints need the cluster's token: it comes from L2E_TOKEN_FILE, else from
# L2E_TOKEN, and is written where the scrape configuration's credentials_file
# points (Prometheus reads no environment variables in its configuration).
set -euo pipefail
token_file=/tmp/l2e-token
if [ -n "${L2E_TOKEN_FILE:-}" ]; then
    cp "$L2E_TOKEN_FILE" "$token_file"
elif [ -n "${L2E_TOKEN:-}" ]; then
    printf '%s' "$L2E_TOKEN" >"$token_file"
else
    echo "l2e-prometheus: no L2E_TOKEN_FILE or L2E_TOKEN; scraping without a token" >&2
    : >"$token_file"
fi
exec prometheus \
    --config.file=/etc/prometheus/l2e.yml \
    --storage.tsdb.path=/prometheus \
    --web.listen-address=0.0.0.0:9090 \
    "$@"
