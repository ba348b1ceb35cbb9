# fusion-serve's configuration (service/params.h keys), mounted at /etc/fusion. The token is not
# here: it comes from the Secret `fusion-token` (kubectl -n fusion create secret generic
# fusion-token --from-literal=token=...), mounted at /etc/fusion-token.
apiVersion: v1
kind: Namespace
metadata:
  name: fusion
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: fusion-config
  namespace: fusion
data:
  config.json: |
    {
      "model": "/opt/fusion/models/fusion-stream.pt",
      "plans_dir": "/opt/fusion/models/contact_plans",
      "web_root": "/opt/fusion/web_viewer",
      "zmq_in": "tcp://0.0.0.0:5570",
      "zmq_out": "tcp://0.0.0.0:5571",
      "http": "0.0.0.0:8080",
      "token_file": "/etc/fusion-token/token",
      "max_sessions": 8,
      "idle_timeout_s": 10,
      "drain_notice_s": 3,
      "drain_timeout_s": 20
    }
