# Prometheus (Debian's prometheus 2.42) scraping fusion-serve instances and HAProxy.
# Targets come from files beside this one (file_sd: targets/fusion*.json, targets/haproxy*.json,
# each [{"targets": ["HOST:PORT", ...]}], the instances' HTTP ports and HAProxy's stats port),
# so instances come and go without a restart. Kubernetes: prometheus-k8s.yml.
#   prometheus --config.file=deploy/prometheus/prometheus.yml
global:
  scrape_interval: 2s        # a real-time service: a full instance shows within seconds
  evaluation_interval: 2s

rule_files:
  - rules.yml

scrape_configs:
  - job_name: fusion
    file_sd_configs:
      - files: ["targets/fusion*.json"]
        refresh_interval: 5s
  - job_name: haproxy
    file_sd_configs:
      - files: ["targets/haproxy*.json"]
        refresh_interval: 5s
