# The server's state directory (--state-dir, docs/service.md "State"): every applied actor
# calibration, a few kilobytes each, so that a restarted or rescheduled pod gives each performer
# back the body they calibrated. ReadWriteOnce is enough: one replica, Recreate strategy.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: posecast-state
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
    app.kubernetes.io/part-of: posecast
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 64Mi
