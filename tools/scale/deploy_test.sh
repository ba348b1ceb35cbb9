#!/usr/bin/env bash
# The deployment files (deploy/) against what the service really serves:
#   - HAProxy's configuration parses (haproxy -c), and both Prometheus configurations and the
#     rules (promtool), when those are installed;
#   - the Kubernetes manifests: the Services select the Deployment's pods and name its ports,
#     the ingress hashes on the URL parameter the client library sends, 2 cores requested, a
#     grace period that covers the drain;
#   - fusion-serve started with the ConfigMap's config.json (paths and ports moved to this
#     checkout and loopback) answers the probes' paths on the probes' port, and drains and exits
#     with status 0 on SIGTERM within the grace period;
#   - the image's runtime packages provide every library fusion-serve links.
#
#   tools/scale/deploy_test.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
out=build/scale
mkdir -p "$out"

if command -v haproxy > /dev/null; then
  FUSION_LB_WS=127.0.0.1:1 FUSION_LB_ZMQ=127.0.0.1:2 FUSION_LB_STATS=127.0.0.1:3 \
    FUSION_1_HOST=127.0.0.1 FUSION_1_HTTP=4 FUSION_1_ZMQ=5 \
    FUSION_2_HOST=127.0.0.1 FUSION_2_HTTP=6 FUSION_2_ZMQ=7 \
    haproxy -c -q -f deploy/haproxy/haproxy.cfg
  echo "deploy_test: haproxy.cfg valid"
fi
if command -v promtool > /dev/null; then
  for c in deploy/prometheus/prometheus.yml deploy/prometheus/prometheus-k8s.yml; do
    promtool check config "$c" > /dev/null
  done
  echo "deploy_test: Prometheus configurations and rules valid"
fi

# Debian's Python, with Debian's python3-yaml (tools/setup.sh).
/usr/bin/python3 - << 'PY'
import glob, json, os, re, signal, socket, subprocess, sys, tempfile, time, urllib.request
import yaml

docs = []
for path in sorted(glob.glob("deploy/k8s/*.yaml")):
    docs += [(path, d) for d in yaml.safe_load_all(open(path)) if d]
kinds = {}
for path, d in docs:
    kinds.setdefault(d["kind"], []).append(d)
problems = []
def need(ok, what):
    if not ok:
        problems.append(what)

deployment = kinds["Deployment"][0]
pod = deployment["spec"]["template"]
labels = pod["metadata"]["labels"]
container = pod["spec"]["containers"][0]
ports = {p["name"]: p["containerPort"] for p in container["ports"]}
need(deployment["spec"]["selector"]["matchLabels"].items() <= labels.items(),
     "the Deployment's selector does not match its pods")
need(str(container["resources"]["requests"]["cpu"]) == "2", "not 2 cores requested per instance")
for svc in kinds["Service"]:
    name = svc["metadata"]["name"]
    need(svc["spec"]["selector"].items() <= labels.items(), f"Service {name} selects no fusion pod")
    for p in svc["spec"]["ports"]:
        need(p["targetPort"] in ports, f"Service {name}: no container port '{p['targetPort']}'")
ingress = kinds["Ingress"][0]
backend = ingress["spec"]["rules"][0]["http"]["paths"][0]["backend"]["service"]
need(backend["name"] in [s["metadata"]["name"] for s in kinds["Service"]],
     f"the ingress names no Service '{backend['name']}'")
# The client library's URL carries ?session=ID: Client.TheWebSocketUrlCarriesTheSessionId...
need(ingress["metadata"]["annotations"]["nginx.ingress.kubernetes.io/upstream-hash-by"] ==
     "$arg_session", "the ingress does not hash on the session URL parameter")

config_map = kinds["ConfigMap"][0]
config = json.loads(config_map["data"]["config.json"])
grace = pod["spec"]["terminationGracePeriodSeconds"]
need(grace >= config["drain_notice_s"] + config["drain_timeout_s"] + 2,
     f"grace period {grace} s does not cover the drain "
     f"({config['drain_notice_s']} + {config['drain_timeout_s']} s)")
