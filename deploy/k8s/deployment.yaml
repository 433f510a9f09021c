# posecast-server on Kubernetes (docs/operations.md#kubernetes). Image: build
# deploy/container/Containerfile and push it where the cluster pulls from.
#
# One replica on purpose: an actor's synthesiser state, its publisher and its subscribers live
# in one process, so replicas behind one Service would split an actor's agent and viewers.
# Scale out by sharding actors over several Deployments (one Service each).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: posecast-server
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-server
    app.kubernetes.io/part-of: posecast
spec:
  replicas: 1
  strategy:
    type: Recreate  # never two servers for the same actors
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: posecast-server
        app.kubernetes.io/part-of: posecast
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # SIGTERM drains within POSECAST_SHUTDOWN_GRACE_MS (5 s); leave headroom before SIGKILL.
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: posecast-server
          image: posecast-server:latest
          imagePullPolicy: IfNotPresent
          args:
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9464
            - --tokens=/etc/posecast/secret/tokens
            # An updated posecast-tokens Secret reaches the mounted file within about a minute;
            # the server then reloads it by itself (docs/operations.md, "Rotating a token").
            - --tokens-watch-s=10
            - --log-json
            - --log-level=$(POSECAST_LOG_LEVEL)
            - --workers=$(POSECAST_WORKERS)
            - --max-actors=$(POSECAST_MAX_ACTORS)
            - --queue-size=$(POSECAST_QUEUE_SIZE)
            - --shutdown-grace-ms=$(POSECAST_SHUTDOWN_GRACE_MS)
            # Applied calibrations survive restarts and rescheduling (state-pvc.yaml).
            - --state-dir=/var/lib/posecast/state
            # Recorded takes (takes-pvc.yaml; posecast-takes download fetches them).
            - --takes-dir=/var/lib/posecast/takes
            # A corpus database instead of the embedded one: mount it (volume below) and add
            # - --db=/var/lib/posecast/db/cmu.pcdb
          envFrom:
            - configMapRef:
                name: posecast-server
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # grpc.health.v1 (service ""): NOT_SERVING while the database and the synthesis
          # model load and while draining. Kubelet gRPC probes are plaintext: with --tls-cert,
          # probe httpGet /readyz and /healthz on the metrics port instead.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60  # up to 2 minutes to load a large database
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # Measured with posecast-bench (docs/operations.md#size): 16 actors x 2 subscribers
          # at 40 Hz take 0.43 cores and 62 MiB RSS with the embedded database (~0.025 cores
          # and ~0.6 MiB per actor over a 52 MiB base). A memory-mapped corpus database adds
          # the part of the file it touches. The request below is twice the measured CPU of 16
          # actors, for latency headroom. No CPU limit: CFS throttling shows up directly as
          # latency tails.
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
            - name: tokens
              mountPath: /etc/posecast/secret
              readOnly: true
            - name: tmp
              mountPath: /tmp
            - name: state
              mountPath: /var/lib/posecast/state
            - name: takes
              mountPath: /var/lib/posecast/takes
      volumes:
        - name: tokens
          secret:
            secretName: posecast-tokens
            defaultMode: 0440
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        - name: state
          persistentVolumeClaim:
            claimName: posecast-state
        - name: takes
          persistentVolumeClaim:
            claimName: posecast-takes
        # - name: db
        #   persistentVolumeClaim:
        #     claimName: posecast-db   # mount at /var/lib/posecast/db, readOnly: true
