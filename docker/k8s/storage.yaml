# Claims the Deployment and the ingest Job use, and the write token.
# Pick a storage class whose volumes can be mounted by every replica
# (ReadOnlyMany for the pods; the Job mounts the maps claim read-write).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lanercnn-maps
spec:
  accessModes: ["ReadWriteOnce", "ReadOnlyMany"]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lanercnn-models
spec:
  accessModes: ["ReadOnlyMany"]
  resources:
    requests:
      storage: 1Gi
---
# Replace the value (kubectl create secret generic lanercnn-token
# --from-literal=token=$(openssl rand -hex 32)); this placeholder is not a
# usable token.
apiVersion: v1
kind: Secret
metadata:
  name: lanercnn-token
type: Opaque
stringData:
  token: replace-me
