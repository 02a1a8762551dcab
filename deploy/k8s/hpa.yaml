# Scales on CPU: a pod's CPU request equals its render workers, so 70% average utilisation means
# the workers are mostly busy; beyond that requests start to queue (and 503 when the queue is full).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: bwthumb
  minReplicas: 3
  maxReplicas: 20
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Pods
          value: 4
          periodSeconds: 30
    scaleDown:
      # Renders come in bursts: wait before giving pods back.
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
