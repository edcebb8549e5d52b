# One image for every L2E role (planner, replay, learner, actor, evaluator, the
# l2e CLI); the entrypoint picks the role from the command (deploy/entrypoint.sh).
#
# The binaries are built on the host and staged with their libraries (libtorch)
# by deploy/stage.sh; the build context is deploy/:
#
#   # offline (this machine): a base image made from Debian's packages
#   bash deploy/base-image.sh                    # -> l2e-base:bookworm
#   bash deploy/stage.sh --build                 # -> deploy/.stage
#   docker build --build-arg BASE=l2e-base:bookworm -t l2e:latest -f deploy/Dockerfile deploy
#
#   # a connected machine: the ordinary Debian image
#   bash deploy/stage.sh --build --base debian:bookworm-slim
#   docker build -t l2e:latest -f deploy/Dockerfile deploy
#
# On a GPU host scripts/libtorch.sh provides a CUDA torch; stage.sh then stages
# its libraries (the driver's come from the NVIDIA container toolkit at run time).
# The base must be glibc-compatible with the host the binaries were built on
# (Debian bookworm here).
ARG BASE=debian:bookworm-slim

# Stage 1: the staged files on the base, checked: every binary must resolve all
# of its libraries with the base's own loader, and start.
FROM ${BASE} AS check
LABEL l2e.build=1
COPY .stage/rootfs/ /
COPY entrypoint.sh /usr/local/bin/l2e-entrypoint
RUN set -e; \
    chmod 0755 /usr/local/bin/l2e-entrypoint; \
    for b in /usr/local/bin/l2e /usr/local/bin/l2e-planner /usr/local/bin/l2e-replay /usr/local/bin/l2e-learner /usr/local/bin/l2e-bench-learner /usr/local/bin/l2e-actor; do \
        [ -e "$b" ] || { echo "note: $b is not in the stage" >&2; continue; }; \
        if ldd "$b" | grep 'not found'; then echo "$b: unresolved libraries" >&2; exit 1; fi; \
        "$b" --version; \
    done; \
    echo ok >/l2e-image-checked

# Stage 2: the runtime image.
FROM ${BASE} AS runtime
LABEL l2e.build=1 \
    org.opencontainers.image.title=l2e \
    org.opencontainers.image.description="L2E distributed RL training: planner, replay, learner, actor, evaluator, CLI"
# Depending on the check keeps BuildKit from skipping it.
COPY --from=check /l2e-image-checked /usr/local/share/l2e/image-checked
COPY .stage/rootfs/ /
COPY entrypoint.sh /usr/local/bin/l2e-entrypoint
COPY configs/ /etc/l2e/configs/
RUN chmod 0755 /usr/local/bin/l2e-entrypoint \
    && mkdir -p /var/lib/l2e /tmp/iceoryx2 \
    && chmod 1777 /tmp/iceoryx2
ENV OMP_WAIT_POLICY=PASSIVE \
    RUST_LOG=info
WORKDIR /var/lib/l2e
# planner, replay, learner, actor/evaluator status
EXPOSE 50051 50061 50071 50081
ENTRYPOINT ["/usr/local/bin/l2e-entrypoint"]
CMD ["help"]
