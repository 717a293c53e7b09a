# Map ingestion: writes maps into the store file on the `lanercnn-maps` claim
# with lanercnn-map (the same importers and code path as
# MapService.IngestMap). Replicas mount the claim read-only and see a new
# map version within --map-refresh-seconds.
#
# SQLite needs a filesystem with working locks: on network storage that does
# not provide them, run this Job while no replica is up, or write a fresh
# file and roll the Deployment (kubectl rollout restart deployment/lanercnn-server).
apiVersion: batch/v1
kind: Job
metadata:
  name: lanercnn-ingest-demo
spec:
  backoffLimit: 2
  ttlSecondsAfterFinished: 3600
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: ingest
          image: lanercnn-server:latest
          command: ["lanercnn-map"]
          args: ["ingest", "--db", "/data/maps.db", "/usr/share/lanercnn/demo_intersection.osm"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: maps
              mountPath: /data
      volumes:
        - name: maps
          persistentVolumeClaim:
            claimName: lanercnn-maps
