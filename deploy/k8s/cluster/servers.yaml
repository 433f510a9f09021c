# Synthesis servers of the cluster (docs/scale-out.md): any number of replicas behind one
# Service: an agent may reach any of them (frames of an actor another server owns are forwarded
# to it over NATS), and an actor whose server goes away is claimed by the next frames elsewhere
# within the lease TTL (2 s). Rolling updates move actors one server at a time (a clean
# shutdown releases its leases at once); the PodDisruptionBudget keeps all but one.
# The cluster's flags come with the command-line parser's migration (docs/scale-out.md,
# "Running one"); the options they set are ServerOptions::cluster's.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: posecast-cluster-server
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-cluster-server
    app.kubernetes.io/part-of: posecast
spec:
  replicas: 2
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 1
      maxSurge: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-cluster-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: posecast-cluster-server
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
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: posecast-cluster-server
                topologyKey: kubernetes.io/hostname
      containers:
        - name: posecast-server
          image: posecast-server:latest
          imagePullPolicy: IfNotPresent
          args:
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9464
            - --advertise=$(POD_IP):50051
            - --tokens=/etc/posecast/secret/tokens
            - --tokens-watch-s=10
            - --log-json
            - --workers=$(POSECAST_WORKERS)
            - --nats=nats://posecast-nats:4222
            - --cluster=posecast
            - --kv-replicas=3
            - --nats-user=posecast
            - --nats-password-file=/etc/posecast/nats/password
            # Takes stay on the server that recorded them (ListTakes and DownloadTake reach
            # them from any server); an emptyDir loses them with the pod: mount a volume per
            # replica (a StatefulSet) where takes must outlive pods.
            - --takes-dir=/var/lib/posecast/takes
          env:
            - name: POD_IP
              valueFrom:
                fieldRef:
                  fieldPath: status.podIP
          envFrom:
            - configMapRef:
                name: posecast-server
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            failureThreshold: 3
          # ~0.025 cores per actor at 40 Hz (docs/operations.md, "Size"); the cluster's publish
          # adds little (docs/performance.md, "Cluster").
          resources:
            requests:
              cpu: "1"
              memory: 128Mi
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
            - {name: takes, mountPath: /var/lib/posecast/takes}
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
        - name: takes
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: posecast-cluster-server
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-cluster-server
spec:
  selector:
    app.kubernetes.io/name: posecast-cluster-server
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: posecast-cluster-server
  namespace: posecast
spec:
  maxUnavailable: 1  # each move costs its actors one lease TTL of poses
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-cluster-server
