# posecast-server options that are not secrets (posecast-server --help, docs/service.md).
# deployment.yaml passes them as flags; change them and restart the Deployment
# (kubectl -n posecast rollout restart deployment/posecast-server).
apiVersion: v1
kind: ConfigMap
metadata:
  name: posecast-server
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
data:
  # Synthesis threads: match the CPU request (docs/operations.md#size).
  POSECAST_WORKERS: "2"
  POSECAST_MAX_ACTORS: "64"
  # Per-subscriber queue (poses) and the SIGTERM drain budget.
  POSECAST_QUEUE_SIZE: "32"
  POSECAST_SHUTDOWN_GRACE_MS: "5000"
  POSECAST_LOG_LEVEL: "info"
