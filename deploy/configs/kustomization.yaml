# The run configs as one ConfigMap for deploy/k8s (kustomize reads files only in
# or below a kustomization's own folder, so the generator lives beside them).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
configMapGenerator:
  - name: l2e-configs
    files:
      - maze-smoke.toml
      - maze.toml
      - push-basic.toml
      - push-obstacle.toml
      - maze-her.toml
      - push-basic-her.toml
      - push-basic-subgoals.toml
      - push-obstacle-her.toml
      - push-obstacle-subgoals.toml
