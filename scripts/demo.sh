#!/usr/bin/env bash
# The end-to-end demo (the README's first command, via scripts/run.sh):
#   posecast-server on the embedded default database
#   posecast-agent simulate-is900  — a pseudo-terminal that behaves like an IS-900
#   posecast-agent is900           — the sensor agent reading it, publishing actor "demo"
#   two posecast-sub subscribers   — one writes the motion as BVH, the other a PNG snapshot
#   a take the server records      — fetched with posecast-takes into OUT/demo-take/
#   posecast-web                   — the live web viewer; the URL to open is printed
# prints one live summary line per second and stops everything cleanly after N seconds
# (default 20) or on Ctrl-C.
# Usage: scripts/demo.sh [--seconds N] [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
seconds=20
out=out/demo
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "demo: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$seconds" in ''|*[!0-9]*) echo "demo: --seconds expects a whole number, got '$seconds'" >&2; exit 2 ;; esac

if [ -z "${POSECAST_SKIP_SETUP:-}" ]; then scripts/setup.sh; fi
scripts/build.sh posecast-server posecast-agent posecast-sub posecast-takes posecast-web >/dev/null
BIN=${POSECAST_BUILD_DIR:-build}
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -f "$out"/*.log "$out/ports" "$out/web_ports" "$out/is900" "$out"/*.bvh "$out"/*.png "$out"/*.json
rm -rf "$out/takes" "$out/demo-take"

pids=()
cleanup() {
  trap - INT TERM EXIT
  # Stop the producers first, then let the subscribers write their files, then the server drains.
  for name in agent simulator web; do
    local pid_var="${name}_pid"
    if [ -n "${!pid_var:-}" ]; then kill -TERM "${!pid_var}" 2>/dev/null || true; fi
  done
  for pid in "${sub_pids[@]:-}"; do [ -n "$pid" ] && kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${sub_pids[@]:-}"; do [ -n "$pid" ] && wait "$pid" 2>/dev/null || true; done
  if [ -n "${server_pid:-}" ]; then kill -TERM "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi
  for pid in "${pids[@]:-}"; do [ -n "$pid" ] && wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'echo; echo "demo: interrupted, stopping"; exit 130' INT TERM

"$ROOT/$BIN/server/posecast-server" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  --port-file "$out/ports" --takes-dir "$out/takes" >"$out/server.log" 2>&1 &
server_pid=$!; pids+=("$server_pid")
for _ in $(seq 100); do [ -f "$out/ports" ] && break; sleep 0.1; done
[ -f "$out/ports" ] || { echo "demo: the server did not start; see $out/server.log" >&2; exit 1; }
grpc_port=$(sed -n 's/^grpc_port=//p' "$out/ports")
metrics_port=$(sed -n 's/^metrics_port=//p' "$out/ports")
server=127.0.0.1:$grpc_port
# Ready once the database is loaded and the synthesis model built (GET /readyz → 200).
ready() {
  local status
  exec 3<>"/dev/tcp/127.0.0.1/$metrics_port" 2>/dev/null || return 1
  printf 'GET /readyz HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n' >&3
  read -r _ status _ <&3 || status=
  exec 3<&- 3>&-
  [ "$status" = 200 ]
}
for _ in $(seq 600); do ready && break; sleep 0.1; done
ready || { echo "demo: the server did not become ready in 60 s; see $out/server.log" >&2; exit 1; }

"$ROOT/$BIN/sensor_agent/posecast-agent" simulate-is900 --link "$out/is900" >"$out/simulator.log" 2>&1 &
simulator_pid=$!; pids+=("$simulator_pid")
for _ in $(seq 100); do [ -e "$out/is900" ] && break; sleep 0.1; done
[ -e "$out/is900" ] || { echo "demo: the simulated IS-900 did not appear; see $out/simulator.log" >&2; exit 1; }

"$ROOT/$BIN/sensor_agent/posecast-agent" is900 --device "$out/is900" --server "$server" --actor demo \
  --stats-json "$out/agent.json" >"$out/agent.log" 2>&1 &
agent_pid=$!; pids+=("$agent_pid")

# The server records the whole performance as a take too, from the agent's first frame.
takes() { "$ROOT/$BIN/client_sdk/posecast-takes" --server "$server" "$@"; }
for _ in $(seq 100); do takes start demo --name demo-take >"$out/take.log" 2>&1 && break; sleep 0.1; done
grep -q "recording" "$out/take.log" || { echo "demo: the take did not start; see $out/take.log" >&2; exit 1; }

# The live web viewer (docs/web.md): port 8080 (POSECAST_WEB_PORT), or a free one when taken.
start_web() {
  "$ROOT/$BIN/client_sdk/web/posecast-web" --server "$server" --listen "127.0.0.1:$1" \
    --port-file "$out/web_ports" >"$out/web.log" 2>&1 &
  web_pid=$!; pids+=("$web_pid")
  for _ in $(seq 100); do
    [ -f "$out/web_ports" ] && return 0
    kill -0 "$web_pid" 2>/dev/null || return 1
    sleep 0.1
  done
  return 1
}
start_web "${POSECAST_WEB_PORT:-8080}" || start_web 0 \
  || { echo "demo: posecast-web did not start; see $out/web.log" >&2; exit 1; }
web_url="http://127.0.0.1:$(sed -n 's/^http_port=//p' "$out/web_ports")"

sub_pids=()
"$ROOT/$BIN/client_sdk/posecast-sub" --server "$server" --actor demo --seconds "$seconds" \
  --bvh "$out/demo.bvh" --json "$out/subscriber1.json" 2>"$out/subscriber1.log" &
sub_pids+=($!)
"$ROOT/$BIN/client_sdk/posecast-sub" --server "$server" --actor demo --seconds "$seconds" \
  --png "$out/demo.png" --json "$out/subscriber2.json" 2>"$out/subscriber2.log" &
sub_pids+=($!)

echo "demo: server $server (metrics http://127.0.0.1:$metrics_port/metrics), simulated IS-900 at $out/is900, actor 'demo', $seconds s"
echo "demo: open $web_url/ in a browser (the avatar: $web_url/actor/demo, calibration: $web_url/actor/demo/calibrate)"
# One line per second: each subscriber's last live report (poses/s, p50/p99, missed).
summary() {
  local line="" i=1
  for log in "$out/subscriber1.log" "$out/subscriber2.log"; do
    local last
    last=$(grep -a 'poses/s' "$log" 2>/dev/null | tail -n 1 || true)
    if [ -n "$last" ]; then
      line+=$(echo "$last" | sed -E 's/^[^:]*: ([0-9.]+) poses\/s +latency ms p50 ([0-9.]+) p90 [0-9.]+ p99 ([0-9.]+).*missed ([0-9]+).*/ sub'"$i"': \1 poses\/s p50 \2 ms p99 \3 ms missed \4 |/')
    else
      line+=" sub$i: waiting |"
    fi
    i=$((i + 1))
  done
  printf '\r[%3ds]%s' "$1" "${line%|}"
}
for t in $(seq 1 "$seconds"); do
  sleep 1
  summary "$t"
  for pid in "$server_pid" "$simulator_pid" "$agent_pid" "$web_pid"; do
    if ! kill -0 "$pid" 2>/dev/null; then
      echo; echo "demo: a component stopped early; logs in $out" >&2; exit 1
    fi
  done
done
echo
for pid in "${sub_pids[@]}"; do wait "$pid" || { echo "demo: a subscriber failed; see $out/subscriber*.log" >&2; exit 1; }; done
sub_pids=()
takes stop demo-take >>"$out/take.log" 2>&1 && takes download demo-take --out "$out" >>"$out/take.log" 2>&1 \
  || { echo "demo: the take could not be stopped or fetched; see $out/take.log" >&2; exit 1; }
cleanup
echo "demo: final figures"
grep -ah 'poses in' "$out/subscriber1.log" "$out/subscriber2.log" | sed 's/^/  /'
grep -a "complete" "$out/take.log" | sed 's/^/  server-side /'
echo "demo: wrote $out/demo.bvh (the synthesised motion), $out/demo.png (the avatar's last pose),"
echo "      $out/demo-take/ (the server's take: motion.bvh, frames.csv, take.json),"
echo "      $out/subscriber{1,2}.json (per-frame latency), $out/agent.json (agent counters), logs in $out"
