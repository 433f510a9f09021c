# Fan-out edges (docs/scale-out.md, "Edges"): the read side of posecast.v1 for every actor of
# the cluster, from NATS; viewers, the web gateway and bridges connect to this Service. Scaled on
# their subscribers (posecast_subscribers, through a Prometheus adapter serving it as a pods
# metric): 500 per edge keeps one edge core well within the latency budget (docs/performance.md,
# "Cluster"). Subscribers of an edge that goes away reconnect to another (the SDK does).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: posecast-edge
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-edge
    app.kubernetes.io/part-of: posecast
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-edge
  template:
    metadata:
      labels:
        app.kubernetes.io/name: posecast-edge
        app.kubernetes.io/part-of: posecast
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: posecast-edge
          image: posecast-server:latest
          imagePullPolicy: IfNotPresent
          args:
            - --role=edge
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9464
            - --tokens=/etc/posecast/secret/tokens
            - --tokens-watch-s=10
            - --log-json
            - --nats=nats://posecast-nats:4222
            - --cluster=posecast
            - --nats-user=posecast
            - --nats-password-file=/etc/posecast/nats/password
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: "1"
              memory: 64Mi
            limits:
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - {name: tokens, mountPath: /etc/posecast/secret, readOnly: true}
            - {name: nats, mountPath: /etc/posecast/nats, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tokens
          secret:
            secretName: posecast-tokens
            defaultMode: 0400
        - name: nats
          secret:
            secretName: posecast-nats
            defaultMode: 0400
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: posecast-edge
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-edge
spec:
  selector:
    app.kubernetes.io/name: posecast-edge
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: posecast-edge
  namespace: posecast
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: posecast-edge
  minReplicas: 2
  maxReplicas: 40
  metrics:
    - type: Pods
      pods:
        metric:
          name: posecast_subscribers
        target:
          type: AverageValue
          averageValue: "500"
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 600  # scaling in moves subscribers: not on every dip
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: posecast-edge
  namespace: posecast
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-edge
