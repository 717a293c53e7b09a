# Scale on CPU: the forecaster is CPU-bound (the engine uses every core its
# worker pool is given), so CPU utilisation tracks load closely. Scale-down
# is slowed so a drain of in-flight requests is never rushed.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: lanercnn-server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: lanercnn-server
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 30
      policies:
        - type: Pods
          value: 2
          periodSeconds: 60
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 120
