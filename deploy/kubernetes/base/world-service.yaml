# Robots reach the world by this name: tcp/world:7447 (tls/world:7447 on the locked bus,
# whose world certificate names `world`).
apiVersion: v1
kind: Service
metadata:
  name: world
spec:
  selector:
    app.kubernetes.io/name: quietswarm
    app.kubernetes.io/component: world
  ports:
  - {name: zenoh, port: 7447, targetPort: zenoh, protocol: TCP}
