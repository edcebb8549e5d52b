# A Prometheus scrape job for the l2e pods of deploy/k8s (add it under
# scrape_configs of your Prometheus): every pod annotated prometheus.io/scrape
# in namespace l2e, on its prometheus.io/port, with the cluster's token (mount
# Secret l2e-token into the Prometheus pod at /etc/l2e-token). The metrics
# endpoints are plain HTTP; the NetworkPolicy admits pods labelled
# app.kubernetes.io/name: prometheus to port 9464 only.
scrape_configs:
  - job_name: l2e
    authorization: { credentials_file: /etc/l2e-token/token }
    kubernetes_sd_configs:
      - role: pod
        namespaces: { names: [l2e] }
    relabel_configs:
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_scrape]
        regex: "true"
        action: keep
      - source_labels: [__address__, __meta_kubernetes_pod_annotation_prometheus_io_port]
        regex: '([^:]+)(?::\d+)?;(\d+)'
        replacement: $1:$2
        target_label: __address__
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_path]
        regex: (.+)
        target_label: __metrics_path__
      - source_labels: [__meta_kubernetes_pod_label_app_kubernetes_io_name]
        target_label: role
      - source_labels: [__meta_kubernetes_pod_name]
        target_label: pod
