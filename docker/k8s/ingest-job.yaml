# Map delivery: publishes a new immutable release of the map store on the
# `lanercnn-maps` claim with `lanercnn-map publish` (the same importers and
# code path as MapService.IngestMap). The release is a new file named by its
# content (/data/releases/maps-<sha256>.db), made from a copy of the current
# one, sealed, and only then linked as /data/current by an atomic rename.
# Nothing is ever written into a file a replica has open: replicas open
# /data/current read-only and hold the release it pointed at until they
# restart, so re-ingesting cannot corrupt what they read (SQLite's immutable
# mode requires exactly that). Roll the replicas onto the new release with
#   kubectl rollout restart deployment/lanercnn-server
# (maxUnavailable 0: new pods are Ready before old ones go). The newest
# releases besides the current one stay for replicas still reading them
# (--keep; deleting an open one is safe, its readers keep their descriptor).
#
# Models reach /models the same way: a new weights file per release, named by
# its content, never overwritten in place; point the Deployment's --weights
# (or the model repository's next version directory) at it and roll out.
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
          args: ["publish", "--root", "/data", "/usr/share/lanercnn/demo_intersection.osm"]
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
