# The world writes its record here (/runs/WORLD-POD.qsrec); tools/record-reader.yaml reads it
# back out after the run (docs/deploy.md, "Kubernetes").
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: quietswarm-records
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 1Gi
