# Backfill: thumbnails for a whole model repository with the bwthumb CLI, as an Indexed Job.
# Step by step in docs/deploy.md ("Backfill"). In short:
#   1. the PVC of backfill-pvc.yaml (ReadWriteMany: NFS, CephFS, EFS, Filestore, ...) holds
#        /data/models/...      the models (.glb, or .gltf with their resources beside them)
#        /data/models.txt      one absolute model path per line (e.g. `find /data/models -name '*.glb'`)
#        /data/thumbs/         the outputs (created)
#   2. kubectl apply -f deploy/k8s/backfill-pvc.yaml -f deploy/k8s/backfill-job.yaml
#   3. each pod (index 0..completions-1, in $JOB_COMPLETION_INDEX) runs
#      `bwthumb batch --list /data/models.txt --root /data/models --shard INDEX/SHARDS /data/thumbs ...`:
#      it reads the whole list, refuses it (exit 2, naming both) if two models anywhere in it would
#      write the same outputs, then renders the models k (0-based) with k % SHARDS == INDEX.
# Output names: --root makes them mirror the path under /data/models
# (/data/thumbs/Box/glTF-Binary/Box-64.png), so models of the same name in different folders never
# clash; only Box.gltf beside Box.glb in one folder would, and is refused before any work.
# Restarts are cheap: beside each output set batch writes NAME.manifest.json (input SHA-256,
# options, engine version, output SHA-256s); a model whose manifest matches is skipped, anything
# missing, changed or damaged is rendered again. Outputs and manifests are fsync'ed and renamed.
# Keep SHARDS equal to completions (tests/deploy/check_k8s.py checks).
# Needs Kubernetes >= 1.29 (backoffLimitPerIndex; podFailurePolicy). The work-queue alternative,
# which balances uneven models and records failures instead of failing: backfill-queue-job.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: bwthumb-backfill
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill
spec:
  completionMode: Indexed
  completions: 8        # = SHARDS below: the list is cut into 8 shards
  parallelism: 4        # shards rendering at a time (each uses 2 cores)
  # A pod that crashes or is evicted is retried (the retry skips what is already done). A pod that
  # exits 1 (some models are invalid: listed on its stderr as "failed: MODEL: reason") or 2 (bad
  # arguments) would fail the same way again: that index is marked failed at once instead.
  backoffLimitPerIndex: 3
  podFailurePolicy:
    rules:
      - action: FailIndex
        onExitCodes:
          containerName: bwthumb
          operator: In
          values: [1, 2]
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
        fsGroup: 10001          # outputs on the volume are written as this group
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: bwthumb
          image: registry.example.com/bwthumb:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "8"
            - name: LIST
              value: /data/models.txt
            - name: MODELS     # --root: outputs mirror the model paths under it
              value: /data/models
            - name: OUT
              value: /data/thumbs
            - name: SIZES
              value: "64,256"
            - name: FORMATS
              value: "png,svg"
            - name: JOBS       # models rendered at once in a pod: = its CPU
              value: "2"
          # bash only (Essential in Debian, so always in the image): it refuses to run outside an
          # Indexed Job rather than render the whole list in every pod.
          command: ["bash", "-c"]
          args:
            - |
              set -euo pipefail
              : "${JOB_COMPLETION_INDEX:?not set: run this as an Indexed Job}"
              exec bwthumb batch --list "$LIST" --root "$MODELS" --shard "$JOB_COMPLETION_INDEX/$SHARDS" "$OUT" \
                --sizes "$SIZES" --formats "$FORMATS" -j "$JOBS" --progress-seconds 60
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
