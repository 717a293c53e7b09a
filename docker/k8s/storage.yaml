# Claims the Deployment and the ingest Job use.
#
# The write token is not here: a placeholder applied by `kubectl apply -k`
# would be a known token. Create it before the first apply, e.g.
#   kubectl create secret generic lanercnn-token --from-literal=token=$(openssl rand -hex 32)
# Until it exists the pods do not start (CreateContainerConfigError names it).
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
