# L2E on one host: planner, 2 replay shards, learner, N actors, evaluator (and a
# one-shot `certs` service that makes their TLS certificates).
#
#   bash deploy/build-image.sh                        # image l2e:latest (see deploy/Dockerfile)
#   docker compose -f deploy/docker-compose.yml up -d --scale actor=2
#   docker compose -f deploy/docker-compose.yml exec learner \
#       l2e-entrypoint status --endpoint planner:50051 --endpoint replay-0:50061 \
#       --endpoint replay-1:50061 --endpoint learner:50071 --endpoint evaluator:50081
#   docker compose -f deploy/docker-compose.yml exec evaluator cat /var/lib/l2e/curves/curve.csv
#   docker compose -f deploy/docker-compose.yml down          # -v also drops the volumes (and certificates)
#
# Metrics: every service serves /metrics on port 9464 (with the token), and the
# `prometheus` service scrapes them all (actors found by DNS):
#   curl "http://$(docker compose -f deploy/docker-compose.yml port prometheus 9090)/api/v1/targets"
#
# GPU learner: add -f deploy/docker-compose.gpu.yml (an image staged on a GPU host).
# Another run config: L2E_CONFIG=./configs/maze.toml (relative to this file).
# Every service reads the same config file; L2E_<SECTION>_<KEY> variables override
# keys (here cluster.replay_shards = 2, matching the two shard services).
# Ports are published on loopback only, on free host ports: `docker compose port learner 50071`.
#
# Actors and the evaluator take weights from the learner over shared memory
# (iceoryx2): they join the learner's IPC namespace (one /dev/shm) and share its
# /tmp/iceoryx2. Each iceoryx2 publisher reserves about 100 MB of /dev/shm.
#
# Security, on by default: TLS and the shared token on every RPC.
# - TLS: the one-shot `certs` service makes a CA and a certificate for every
#   service name (`l2e certs`) into the `tls` volume the first time (it keeps
#   them afterwards); every other service mounts the volume read-only at
#   L2E_TLS_DIR and the entrypoint passes --tls-cert/--tls-key/--tls-ca.
#   Clients inside the network: `l2e-entrypoint status --endpoint ...` (or
#   `l2e status --tls-ca /etc/l2e/tls/ca.crt ...`). New certificates: `down -v`
#   or `docker volume rm <project>_tls`.
# - Token: every service checks L2E_TOKEN on every RPC but gRPC health and
#   refuses (and logs) a client without it. Set your own:
#   `L2E_TOKEN=... docker compose up`; the default below only keeps a stray
#   client off a local cluster. Ports are still published on loopback only.

x-l2e: &l2e
  image: ${L2E_IMAGE:-l2e:latest}
  build:
    context: .
    dockerfile: Dockerfile
    args:
      BASE: ${L2E_BASE_IMAGE:-debian:bookworm-slim}
  restart: on-failure
  environment: &l2e-env
    L2E_CLUSTER_REPLAY_SHARDS: "2"
    RUST_LOG: ${RUST_LOG:-info}
    OMP_WAIT_POLICY: PASSIVE
    # the shared token every service checks (and `l2e status` sends)
    L2E_TOKEN: ${L2E_TOKEN:-l2e-compose-local}
    # TLS material from the `certs` service (tls.crt, tls.key, ca.crt)
    L2E_TLS_DIR: /etc/l2e/tls
  volumes:
    - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
    - tls:/etc/l2e/tls:ro
  depends_on: &after-certs
    certs: { condition: service_completed_successfully }

x-health: &health
  interval: 5s
  timeout: 5s
  retries: 12
  start_period: 60s

