# L2E across many hosts: planner Deployment + Service, replay shards as a
# StatefulSet with volumes, a GPU learner with a checkpoint volume, actors as a
# Deployment spread over nodes taking weights over gRPC, and an evaluator.
#
#   kubectl apply -k deploy/k8s/base            # GPU learner (nvidia.com/gpu: 1)
#   kubectl apply -k deploy/k8s/overlays/cpu    # no GPU anywhere
#
# Security: TLS and the shared token on every RPC. Before rendering, make the
# files the generators below read (kept out of git, see deploy/README.md):
#
#   l2e certs --out deploy/k8s/base/tls \
#       --hosts 'planner,*.replay.l2e,learner,evaluator'
#   tr -dc A-Za-z0-9 </dev/urandom | head -c 40 >deploy/k8s/base/token
#
# The image is l2e:0.1.0, the workspace version (deploy/build-image.sh tags it
# beside l2e:latest); set your registry's name under `images:` (or
# `kustomize edit set image l2e=REGISTRY/l2e:TAG`).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: l2e
labels:
  - pairs:
      app.kubernetes.io/part-of: l2e
    includeTemplates: true
resources:
  - namespace.yaml
  - ../../configs
  - planner.yaml
  - replay.yaml
  - learner.yaml
  - actor.yaml
  - evaluator.yaml
  - network-policy.yaml
  - disruption.yaml
configMapGenerator:
  # Which file of deploy/configs every service runs with (CONFIG_FILE).
  # How the entrypoint names shard {i} for `--replay=auto`: its pod behind the
  # replay headless Service, namespace-qualified so that one wildcard
  # certificate name (*.replay.l2e) covers any number of shards.
  - name: l2e-run
    literals:
      - CONFIG_FILE=maze-smoke.toml
      - L2E_SHARD_ENDPOINT=replay-{i}.replay.l2e:50061
  # Config overrides, the same in every service (L2E_<SECTION>_<KEY>).
  # L2E_CLUSTER_REPLAY_SHARDS is the one shard-count setting: the shard-count
  # component below copies it into the replay StatefulSet's replicas, and the
  # entrypoint expands `--replay=auto` into replay-0.replay.l2e:50061 ... for it.
  # Change it in an overlay (configMapGenerator, behavior: merge) that lists
  # the component too, as overlays/cpu and overlays/paper-maze do.
  - name: l2e-overrides
    literals:
      - L2E_CLUSTER_REPLAY_SHARDS=2
      - L2E_SAC_DEVICE=cuda
# Secrets every pod needs (kustomize fails while a file is missing).
secretGenerator:
  # TLS: every server presents tls.crt/tls.key and every client trusts ca.crt;
  # mounted at /etc/l2e/tls (L2E_TLS_DIR).
  - name: l2e-tls
    type: kubernetes.io/tls
    files:
      - tls/tls.crt
      - tls/tls.key
      - tls/ca.crt
  # The shared token (L2E_TOKEN in every pod).
  - name: l2e-token
    files:
      - token
components:
  - ../components/shard-count
images:
  - name: l2e
    newName: l2e
    newTag: 0.1.0
