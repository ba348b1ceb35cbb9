# WebSocket sessions from outside, through ingress-nginx: every connection of a session to one
# pod by a consistent hash of the `session` URL parameter the client library puts in its URL (as
# deploy/haproxy does), long-lived upgraded connections, and a refused pod retried on another.
# Requests without the parameter (the viewer's page and files) all hash alike and go to one pod:
# small static files; Prometheus scrapes the pods directly (fusion-pods), not through here.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: fusion
  namespace: fusion
  annotations:
    nginx.ingress.kubernetes.io/upstream-hash-by: "$arg_session"
    nginx.ingress.kubernetes.io/proxy-read-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-connect-timeout: "1"
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout http_503"
spec:
  ingressClassName: nginx
  rules:
    - http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: fusion
                port: {name: http}
