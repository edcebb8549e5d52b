# Defence in depth beside TLS and the token check: only L2E's own pods may
# reach its ports, and Prometheus (pods labelled app.kubernetes.io/name:
# prometheus, in any namespace) its metrics port.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: l2e-internal
spec:
  podSelector: {}
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/part-of: l2e
    - from:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              app.kubernetes.io/name: prometheus
      ports:
        - port: 9464
          protocol: TCP
