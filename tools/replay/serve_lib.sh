# Sourced by the report scripts: start_service LOG [FLAG...] starts $SERVE_BIN/fusion-serve
# (default build/bin; another build's folder for an A/B) on
# free loopback ports with the default model, waits until it is ready, stops it on exit, and
# sets zin, zout, http and pid.
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
start_service() {
  local log=$1; shift
  zin=tcp://127.0.0.1:$(port); zout=tcp://127.0.0.1:$(port); http=127.0.0.1:$(port)
  "${SERVE_BIN:-build/bin}/fusion-serve" --zmq-in "$zin" --zmq-out "$zout" --http "$http" "$@" 2> "$log" &
  pid=$!
  trap 'kill $pid 2> /dev/null || true' EXIT
  for _ in $(seq 100); do grep -q "ready: open" "$log" && return 0; sleep 0.2; done
  echo "fusion-serve did not start (see $log)" >&2
  return 1
}
