# quietswarm on Kubernetes: one world (a Job, the Zenoh router and the record's writer) behind
# the Service `world`, and a fleet of identical robot replicas (a Deployment of
# `swarm robot --fleet`); docs/deploy.md, "Kubernetes".
#   kubectl apply -k deploy/kubernetes/overlays/open      (or overlays/locked: the locked bus)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
- pairs: {app.kubernetes.io/name: quietswarm}
  includeSelectors: false
resources:
- records-pvc.yaml
- world-job.yaml
- world-service.yaml
- robot-deployment.yaml
- network-policy.yaml
# N, the robot count, is set here and nowhere else: the fleet's replicas, and (by the
# replacement below) the world's `--robots N`, the scenario's slot count.
replicas:
- name: robot
  count: 6
replacements:
- source: {kind: Deployment, name: robot, fieldPath: spec.replicas}
  targets:
  - select: {kind: Job, name: world}
    fieldPaths:
    - spec.template.spec.containers.[name=world].args.3
# The image `make demo-containers` builds; for a cluster, the one it pulls (newName: REGISTRY/quietswarm).
images:
- name: localhost/quietswarm
  newTag: demo
