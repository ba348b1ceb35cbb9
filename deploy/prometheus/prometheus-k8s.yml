# The same scrape in Kubernetes: every pod of the fusion Deployment (deploy/k8s), found through
# the headless Service `fusion-pods` (DNS A records of every pod, ready or not, so a full or
# draining instance is still watched), scraped on its HTTP port. DNS discovery, because
# Debian's Prometheus is built without the Kubernetes API discovery.
#   prometheus --config.file=deploy/prometheus/prometheus-k8s.yml
global:
  scrape_interval: 2s
  evaluation_interval: 2s

rule_files:
  - rules.yml

scrape_configs:
  - job_name: fusion
    dns_sd_configs:
      - names: ["fusion-pods.fusion.svc.cluster.local"]
        type: A
        port: 8080
        refresh_interval: 5s
