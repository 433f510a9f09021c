# Prometheus scrape configuration for posecast-server (docs/operations.md, docs/metrics.md).
# Install beside alerts.yml, e.g. /etc/prometheus/prometheus.yml + /etc/prometheus/posecast-alerts.yml
# (then adjust rule_files), and check with:
#   promtool check config prometheus.yml
#
# The server exposes GET /metrics on --metrics-listen (default 127.0.0.1:9464). A frame lives a
# few milliseconds, so scrape often: rate() windows in alerts.yml and the dashboard assume a
# scrape every 5 s (they need at least two samples per window).
global:
  scrape_interval: 5s
  scrape_timeout: 4s
  evaluation_interval: 5s

rule_files:
  - alerts.yml

# Alerts go to an Alertmanager (Debian: prometheus-alertmanager, listening on :9093).
alerting:
  alertmanagers:
    - static_configs:
        - targets: ['127.0.0.1:9093']

scrape_configs:
  - job_name: posecast
    metrics_path: /metrics
    scheme: http
    static_configs:
      # One entry per posecast-server; the instance label names it on the dashboard.
      - targets: ['127.0.0.1:9464']
        labels:
          service: posecast

