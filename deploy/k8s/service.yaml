# fusion: WebSocket, the viewer and /metrics behind the ingress (ingress.yaml).
# fusion-zmq: ZeroMQ DEALERs from outside the cluster, TCP, each client's connections to one pod
#   (ClientIP affinity: the session id is inside ZMTP, out of a TCP balancer's sight).
# fusion-pods: headless, every pod ready or not, for Prometheus (prometheus-k8s.yml).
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
