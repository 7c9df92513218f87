# The world: one run, then done. A Job rather than a bare Pod: `kubectl wait
# --for=condition=complete job/world` says when the record is whole, and the pod stays for
# its logs. No retry (backoffLimit 0): a second try would be another run, not this one.
apiVersion: batch/v1
kind: Job
metadata:
  name: world
spec:
  backoffLimit: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quietswarm
        app.kubernetes.io/component: world
    spec:
      restartPolicy: Never
      containers:
      - name: world
        image: localhost/quietswarm:demo
        imagePullPolicy: IfNotPresent
        # The image's entry point is `swarm`. args.3 is the robot count, written by the
        # replacement in kustomization.yaml from the fleet's replicas: do not move it.
        args: ["world", "scenarios/scale.toml", "--robots", "6", "--steps", "600", "--dt", "0.05",
               "--listen", "tcp/0.0.0.0:7447", "--record", "/runs/$(POD_NAME).qsrec", "--quiet"]
        env:
        - name: POD_NAME
          valueFrom:
            fieldRef: {fieldPath: metadata.name}
        ports:
        - {name: zenoh, containerPort: 7447, protocol: TCP}
        resources:
          requests: {cpu: 500m, memory: 256Mi}
          limits: {cpu: "1", memory: 1Gi}
        securityContext:
          allowPrivilegeEscalation: false
          # SCHED_FIFO for the stall watchers (docs/timing.md, "Host stalls"); a cluster that
          # forbids it only loses the give-back, the run goes on.
          capabilities: {drop: [ALL], add: [SYS_NICE]}
        volumeMounts:
        - {name: records, mountPath: /runs}
      volumes:
      - name: records
        persistentVolumeClaim: {claimName: quietswarm-records}
