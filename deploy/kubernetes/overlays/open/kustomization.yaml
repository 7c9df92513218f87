# The open bus: the base as it is (tcp/world:7447).
#   kubectl apply -k deploy/kubernetes/overlays/open
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
- ../../base
