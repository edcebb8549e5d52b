# The paper's maze (deploy/configs/maze.toml) on a GPU learner with 16 actors
# spread over the nodes and larger shard volumes.
#
#   kubectl apply -k deploy/k8s/overlays/paper-maze
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
# After this overlay's configMapGenerator, so its L2E_CLUSTER_REPLAY_SHARDS counts.
components:
  - ../../components/shard-count
configMapGenerator:
  - name: l2e-run
    behavior: merge
    literals:
      - CONFIG_FILE=maze.toml
replicas:
  - name: actor
    count: 16
patches:
  - target:
      kind: StatefulSet
      name: replay
    patch: |-
      - op: replace
        path: /spec/volumeClaimTemplates/0/spec/resources/requests/storage
        value: 100Gi