services:
  # One-shot: a CA and a server certificate whose names are every service's
  # (and the actors' shared name `actor`), unless the volume already has them.
  certs:
    image: ${L2E_IMAGE:-l2e:latest}
    restart: "no"
    environment:
      RUST_LOG: ${RUST_LOG:-info}
    command:
      - bash
      - -c
      - >-
        if [ -e /tls/tls.crt ]; then echo "certs: keeping the certificates in the tls volume";
        else l2e certs --out /tls --days 825 --hosts planner,replay-0,replay-1,learner,actor,evaluator; fi
    volumes:
      - tls:/tls

  planner:
    <<: *l2e
    command:
      - planner
      - --listen=0.0.0.0:50051
      - --metrics-listen=0.0.0.0:9464
      - --config=/etc/l2e/config.toml
      - --log-format=${L2E_LOG_FORMAT:-text}
    ports: ["127.0.0.1::50051"]
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50051"]

  replay-0:
    <<: *l2e
    command:
      - replay
      - --listen=0.0.0.0:50061
      - --metrics-listen=0.0.0.0:9464
      - --shard=0
      - --data-dir=/var/lib/l2e/replay
      - --config=/etc/l2e/config.toml
      - --log-format=${L2E_LOG_FORMAT:-text}
    volumes:
      - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
      - tls:/etc/l2e/tls:ro
      - replay-0-data:/var/lib/l2e/replay
    ports: ["127.0.0.1::50061"]
    stop_grace_period: 30s
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50061"]

  replay-1:
    <<: *l2e
    command:
      - replay
      - --listen=0.0.0.0:50061
      - --metrics-listen=0.0.0.0:9464
      - --shard=1
      - --data-dir=/var/lib/l2e/replay
      - --config=/etc/l2e/config.toml
      - --log-format=${L2E_LOG_FORMAT:-text}
    volumes:
      - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
      - tls:/etc/l2e/tls:ro
      - replay-1-data:/var/lib/l2e/replay
    ports: ["127.0.0.1::50061"]
    stop_grace_period: 30s
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50061"]

  learner:
    <<: *l2e
    command:
      - learner
      - --listen=0.0.0.0:50071
      - --metrics-listen=0.0.0.0:9464
      - --replay=replay-0:50061,replay-1:50061
      - --config=/etc/l2e/config.toml
      - --checkpoint-dir=/var/lib/l2e/checkpoints
      - --resume-if-present=/var/lib/l2e/checkpoints
      - --log-format=${L2E_LOG_FORMAT:-text}
    # Owns the IPC namespace (and /dev/shm) that actors and the evaluator join.
    ipc: shareable
    shm_size: 1gb
    volumes:
      - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
      - tls:/etc/l2e/tls:ro
      - learner-checkpoints:/var/lib/l2e/checkpoints
      - iceoryx2:/tmp/iceoryx2
    ports: ["127.0.0.1::50071"]
    stop_grace_period: 60s
    depends_on:
      <<: *after-certs
      replay-0: { condition: service_healthy }
      replay-1: { condition: service_healthy }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50071"]
    # GPU: docker-compose.gpu.yml reserves one NVIDIA GPU and sets sac.device = "cuda".

  actor:
    <<: *l2e
    # `docker compose up --scale actor=N`: each replica's id is its container host name.
    command:
      - actor
      - --id=auto
      - --planner=planner:50051
      - --replay=replay-0:50061,replay-1:50061
      - --weights=shm
      - --listen=0.0.0.0:50081
      - --metrics-listen=0.0.0.0:9464
      - --config=/etc/l2e/config.toml
      - --log-format=${L2E_LOG_FORMAT:-text}
    ipc: "service:learner"
    volumes:
      - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
      - tls:/etc/l2e/tls:ro
      - iceoryx2:/tmp/iceoryx2
    ports: ["127.0.0.1::50081"]
    stop_grace_period: 30s
    depends_on:
      <<: *after-certs
      planner: { condition: service_healthy }
      replay-0: { condition: service_healthy }
      replay-1: { condition: service_healthy }
      learner: { condition: service_healthy }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50081"]

  evaluator:
    <<: *l2e
    command:
      - evaluator
      - --id=evaluator
      - --planner=planner:50051
      - --replay=replay-0:50061,replay-1:50061
      - --weights=shm
      - --curve=/var/lib/l2e/curves/curve.csv
      - --listen=0.0.0.0:50081
      - --metrics-listen=0.0.0.0:9464
      - --config=/etc/l2e/config.toml
      - --log-format=${L2E_LOG_FORMAT:-text}
    ipc: "service:learner"
    volumes:
      - ${L2E_CONFIG:-./configs/maze-smoke.toml}:/etc/l2e/config.toml:ro
      - tls:/etc/l2e/tls:ro
      - iceoryx2:/tmp/iceoryx2
      - curves:/var/lib/l2e/curves
    ports: ["127.0.0.1::50081"]
    depends_on:
      <<: *after-certs
      planner: { condition: service_healthy }
      replay-0: { condition: service_healthy }
      replay-1: { condition: service_healthy }
      learner: { condition: service_healthy }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/l2e-entrypoint", "health", "127.0.0.1:50081"]

  # Prometheus (Debian's package, built beside the l2e image by build-image.sh)
  # scraping every role's /metrics with the token: http://127.0.0.1:PORT with
  # PORT from `docker compose port prometheus 9090`.
  prometheus:
    image: ${L2E_PROMETHEUS_IMAGE:-l2e-prometheus:latest}
    build:
      context: ./prometheus
      args:
        BASE: ${L2E_BASE_IMAGE:-debian:bookworm-slim}
    restart: on-failure
    environment:
      L2E_TOKEN: ${L2E_TOKEN:-l2e-compose-local}
    ports: ["127.0.0.1::9090"]
    depends_on:
      learner: { condition: service_healthy }

volumes:
  tls:
  replay-0-data:
  replay-1-data:
  learner-checkpoints:
  iceoryx2:
  curves:
