# The shared volume of both backfills (backfill-job.yaml, backfill-queue-job.yaml): models, the
# model list and the thumbnails. ReadWriteMany with POSIX rename() and fsync (NFS, CephFS, EFS,
# Azure Files NFS, Filestore); see docs/deploy.md ("Backfill", storage).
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
