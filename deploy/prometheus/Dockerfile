# Prometheus from Debian's own package, on the same base as the l2e image (no
# registry needed: deploy/base-image.sh makes the base from Debian's packages).
# Built by deploy/build-image.sh as <name>-prometheus:<tag> beside l2e:<tag>.
ARG BASE=debian:bookworm-slim
FROM ${BASE}
LABEL l2e.build=1 org.opencontainers.image.title=l2e-prometheus
RUN set -e; \
    export DEBIAN_FRONTEND=noninteractive; \
    apt-get update -q; \
    apt-get install -y -q --no-install-recommends prometheus ca-certificates; \
    rm -rf /var/lib/apt/lists/*; \
    mkdir -p /prometheus; \
    prometheus --version
COPY prometheus.yml /etc/prometheus/l2e.yml
COPY run.sh /usr/local/bin/l2e-prometheus
RUN chmod 0755 /usr/local/bin/l2e-prometheus && touch /tmp/l2e-token && promtool check config /etc/prometheus/l2e.yml && rm /tmp/l2e-token
EXPOSE 9090
ENTRYPOINT ["/usr/local/bin/l2e-prometheus"]
