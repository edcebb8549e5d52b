# Scrapes every l2e role of deploy/docker-compose.yml on its metrics port
# (--metrics-listen 0.0.0.0:9464), with the cluster's token (run.sh writes it
# to /tmp/l2e-token). Actors are found by DNS: the compose service name `actor`
# resolves to every replica (`--scale actor=N`).
global:
  scrape_interval: 5s
  scrape_timeout: 4s

scrape_configs:
  - job_name: planner
    authorization: { credentials_file: /tmp/l2e-token }
    static_configs: [{ targets: ["planner:9464"], labels: { role: planner } }]
  - job_name: replay
    authorization: { credentials_file: /tmp/l2e-token }
    static_configs: [{ targets: ["replay-0:9464", "replay-1:9464"], labels: { role: replay } }]
  - job_name: learner
    authorization: { credentials_file: /tmp/l2e-token }
    static_configs: [{ targets: ["learner:9464"], labels: { role: learner } }]
  - job_name: evaluator
    authorization: { credentials_file: /tmp/l2e-token }
    static_configs: [{ targets: ["evaluator:9464"], labels: { role: evaluator } }]
  - job_name: actor
    authorization: { credentials_file: /tmp/l2e-token }
    dns_sd_configs: [{ names: ["actor"], type: A, port: 9464, refresh_interval: 10s }]
    relabel_configs: [{ target_label: role, replacement: actor }]
