# gRPC for agents, renderers and game clients outside the cluster (LoadBalancer), and the
# metrics port inside it only (ClusterIP; Prometheus scrapes the pods via their annotations).
apiVersion: v1
kind: Service
metadata:
  name: posecast-server
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
spec:
  type: LoadBalancer
  selector:
    app.kubernetes.io/name: posecast-server
  # Long-lived streams: keep a client on the pod it started with.
  sessionAffinity: ClientIP
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
---
apiVersion: v1
kind: Service
metadata:
  name: posecast-server-metrics
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9464"
    prometheus.io/path: /metrics
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: posecast-server
  ports:
    - name: metrics
      port: 9464
      targetPort: metrics
      protocol: TCP
