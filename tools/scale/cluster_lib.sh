# Sourced by the scaling-out tests: fusion-serve instances and HAProxy on free loopback ports.
#   start_instance N   instance N (1 or 2) with the default model; its ports are kept, so a
#                      restart comes back where the balancer expects it; sets pid[N]
#   start_balancer     HAProxy with deploy/haproxy/haproxy.cfg in front of instances 1 and 2,
#                      then waits until both are up; sets lb_ws, lb_zmq, lb_stats
#   wait_up N          until N servers of the WebSocket backend are up in HAProxy's eyes
#   metric N NAME      the value of NAME in instance N's /metrics
#   stop_all           every process started here (trap it on EXIT)
# Instances log to $out/instance-N.log; $out must be set.
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
declare -a pid http zmq pub
balancer=""

start_instance() {
  local n=$1
  [ -n "${http[$n]:-}" ] || { http[$n]=$(port); zmq[$n]=$(port); pub[$n]=$(port); }
  local log="$out/instance-$n.log"
  build/bin/fusion-serve --zmq-in "tcp://127.0.0.1:${zmq[$n]}" --zmq-out "tcp://127.0.0.1:${pub[$n]}" \
    --http "127.0.0.1:${http[$n]}" --max-sessions 8 --idle-timeout 2 --drain-notice 1 \
    --drain-timeout 10 "${instance_flags[@]}" 2>> "$log" &
  pid[$n]=$!
  for _ in $(seq 150); do
    curl -sf "http://127.0.0.1:${http[$n]}/ready" > /dev/null && return 0
    kill -0 "${pid[$n]}" 2> /dev/null || break
    sleep 0.2
  done
  echo "instance $n did not become ready (see $log)" >&2
  return 1
}
instance_flags=()

start_balancer() {
  lb_ws=127.0.0.1:$(port); lb_zmq=127.0.0.1:$(port); lb_stats=127.0.0.1:$(port)
  FUSION_LB_WS=$lb_ws FUSION_LB_ZMQ=$lb_zmq FUSION_LB_STATS=$lb_stats \
    FUSION_1_HOST=127.0.0.1 FUSION_1_HTTP=${http[1]} FUSION_1_ZMQ=${zmq[1]} \
    FUSION_2_HOST=127.0.0.1 FUSION_2_HTTP=${http[2]} FUSION_2_ZMQ=${zmq[2]} \
    haproxy -f deploy/haproxy/haproxy.cfg -db > "$out/haproxy.log" 2>&1 &
  balancer=$!
  wait_up 2
}

wait_up() {
  for _ in $(seq 100); do
    local up
    up=$( (curl -sf "http://$lb_stats/stats;csv" || true) | awk -F, '$1 == "fusion_ws" && $18 == "UP"' | wc -l)
    [ "$up" -ge "$1" ] && return 0
    sleep 0.1
  done
  echo "HAProxy does not see $1 instances up (see $out/haproxy.log)" >&2
  return 1
}

metric() { (curl -sf "http://127.0.0.1:${http[$1]}/metrics" | awk -v m="$2" '$1 == m {print $2}') || echo 0; }

stop_all() {  # every background job of this shell: instances, the balancer, replays still going
  local jobs
  jobs=$(jobs -p)
  [ -z "$jobs" ] || kill $jobs 2> /dev/null || true
  wait 2> /dev/null || true
}
