# Voluntary disruptions (node drains, upgrades) take at most one replay shard,
# one planner and a quarter of the actors at a time; the learner is a single
# pod that resumes from its checkpoint, so a drain may move it.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: replay
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-replay
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: planner
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-planner
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: actor
spec:
  maxUnavailable: 25%
  selector:
    matchLabels:
      app.kubernetes.io/name: l2e-actor
