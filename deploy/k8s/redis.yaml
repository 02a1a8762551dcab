# The shared store of the bwthumb Deployment (config redis_url; docs/deploy.md, "Several instances
# sharing Redis"): the second level of the result cache, the models and the job queue, so that a
# result rendered on one pod is a hit on every pod and any pod runs and answers any job.
# Best-effort by design (docs/decisions.md D-server-shared-1): when this pod is gone the bwthumb
# pods serve local-only (one warning each, bwthumb_shared_store_up 0) and share again once it is
# back. No persistence: what it holds is a cache plus job records of at most job_ttl_ms; models
# PUT while it was down or lost with it must be PUT again (clients do that on a 404).
# maxmemory with volatile-lru: results and job records carry TTLs and are evicted first; models
# have none and are not evicted (a write beyond maxmemory then fails and is counted, the model
# stays local). Size maxmemory for the models you store plus a working set of results.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: bwthumb-redis
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: shared-store
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: bwthumb
      app.kubernetes.io/component: shared-store
  template:
    metadata:
      labels:
        app.kubernetes.io/name: bwthumb
        app.kubernetes.io/component: shared-store
    spec:
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 999
        runAsGroup: 999
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: redis
          image: redis:7.0
          args: ["--save", "", "--appendonly", "no", "--protected-mode", "no",
                 "--maxmemory", "1536mb", "--maxmemory-policy", "volatile-lru"]
          ports:
            - name: redis
              containerPort: 6379
          readinessProbe:
            tcpSocket:
              port: redis
            periodSeconds: 2
          resources:
            requests:
              cpu: 250m
              memory: 2Gi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          emptyDir:
            sizeLimit: 64Mi
---
apiVersion: v1
kind: Service
metadata:
  name: bwthumb-redis
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: shared-store
spec:
  selector:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: shared-store
  ports:
    - name: redis
      port: 6379
      targetPort: redis
