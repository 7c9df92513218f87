# The fleet: identical replicas that stay up between runs (`swarm robot --fleet`): each joins
# the world that is there, takes the slot it is given, and after the run waits for the next
# world. It never ends on its own, so it never crash-loops; SIGTERM ends it with status 0.
# The replica count is set in kustomization.yaml (`replicas`), with the world's --robots.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: robot
spec:
  replicas: 6
  selector:
    matchLabels:
      app.kubernetes.io/name: quietswarm
      app.kubernetes.io/component: robot
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quietswarm
        app.kubernetes.io/component: robot
    spec:
      terminationGracePeriodSeconds: 10
      containers:
      - name: robot
        image: localhost/quietswarm:demo
        imagePullPolicy: IfNotPresent
        args: ["robot", "--fleet", "--connect", "tcp/world:7447", "--join-timeout", "60"]
        resources:
          # A robot answers one scan a period; a CPU limit far below its need makes it a late
          # robot (docs/timing.md), so keep the limit well above what it uses.
          requests: {cpu: 50m, memory: 96Mi}
          limits: {cpu: 500m, memory: 256Mi}
        securityContext:
          allowPrivilegeEscalation: false
          capabilities: {drop: [ALL]}
