# The locked bus (docs/security.md): TLS on the world's port, a credential per tenancy of each
# slot, deny-by-default access control in the world's router. Make the material first, for the
# name the robots connect to (the Service `world`), in this folder:
#   swarm secure init deploy/kubernetes/overlays/locked/material --host world
#   kubectl apply -k deploy/kubernetes/overlays/locked
# The world's Secret holds what the world reads (not ca.key: it only issues certificates and
# stays with whoever runs `swarm secure init`); the robots' holds robot.json5 alone. Both are
# mounted read-only. A new material (swarm secure init --renew) gives new Secret names, and so
# new robot pods with it.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
- ../../base
secretGenerator:
- name: world-material
  files:
  - material/ca.pem
  - material/world.pem
  - material/world.key
  - material/robot.json5
  - material/observer.json5
  - material/router.json5
- name: robot-material
  files:
  - material/robot.json5
patches:
- target: {kind: Job, name: world}
  patch: |-
    - {op: test, path: /spec/template/spec/containers/0/args/9, value: "tcp/0.0.0.0:7447"}
    - {op: replace, path: /spec/template/spec/containers/0/args/9, value: "tls/0.0.0.0:7447"}
    - {op: add, path: /spec/template/spec/containers/0/args/-, value: "--secure"}
    - {op: add, path: /spec/template/spec/containers/0/args/-, value: "/secure"}
    - op: add
      path: /spec/template/spec/containers/0/volumeMounts/-
      value: {name: material, mountPath: /secure, readOnly: true}
    - op: add
      path: /spec/template/spec/volumes/-
      value: {name: material, secret: {secretName: world-material, defaultMode: 0400}}
- target: {kind: Deployment, name: robot}
  patch: |-
    - {op: test, path: /spec/template/spec/containers/0/args/3, value: "tcp/world:7447"}
    - {op: replace, path: /spec/template/spec/containers/0/args/3, value: "tls/world:7447"}
    - {op: add, path: /spec/template/spec/containers/0/args/-, value: "--secure"}
    - {op: add, path: /spec/template/spec/containers/0/args/-, value: "/secure"}
    - op: add
      path: /spec/template/spec/containers/0/volumeMounts
      value: [{name: material, mountPath: /secure, readOnly: true}]
    - op: add
      path: /spec/template/spec/volumes
      value: [{name: material, secret: {secretName: robot-material, defaultMode: 0400}}]
