# L2E across many hosts: planner Deployment + Service, replay shards as a
# StatefulSet with volumes, a GPU learner with a checkpoint volume, actors as a
# Deployment spread over nodes taking weights over gRPC, and an evaluator.
#
#   kubectl apply -k deploy/k8s/base            # GPU learner (nvidia.com/gpu: 1)
#   kubectl apply -k deploy/k8s/overlays/cpu    # no GPU anywhere
#
# The image is l2e:latest (deploy/build-image.sh); set your registry's name under
# `images:` (or `kustomize edit set image l2e=REGISTRY/l2e:TAG`).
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
configMapGenerator:
  # Which file of deploy/configs every service runs with (CONFIG_FILE).
  - name: l2e-run
    literals:
      - CONFIG_FILE=maze-smoke.toml
  # Config overrides, the same in every service (L2E_<SECTION>_<KEY>); the shard
  # count must match the replay StatefulSet's replicas and the --replay lists.
  - name: l2e-overrides
    literals:
      - L2E_CLUSTER_REPLAY_SHARDS=2
      - L2E_SAC_DEVICE=cuda
images:
  - name: l2e
    newName: l2e
    newTag: latest
