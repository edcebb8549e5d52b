# No GPU anywhere: the learner trains on CPU (sac.device = "cpu"), without the
# nvidia.com/gpu limit and toleration; two actors, smaller volumes. Fits a
# single-node test cluster (kind, k3s, minikube).
#
#   kubectl apply -k deploy/k8s/overlays/cpu
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
# After this overlay's configMapGenerator, so its L2E_CLUSTER_REPLAY_SHARDS counts.
components:
  - ../../components/shard-count
configMapGenerator:
  - name: l2e-overrides
    behavior: merge
    literals:
      - L2E_SAC_DEVICE=cpu
replicas:
  - name: actor
    count: 2
patches:
  - target:
      kind: Deployment
      name: learner
    patch: |-
      - op: remove
        path: /spec/template/spec/containers/0/resources/limits/nvidia.com~1gpu
      - op: remove
        path: /spec/template/spec/tolerations
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests
        value:
          cpu: "2"
          memory: 2Gi
  - target:
      kind: StatefulSet
      name: replay
    patch: |-
      - op: replace
        path: /spec/volumeClaimTemplates/0/spec/resources/requests/storage
        value: 2Gi
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests
        value:
          cpu: 500m
          memory: 1Gi
  - target:
      kind: StatefulSet
      name: actor
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests
        value:
          cpu: 500m
          memory: 512Mi
