# Backfill on a work queue (the Kubernetes "fine parallel processing using a work queue" pattern):
# a Redis list of model paths and a Job whose pods take models from it until it is empty. Beside
# the Indexed Job (backfill-job.yaml): pods that finish early take more work instead of idling,
# and a model that fails is recorded, not a reason to fail the Job. Step by step in
# docs/deploy.md ("Backfill on a work queue"). In short:
#   1. the PVC bwthumb-backfill (backfill-pvc.yaml) holds /data/models/..., /data/models.txt
#      (one absolute model path per line) and /data/thumbs/ (the outputs);
#   2. kubectl apply -f deploy/k8s/backfill-pvc.yaml -f deploy/k8s/backfill-queue-job.yaml
#   3. every pod's init container runs `bwthumb queue push ... --once <Job uid>`: the first one to
#      finish fills the queue from /data/models.txt (after refusing the list if two models would
#      write the same outputs), the others and any replacement pod find it filled and push nothing;
#   4. each pod then runs `bwthumb batch --queue redis://bwthumb-backfill-redis:6379/bwthumb:backfill`:
#      BLMOVE takes a model into the pod's own processing list (a pod killed mid-model loses
#      nothing: when its lease expires, another pod moves its models back), renders it, writes
#      its outputs and NAME.manifest.json (fsync'ed, renamed), records a failure in the hash
#      bwthumb:backfill:failed and in the manifest, and removes the model from its list. A pod
#      leaves (exit 0) only when the queue is empty and no live pod holds a model, so the Job
#      completes when everything is finished, with the failures listed by
#        kubectl exec deploy/bwthumb-backfill-redis -- redis-cli HGETALL bwthumb:backfill:failed
#      (or `bwthumb queue status URL`).
#   5. Rerun (new models, other sizes, a new bwthumb version): delete the Job and apply it again:
#      a new Job uid refills the queue; models whose manifest matches are skipped.
# Checked by tests/deploy/check_k8s.py; the behaviour (a worker SIGKILLed mid-run, outputs
# byte-identical to one process) by tests/deploy/queue_backfill.py (CTest backfill_queue).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: bwthumb-backfill-redis
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill-queue
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: bwthumb
      app.kubernetes.io/component: backfill-queue
  template:
    metadata:
      labels:
        app.kubernetes.io/name: bwthumb
        app.kubernetes.io/component: backfill-queue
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
          # Redis >= 6.2 (BLMOVE, LMOVE). The queue is small (one path per model) and can be refilled
          # (a new Job uid refills it; manifests make the refill cheap), so no persistence.
          image: redis:7.0
          args: ["--save", "", "--appendonly", "no", "--protected-mode", "no"]
          ports:
            - name: redis
              containerPort: 6379
          readinessProbe:
            tcpSocket:
              port: redis
            periodSeconds: 2
          resources:
            requests:
              cpu: 100m
              memory: 256Mi
            limits:
              memory: 256Mi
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
  name: bwthumb-backfill-redis
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill-queue
spec:
  selector:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill-queue
  ports:
    - name: redis
      port: 6379
      targetPort: redis
---
apiVersion: batch/v1
kind: Job
metadata:
  name: bwthumb-backfill-queue
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill
spec:
  # No completions: work-queue mode. The Job is complete once a pod has exited 0 and all have
  # ended; a pod exits 0 only when the queue is drained and no live pod holds a model.
  parallelism: 4          # pods rendering at a time (each uses 2 cores)
  # Pods that crash, are OOM-killed or lose their node are replaced (their models return to the
  # queue when their lease expires); exit 2 (bad arguments) would repeat in every pod: fail the
  # Job at once. Models that fail do not fail pods (recorded in bwthumb:backfill:failed).
  backoffLimit: 6
  podFailurePolicy:
    rules:
      - action: FailJob
        onExitCodes:
          containerName: bwthumb
          operator: In
          values: [2]
      - action: Ignore    # evictions, preemption, node drains: not the pod's fault
        onPodConditions:
          - type: DisruptionTarget
  ttlSecondsAfterFinished: 604800
  template:
    metadata:
      labels:
        app.kubernetes.io/name: bwthumb
        app.kubernetes.io/component: backfill
    spec:
      restartPolicy: Never
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      initContainers:
        - name: fill
          image: registry.example.com/bwthumb:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: QUEUE
              value: redis://bwthumb-backfill-redis:6379/bwthumb:backfill
            - name: LIST
              value: /data/models.txt
            - name: MODELS
              value: /data/models
            - name: JOB_UID       # once per Job: a rerun (a new Job) refills the queue
              valueFrom:
                fieldRef:
                  fieldPath: metadata.labels['batch.kubernetes.io/controller-uid']
          command: ["bwthumb"]
          args: ["queue", "push", "$(QUEUE)", "--list", "$(LIST)", "--root", "$(MODELS)", "--once", "$(JOB_UID)"]
          resources:
            requests:
              cpu: 100m
              memory: 256Mi
            limits:
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
              readOnly: true
      containers:
        - name: bwthumb
          image: registry.example.com/bwthumb:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: QUEUE
              value: redis://bwthumb-backfill-redis:6379/bwthumb:backfill
            - name: MODELS      # --root: outputs mirror the model paths under it
              value: /data/models
            - name: OUT
              value: /data/thumbs
            - name: SIZES
              value: "64,256"
            - name: FORMATS
              value: "png,svg"
            - name: JOBS        # models rendered at once in a pod: = its CPU
              value: "2"
            - name: LEASE_SECONDS  # a silent pod's models go back to the queue after this
              value: "60"
          command: ["bwthumb"]
          args: ["batch", "--queue", "$(QUEUE)", "--root", "$(MODELS)", "$(OUT)", "--sizes", "$(SIZES)",
                 "--formats", "$(FORMATS)", "-j", "$(JOBS)", "--lease-seconds", "$(LEASE_SECONDS)",
                 "--progress-seconds", "60"]
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              cpu: "2"
              memory: 4Gi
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
          persistentVolumeClaim:
            claimName: bwthumb-backfill
