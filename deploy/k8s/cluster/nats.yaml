# NATS with JetStream, three replicas (a StatefulSet: stable names for the routes, a volume each
# for the JetStream store). The cluster's key-value buckets are created with 3 replicas
# (kv_replicas), so they survive the loss of one NATS pod; a PodDisruptionBudget keeps two.
apiVersion: v1
kind: ConfigMap
metadata:
  name: posecast-nats
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-nats
    app.kubernetes.io/part-of: posecast
data:
  nats.conf: |
    port: 4222
    http_port: 8222
    server_name: $POD_NAME
    jetstream {
      store_dir: /data/jetstream
      max_file_store: 8G
    }
    cluster {
      name: posecast
      port: 6222
      routes: [
        nats://posecast-nats-0.posecast-nats-routes:6222
        nats://posecast-nats-1.posecast-nats-routes:6222
        nats://posecast-nats-2.posecast-nats-routes:6222
      ]
    }
    # One user for the posecast nodes; its password comes from the posecast-nats Secret.
    authorization {
      users: [ { user: posecast, password: $POSECAST_NATS_PASSWORD } ]
    }
---
apiVersion: v1
kind: Service
metadata:
  name: posecast-nats-routes
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-nats
spec:
  clusterIP: None  # the StatefulSet's stable names for the routes
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: posecast-nats
  ports:
    - name: routes
      port: 6222
---
apiVersion: v1
kind: Service
metadata:
  name: posecast-nats
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-nats
spec:
  selector:
    app.kubernetes.io/name: posecast-nats
  ports:
    - name: client
      port: 4222
    - name: monitor
      port: 8222
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: posecast-nats
  namespace: posecast
  labels:
    app.kubernetes.io/name: posecast-nats
    app.kubernetes.io/part-of: posecast
spec:
  serviceName: posecast-nats-routes
  replicas: 3
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-nats
  template:
    metadata:
      labels:
        app.kubernetes.io/name: posecast-nats
        app.kubernetes.io/part-of: posecast
    spec:
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 60  # SIGTERM: clients reconnect to the other replicas
      securityContext:
        runAsNonRoot: true
        runAsUser: 10002
        fsGroup: 10002
        seccompProfile:
          type: RuntimeDefault
      affinity:
        podAntiAffinity:
          requiredDuringSchedulingIgnoredDuringExecution:
            - labelSelector:
                matchLabels:
                  app.kubernetes.io/name: posecast-nats
              topologyKey: kubernetes.io/hostname
      containers:
        - name: nats
          # Debian's nats-server (2.9) in a Debian 12 image: apt-get install nats-server.
          image: posecast-nats:latest
          imagePullPolicy: IfNotPresent
          command: ["nats-server", "-c", "/etc/nats/nats.conf"]
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: POSECAST_NATS_PASSWORD
              valueFrom:
                secretKeyRef:
                  name: posecast-nats
                  key: password
          ports:
            - {name: client, containerPort: 4222}
            - {name: routes, containerPort: 6222}
            - {name: monitor, containerPort: 8222}
          readinessProbe:
            httpGet:
              path: /healthz?js-enabled-only=true
              port: 8222
            periodSeconds: 5
          livenessProbe:
            httpGet:
              path: /healthz
              port: 8222
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - {name: config, mountPath: /etc/nats}
            - {name: data, mountPath: /data}
      volumes:
        - name: config
          configMap:
            name: posecast-nats
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 10Gi
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: posecast-nats
  namespace: posecast
spec:
  minAvailable: 2  # JetStream needs a majority of the 3 replicas
  selector:
    matchLabels:
      app.kubernetes.io/name: posecast-nats
