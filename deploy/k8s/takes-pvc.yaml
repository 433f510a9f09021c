# Recorded takes (--takes-dir, docs/service.md "Takes"): motion.bvh + frames.csv per take, about
# 120 KB per second of motion at 100 Hz (≈ 0.4 GB per performer-hour). Size it for the takes a
# studio keeps on the server before fetching them (posecast-takes download) and deleting them
# (posecast-takes delete).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: posecast-takes
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
    app.kubernetes.io/part-of: posecast
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
