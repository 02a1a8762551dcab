# Backfill: thumbnails for a whole model repository with the bwthumb CLI, as an Indexed Job.
# Step by step in docs/deploy.md ("Backfill"). In short:
#   1. the PVC below (ReadWriteMany: NFS, CephFS, EFS, Filestore, ...) holds
#        /data/models/...      the models (.glb, or .gltf with their resources beside them)
#        /data/models.txt      one absolute model path per line (e.g. `find /data/models -name '*.glb'`)
#        /data/thumbs/         the outputs (created)
#   2. kubectl apply -f deploy/k8s/backfill-job.yaml
#   3. each pod (index 0..completions-1, in $JOB_COMPLETION_INDEX) takes the lines with
#      NR % SHARDS == INDEX of the list (the same split as awk 'NR % N == IDX') and runs
#      `bwthumb batch --list shard.txt /data/thumbs ...`.
# Output names: --list mode writes OUT/<model file stem>-<size>.<ext> (the folders of the list are
# not kept; add --root DIR to keep the path under DIR), so model file names must be unique within
# the list: a shard with a clash fails at once, naming both files -- docs/deploy.md shows a check.
# Restarts are cheap: batch skips every model whose outputs all exist (outputs are written to
# NAME.part and renamed, so an existing output is complete). Keep SHARDS equal to completions
# (tests/deploy/check_k8s.py checks, and runs the sharding script against awk).
# Needs Kubernetes >= 1.29 (backoffLimitPerIndex; podFailurePolicy).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: bwthumb-backfill
  labels:
    app.kubernetes.io/name: bwthumb
    app.kubernetes.io/component: backfill
spec:
  accessModes: ["ReadWriteMany"]   # every shard pod mounts it at once, possibly on different nodes
  # storageClassName: nfs-client   # a class that provides ReadWriteMany and POSIX rename()
  resources:
    requests:
      storage: 100Gi
---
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
            - name: OUT
              value: /data/thumbs
            - name: SCRATCH
              value: /scratch
            - name: SIZES
              value: "64,256"
            - name: FORMATS
              value: "png,svg"
            - name: JOBS       # models rendered at once in a pod: = its CPU
              value: "2"
          # bash only (Essential in Debian, so always in the image): no awk/coreutils assumed.
          command: ["bash", "-c"]
          args:
            - |
              set -euo pipefail
              : "${JOB_COMPLETION_INDEX:?not set: run this as an Indexed Job}"
              shard="$SCRATCH/shard-$JOB_COMPLETION_INDEX.txt"
              n=0 count=0
              # Lines NR (1-based) with NR % SHARDS == INDEX, as awk 'NR % N == IDX' would pick.
              while IFS= read -r line || [[ -n $line ]]; do
                n=$((n + 1))
                if ((n % SHARDS == JOB_COMPLETION_INDEX)); then
                  printf '%s\n' "$line"
                  count=$((count + 1))
                fi
              done <"$LIST" >"$shard"
              echo "backfill: shard $JOB_COMPLETION_INDEX of $SHARDS: $count of $n lines of $LIST" >&2
              exec bwthumb batch --list "$shard" "$OUT" --sizes "$SIZES" --formats "$FORMATS" -j "$JOBS"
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
            - name: scratch
              mountPath: /scratch
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: bwthumb-backfill
        - name: scratch
          emptyDir:
            sizeLimit: 64Mi
