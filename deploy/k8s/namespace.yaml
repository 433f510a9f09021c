apiVersion: v1
kind: Namespace
metadata:
  name: posecast
  labels:
    app.kubernetes.io/part-of: posecast
