# Voluntary disruptions (node drains, cluster upgrades) take at most one
# replica at a time, so the forecaster keeps answering while nodes rotate.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: lanercnn-server
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: lanercnn-server
