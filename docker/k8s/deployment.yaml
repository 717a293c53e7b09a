# LaneRCNN forecasting replicas. Each pod serves the map store release that
# /data/current pointed at when it started (the `lanercnn-maps` claim,
# published by the Job in ingest-job.yaml; a rollout moves pods to a newer
# release) and the model from the `lanercnn-models` claim.
#
# Readiness and liveness use the kubelet's native gRPC probe (Kubernetes >=
# 1.24) against grpc.health.v1: a pod is Ready only once its store is open
# and its model loaded and warm, and turns NOT_SERVING when it drains.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: lanercnn-server
  labels:
    app.kubernetes.io/name: lanercnn-server
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: lanercnn-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lanercnn-server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # drain_timeout_seconds (30) + the preStop pause + margin.
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: server
          image: lanercnn-server:latest
          imagePullPolicy: IfNotPresent
          args:
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9090
            - --store=/data/current
            - --read-only
            - --weights=/models/lanercnn_interaction.safetensors
            - --auth-token-file=/etc/lanercnn/token
            - --log-format=json
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9090
          # The server sizes its worker pool from the CPU limit (the cgroup
          # quota), not from the node's cores.
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 4Gi
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 60   # Up to 5 minutes to load and warm the model.
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          lifecycle:
            preStop:
              # Let the endpoint removal reach the load balancers before the
              # SIGTERM drain starts refusing new calls.
              exec:
                command: ["/bin/sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: maps
              mountPath: /data
              readOnly: true
            - name: models
              mountPath: /models
              readOnly: true
            - name: token
              mountPath: /etc/lanercnn
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: maps
          persistentVolumeClaim:
            claimName: lanercnn-maps
            readOnly: true
        - name: models
          persistentVolumeClaim:
            claimName: lanercnn-models
            readOnly: true
        - name: token
          secret:
            secretName: lanercnn-token
            items:
              - key: token
                path: token
        - name: tmp
          emptyDir: {}
