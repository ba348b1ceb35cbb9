# Identical fusion-serve instances, 2 cores each (one instance serves 8 sessions at 30 Hz on 2
# cores: README "Scaling out"). Ready only when warm and not full (/ready), restarted when its
# optimiser thread is stuck (/live). A rolling update drains: SIGTERM turns /ready off, the pod
# leaves the Service's endpoints within drain_notice_s (3 s: two failed probes a second apart), then every
# client is told to reconnect and reaches another pod; terminationGracePeriodSeconds covers the
# notice and the drain's timeout (3 + 20 s).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fusion
  namespace: fusion
  labels: {app: fusion}
spec:
  replicas: 2
  selector:
    matchLabels: {app: fusion}
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels: {app: fusion}
    spec:
      terminationGracePeriodSeconds: 30
      containers:
        - name: fusion-serve
          image: fusion:latest   # deploy/Containerfile
          args: ["--config", "/etc/fusion/config.json"]
          ports:
            - {name: zmq, containerPort: 5570}
            - {name: pub, containerPort: 5571}
            - {name: http, containerPort: 8080}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 4Gi}
          startupProbe:     # loading and warming the prior: a few seconds
            httpGet: {path: /live, port: http}
            periodSeconds: 1
            failureThreshold: 60
          readinessProbe:   # 503 when full or draining: no new sessions sent here
            httpGet: {path: /ready, port: http}
            periodSeconds: 1
            timeoutSeconds: 1
            failureThreshold: 2
            successThreshold: 2
          livenessProbe:
            httpGet: {path: /live, port: http}
            periodSeconds: 5
            failureThreshold: 3
          volumeMounts:
            - {name: config, mountPath: /etc/fusion, readOnly: true}
            - {name: token, mountPath: /etc/fusion-token, readOnly: true}
      volumes:
        - name: config
          configMap: {name: fusion-config}
        - name: token
          secret: {secretName: fusion-token}
