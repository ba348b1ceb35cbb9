# fusion: WebSocket, the viewer and /metrics behind the ingress (ingress.yaml).
# fusion-zmq: ZeroMQ DEALERs from outside the cluster, TCP, each client's connections to one pod
#   (ClientIP affinity: the session id is inside ZMTP, out of a TCP balancer's sight; the
#   client's own address kept, externalTrafficPolicy Local, so the affinity holds across nodes).
# fusion-pods: headless, every pod ready or not: Prometheus (prometheus-k8s.yml) and the ZeroMQ
#   PUB of each pod (poses are published per instance: a subscriber to a whole fleet subscribes
#   to every pod's address, or watches over WebSocket).
apiVersion: v1
kind: Service
metadata:
  name: fusion
  namespace: fusion
spec:
  selector: {app: fusion}
  ports:
    - {name: http, port: 8080, targetPort: http}
---
apiVersion: v1
kind: Service
metadata:
  name: fusion-zmq
  namespace: fusion
spec:
  type: LoadBalancer
  externalTrafficPolicy: Local
  selector: {app: fusion}
  sessionAffinity: ClientIP
  ports:
    - {name: zmq, port: 5570, targetPort: zmq}
---
apiVersion: v1
kind: Service
metadata:
  name: fusion-pods
  namespace: fusion
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector: {app: fusion}
  ports:
    - {name: http, port: 8080, targetPort: http}
    - {name: pub, port: 5571, targetPort: pub}
