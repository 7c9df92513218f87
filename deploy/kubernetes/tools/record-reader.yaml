# Reads the records back out of the PVC once the world's Job is done (a completed pod cannot
# be copied from):
#   kubectl apply -f deploy/kubernetes/tools/record-reader.yaml
#   kubectl wait --for=condition=Ready pod/record-reader
#   kubectl exec record-reader -- ls /runs
#   kubectl cp record-reader:/runs/WORLD-POD.qsrec WORLD-POD.qsrec
#   kubectl delete pod record-reader
apiVersion: v1
kind: Pod
metadata:
  name: record-reader
  labels: {app.kubernetes.io/name: quietswarm, app.kubernetes.io/component: record-reader}
spec:
  restartPolicy: Never
  containers:
  - name: reader
    image: localhost/quietswarm:demo
    imagePullPolicy: IfNotPresent
    command: ["python3", "-c", "import time; time.sleep(3600)"]
    resources:
      requests: {cpu: 10m, memory: 32Mi}
      limits: {cpu: 100m, memory: 64Mi}
    volumeMounts:
    - {name: records, mountPath: /runs, readOnly: true}
  volumes:
  - name: records
    persistentVolumeClaim: {claimName: quietswarm-records, readOnly: true}