mounts = {m["name"]: m["mountPath"] for m in container["volumeMounts"]}
need(container["args"] == ["--config", mounts["config"] + "/config.json"],
     "the container is not started with the ConfigMap's config.json")
need(config["token_file"].startswith(mounts["token"] + "/"), "token_file is not in the secret's mount")
need(config["http"].endswith(f":{ports['http']}"), "the config's HTTP port is not the container's")
need(config["zmq_in"].endswith(f":{ports['zmq']}"), "the config's ZeroMQ port is not the container's")

# The image: the files the config names are the ones the Containerfile copies in.
containerfile = open("deploy/Containerfile").read()
for key in ["model", "plans_dir", "web_root"]:
    need(f" {config[key]}" in containerfile, f"the image has no {config[key]} (config '{key}')")
runtime = containerfile.split("FROM debian:bookworm-slim", 1)[1]
apt = re.search(r"apt-get install[^\n]*\\\n(.*?)&&", runtime, re.S).group(1).split()
needed = re.findall(r"\(NEEDED\).*\[(.*)\]", subprocess.run(
    ["readelf", "-d", "build/bin/fusion-serve"], capture_output=True, text=True).stdout)
resolved = dict(re.findall(r"^\s*(\S+) => (/\S+)", subprocess.run(
    ["ldd", "build/bin/fusion-serve"], capture_output=True, text=True).stdout, re.M))
essential = {"libc6", "libstdc++6", "libgcc-s1"}  # in every Debian image
def package_of(path):
    real = os.path.realpath(path)
    for candidate in [path, real, real.removeprefix("/usr"), "/usr" + path]:
        found = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
        if found.returncode == 0:
            return found.stdout.split(":")[0]
    return ""
for lib in needed:
    package = package_of(resolved.get(lib, lib))
    need(package and (package in apt or package in essential),
         f"fusion-serve links {lib} ({package or 'no package'}), not installed in the image")

# fusion-serve on the shipped config, moved to this checkout and loopback.
def free_port():
    s = socket.socket(); s.bind(("127.0.0.1", 0)); p = s.getsockname()[1]; s.close(); return p
work = tempfile.mkdtemp()
local = dict(config)
local["model"] = "models/fusion-stream.pt"
local["plans_dir"] = "models/contact_plans"
local["web_root"] = "build/web_viewer/dist"
local["zmq_in"] = f"tcp://127.0.0.1:{free_port()}"
local["zmq_out"] = f"tcp://127.0.0.1:{free_port()}"
http = free_port()
local["http"] = f"127.0.0.1:{http}"
local["token_file"] = os.path.join(work, "token")
local["drain_notice_s"] = 0.5
open(local["token_file"], "w").write("deploy-test-token\n")
json.dump(local, open(os.path.join(work, "config.json"), "w"))
log = open("build/scale/deploy-serve.log", "w")
serve = subprocess.Popen(["build/bin/fusion-serve", "--config", os.path.join(work, "config.json")],
                         stderr=log)
def get(path):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{http}{path}", timeout=2) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code
    except OSError:
        return 0
deadline = time.time() + 30
while get("/live") != 200 and time.time() < deadline and serve.poll() is None:
    time.sleep(0.2)
for probe in ["startupProbe", "readinessProbe", "livenessProbe"]:
    h = container[probe]["httpGet"]
    need(h["port"] in ports and ports[h["port"]] == ports["http"], f"{probe} is not on the HTTP port")
    status = get(h["path"])
    need(status == 200, f"{probe}: GET {h['path']} answered {status}, not 200")
start = time.time()
serve.send_signal(signal.SIGTERM)
try:
    code = serve.wait(timeout=grace)
    need(code == 0, f"fusion-serve exited with status {code} on SIGTERM")
    print(f"deploy_test: fusion-serve on the ConfigMap's config answered every probe and drained "
          f"in {time.time() - start:.1f} s on SIGTERM")
except subprocess.TimeoutExpired:
    serve.kill()
    need(False, f"fusion-serve did not exit within the grace period ({grace} s) of SIGTERM")
for p in problems:
    print("deploy_test: FAILED:", p, file=sys.stderr)
sys.exit(1 if problems else 0)
PY
echo "deploy_test: passed"
