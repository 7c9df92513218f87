# One robot held to a small CPU share: the late robot of docs/timing.md made real, on the open
# bus. 10m is 1 ms in each 100 ms CFS period, the smallest quota the kernel takes at the period
# a cluster uses: it slows the robot's start far more than its answers (docs/timing.md).
# It joins the fleet's world like any replica; to have it hold a slot, leave one free
# (N - 1 fleet replicas):
#   kubectl scale deployment/robot --replicas=5          (N = 6 in base/kustomization.yaml)
#   kubectl apply -f deploy/kubernetes/tools/late-robot.yaml
# then `swarm timing` on the record names its slot's pod among the late ones.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: robot-late
  labels: {app.kubernetes.io/name: quietswarm}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: robot, quietswarm/late: "yes"}
  template:
    metadata:
      labels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: robot, quietswarm/late: "yes"}
    spec:
      terminationGracePeriodSeconds: 10
      containers:
      - name: robot
        image: localhost/quietswarm:demo
        imagePullPolicy: IfNotPresent
        args: ["robot", "--fleet", "--connect", "tcp/world:7447", "--join-timeout", "60"]
        resources:
          requests: {cpu: 10m, memory: 96Mi}
          limits: {cpu: 10m, memory: 256Mi}
        securityContext:
          allowPrivilegeEscalation: false
          capabilities: {drop: [ALL]}
