# gRPC from anywhere (authenticated by tokens); /metrics only from the monitoring namespace.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: posecast-server
  namespace: posecast
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: posecast-server
  policyTypes: [Ingress]
  ingress:
    - ports:
        - port: grpc
          protocol: TCP
    - from:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: monitoring
      ports:
        - port: metrics
          protocol: TCP
