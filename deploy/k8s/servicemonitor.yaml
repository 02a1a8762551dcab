# Prometheus Operator: scrape /metrics of every bwthumb pod on the admin listener (own threads, so
# scrapes are answered while uploads hold the main port). Needs the port named `admin` in
# service.yaml. Checked by tests/deploy/check_k8s.py.
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: server
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: bwthumb
      app.kubernetes.io/component: server
  endpoints:
    - port: admin
      path: /metrics
      interval: 15s
      scrapeTimeout: 5s
