# Robots may reach the world's port and the cluster's DNS (to find `world`), nothing else, and
# take no connection; the world takes connections on its port from robots only and opens none.
# (A live view, `swarm view`, is a pod labelled app.kubernetes.io/component: observer.)
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: robot
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: robot}
  policyTypes: [Ingress, Egress]
  egress:
  - to:
    - podSelector:
        matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: world}
    ports:
    - {port: 7447, protocol: TCP}
  - to:
    - namespaceSelector: {}
      podSelector:
        matchLabels: {k8s-app: kube-dns}
    ports:
    - {port: 53, protocol: UDP}
    - {port: 53, protocol: TCP}
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: world
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: world}
  policyTypes: [Ingress, Egress]
  ingress:
  - from:
    - podSelector:
        matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: robot}
    - podSelector:
        matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: observer}
    ports:
    - {port: 7447, protocol: TCP}
