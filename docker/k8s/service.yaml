# Two Services for the replicas:
#  * lanercnn-server: a ClusterIP for gRPC-aware proxies and meshes (Envoy,
#    Linkerd, Istio), which balance per request;
#  * lanercnn-server-headless: one DNS record per ready pod, for clients that
#    balance themselves (target "dns:///lanercnn-server-headless:50051" with
#    the round_robin policy). kube-proxy alone balances per connection, and
#    gRPC keeps one long-lived connection, so without either every call of a
#    client lands on one pod.
apiVersion: v1
kind: Service
metadata:
  name: lanercnn-server
  labels:
    app.kubernetes.io/name: lanercnn-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: lanercnn-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
      appProtocol: http
---
apiVersion: v1
kind: Service
metadata:
  name: lanercnn-server-headless
  labels:
    app.kubernetes.io/name: lanercnn-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: lanercnn-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
