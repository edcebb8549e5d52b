# The shard count, set once: L2E_CLUSTER_REPLAY_SHARDS of the l2e-overrides
# ConfigMap becomes the replay StatefulSet's replicas (the services read the
# same variable as cluster.replay_shards, and the entrypoint expands
# `--replay=auto` from it). List this component in every kustomization that
# changes the count, after the change (see overlays/cpu).
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
replacements:
  - source:
      kind: ConfigMap
      name: l2e-overrides
      fieldPath: data.L2E_CLUSTER_REPLAY_SHARDS
    targets:
      - select:
          kind: StatefulSet
          name: replay
        fieldPaths:
          - spec.replicas
