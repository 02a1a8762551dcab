# bwthumb-server Deployment. Image: built from deploy/Dockerfile (see docs/deploy.md).
# Checked by tests/deploy/check_k8s.py: probe paths/ports, BWTHUMB_* keys, CPU vs workers, and the
# termination grace period vs deadline_ms + drain_ms.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: bwthumb
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: server
spec:
  # No `replicas`: hpa.yaml owns the count (3 to 20). A fixed value here would reset the pods to it
  # on every `kubectl apply` and fight the HPA (the check refuses it while an HPA targets this).
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: bwthumb
      app.kubernetes.io/component: server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: bwthumb
        app.kubernetes.io/component: server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8081"
        prometheus.io/path: /metrics
    spec:
      # Shutdown: SIGTERM -> /readyz 503 and still serving for drain_ms (5 s: endpoints and
      # kube-proxy/ingress catch up) -> listener closed -> in-flight jobs finish, each within
      # deadline_ms (10 s) of acceptance -> exit 0. 5 + 10 + margin < 30.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: bwthumb
              app.kubernetes.io/component: server
      containers:
        - name: bwthumb
          image: registry.example.com/bwthumb:0.1.0
          imagePullPolicy: IfNotPresent
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
            # /healthz, /readyz, /metrics on their own threads (admin_port): probes and scrapes are
            # answered while slow or many upload connections hold every thread of the main port.
            - name: admin
              containerPort: 8081
              protocol: TCP
          env:
            # The image sets BWTHUMB_CONFIG=/etc/bwthumb/bwthumb.json (the ConfigMap mounted
            # below); these override single keys of it (env beats the file).
            - name: BWTHUMB_HOST
              value: "0.0.0.0"
            # workers=0 would mean "one per core of the node", not of this pod: set it to the CPU
            # request. One render job uses one core (render_threads=1).
            - name: BWTHUMB_WORKERS
              value: "2"
            - name: BWTHUMB_RENDER_THREADS
              value: "1"
            - name: BWTHUMB_DRAIN_MS
              value: "5000"
            - name: BWTHUMB_LOG_REQUESTS
              value: "true"
            # The shared store (deploy/k8s/redis.yaml): results, models and jobs shared by every
            # pod. Remove it for independent pods; an unreachable Redis only means local-only.
            - name: BWTHUMB_REDIS_URL
              value: redis://bwthumb-redis:6379
          resources:
            # CPU = workers (Guaranteed QoS: requests = limits, no CFS throttling surprises).
            # Memory: 2 running jobs x max_decoded_bytes (1 GiB) + buffered uploads (queue 16 +
            # 2 running, max_body_bytes 64 MiB each: 1.1 GiB) + cache_bytes (64 MiB) + code.
            # Uploads still being received (http_threads 32) can exceed that only with many
            # concurrent near-64 MiB bodies; the balancer's client_max_body_size bounds each.
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              cpu: "2"
              memory: 4Gi
          readinessProbe:
            # 503 while draining or when the worker pool is wedged.
            httpGet:
              path: /readyz
              port: admin
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 1
            successThreshold: 1
          livenessProbe:
            httpGet:
              path: /healthz
              port: admin
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          startupProbe:
            httpGet:
              path: /healthz
              port: admin
            periodSeconds: 1
            failureThreshold: 30
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/bwthumb
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: bwthumb-config
