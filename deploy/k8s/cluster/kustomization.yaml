# A posecast cluster on NATS (docs/scale-out.md, docs/operations.md "Cluster"):
#   kubectl apply -k deploy/k8s/cluster
# after the base (deploy/k8s: namespace, ConfigMap, tokens Secret) and a posecast-nats Secret:
#   kubectl -n posecast create secret generic posecast-nats \
#     --from-literal=password="$(openssl rand -hex 24)"
# NATS (JetStream, 3 replicas), synthesis servers and fan-out edges, each with a
# PodDisruptionBudget; the edges are scaled on their subscribers.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - nats.yaml
  - servers.yaml
  - edges.yaml
