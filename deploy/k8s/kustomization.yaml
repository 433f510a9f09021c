# kubectl apply -k deploy/k8s   (after creating the posecast-tokens Secret, see
# secret.example.yaml, which is deliberately not listed here)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - namespace.yaml
  - configmap.yaml
  - state-pvc.yaml
  - takes-pvc.yaml
  - deployment.yaml
  - service.yaml
  - networkpolicy.yaml
