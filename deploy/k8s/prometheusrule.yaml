# Prometheus Operator alerts for bwthumb-server. Every metric named here is one that
# server/src/metrics.cpp exports (tests/deploy/check_k8s.py checks), scraped by servicemonitor.yaml.
# Thresholds follow config/bwthumb.json: deadline_ms 10 s (p99 alert at half of it); the queue
# alert divides by bwthumb_queue_capacity (the pod's configured queue).
apiVersion: monitoring.coreos.com/v1
kind: PrometheusRule
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: server
spec:
  groups:
    - name: bwthumb
      rules:
        - alert: BwthumbHighErrorRate
          # Server errors other than 503 (busy, its own alert): 500 (a bug) and 504 (deadline).
          expr: |
            sum(rate(bwthumb_requests_total{route="/v1/thumbnails",status=~"5..",status!="503"}[5m]))
              / sum(rate(bwthumb_requests_total{route="/v1/thumbnails"}[5m])) > 0.01
          for: 10m
          labels:
            severity: page
          annotations:
            summary: More than 1% of thumbnail requests fail with 500 or 504.
            description: >-
              504 means a render exceeded deadline_ms (models too heavy for the pods, or CPU
              throttling); 500 is a bug: see the request logs (status, request_id, model hash).
        - alert: BwthumbHighP99Latency
          expr: |
            histogram_quantile(0.99,
              sum by (le) (rate(bwthumb_request_duration_seconds_bucket{route="/v1/thumbnails"}[5m]))) > 5
          for: 15m
          labels:
            severity: warn
          annotations:
            summary: p99 of POST /v1/thumbnails above 5 s (half of deadline_ms).
            description: Requests wait in the queue or renders got slower; check queue depth and CPU.
        - alert: BwthumbQueueSaturated
          # bwthumb_queue_capacity is the pod's configured queue.
          expr: |
            max by (pod) (bwthumb_queue_depth / bwthumb_queue_capacity) > 0.8
          for: 5m
          labels:
            severity: warn
          annotations:
            summary: A pod's render queue is more than 80% full for 5 minutes.
            description: >-
              The HPA scales on CPU; a queue that stays full means it cannot keep up (maxReplicas
              reached, or pods pending). Beyond the queue, requests get 503.
        - alert: BwthumbWorkersSaturated
          expr: |
            sum(bwthumb_inflight_jobs) / sum(bwthumb_workers) > 0.95
          for: 15m
          labels:
            severity: info
          annotations:
            summary: Every render worker has been busy for 15 minutes.
        - alert: BwthumbHigh503Rate
          expr: |
            sum(rate(bwthumb_requests_total{route="/v1/thumbnails",status="503"}[5m]))
              / sum(rate(bwthumb_requests_total{route="/v1/thumbnails"}[5m])) > 0.05
          for: 10m
          labels:
            severity: page
          annotations:
            summary: More than 5% of thumbnail requests are refused as busy (503).
            description: >-
              Load exceeds workers + queue of the ready pods. Clients get Retry-After; add pods
              (HPA maxReplicas) or CPU.
        - alert: BwthumbPodNotReady
          expr: |
            min by (pod) (bwthumb_ready) == 0
          for: 5m
          labels:
            severity: warn
          annotations:
            summary: A pod has reported not ready (draining or a wedged worker pool) for 5 minutes.
        - alert: BwthumbSharedStoreDown
          expr: |
            min by (pod) (bwthumb_shared_store_up) == 0
          for: 5m
          labels:
            severity: warn
          annotations:
            summary: A pod has served local-only for 5 minutes (its shared store, redis_url, is unreachable).
            description: >-
              Requests still succeed, but results, models and jobs are not shared: hit ratio and
              job visibility across pods drop. Check deploy/k8s/redis.yaml (bwthumb-redis); the
              pods reconnect on their own once it answers.
