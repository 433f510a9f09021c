#!/usr/bin/env bash
# The sensor agent's figures in docs/agent.md (not a test: it measures, it does not assert).
#   cpu      agent CPU reading six IS-900 stations at 120 Hz for 30 s (simulate-is900 → is900)
#   resume   time from a restarted server being ready to the agent's first accepted frame
#   faults   frames read / lost per fault scenario (none, garbage, split, lost, silent)
# Usage: tests/agent/agent_figures.sh [cpu|resume|faults|all] (needs a build of posecast-server
# and posecast-agent in build/). Prints one line per measurement; cleans up its processes.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${POSECAST_BUILD_DIR:-build}
AGENT=$BIN/sensor_agent/posecast-agent
SERVER=$BIN/server/posecast-server
what=${1:-all}
work=$(mktemp -d /tmp/posecast_agent_figures.XXXXXX)
pids=()
cleanup() { for p in "${pids[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$work"; }
trap cleanup EXIT

start_server() {  # $1: listen address; sets server_pid, port, metrics
  rm -f "$work/ports"
  "$SERVER" --listen "$1" --metrics-listen 127.0.0.1:0 --port-file "$work/ports" --workers 1 \
    >>"$work/server.log" 2>&1 &
  server_pid=$!; pids+=("$server_pid")
  for _ in $(seq 300); do [ -s "$work/ports" ] && grep -q metrics_port "$work/ports" && break; sleep 0.02; done
  port=$(sed -n 's/^grpc_port=//p' "$work/ports"); metrics=$(sed -n 's/^metrics_port=//p' "$work/ports")
}
wait_ready() { until curl -sf "http://127.0.0.1:$metrics/readyz" >/dev/null; do sleep 0.01; done; }
json() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }

if [ "$what" = cpu ] || [ "$what" = all ]; then
  start_server 127.0.0.1:0; wait_ready
  "$AGENT" simulate-is900 --link "$work/is900" --rate 120 >"$work/sim.log" 2>&1 & sim=$!; pids+=("$sim")
  for _ in $(seq 200); do [ -e "$work/is900" ] && break; sleep 0.05; done
  /usr/bin/time -f "%U %S %e" -o "$work/time" "$AGENT" is900 --device "$work/is900" \
    --server "127.0.0.1:$port" --actor cpu --duration 30 --stats-interval 0 \
    --stats-json "$work/cpu.json" >"$work/agent.log" 2>&1
  read -r user sys wall <"$work/time"
  frames=$(json "$work/cpu.json" "d['frames_read']"); elapsed=$(json "$work/cpu.json" "round(d['elapsed_s'],2)")
  accepted=$(json "$work/cpu.json" "d['uplink']['accepted']")
  echo "cpu: 6 stations @120 Hz, $elapsed s streaming, $frames frames ($accepted accepted):" \
       "user ${user}s sys ${sys}s wall ${wall}s =" \
       "$(python3 -c "print(f'{100*($user+$sys)/$wall:.1f} % of one core')")"
  kill "$sim" "$server_pid"; wait "$sim" "$server_pid" 2>/dev/null || true
fi

if [ "$what" = resume ] || [ "$what" = all ]; then
  start_server 127.0.0.1:0; wait_ready
  for i in 1 2 3; do
    "$AGENT" simulate --server "127.0.0.1:$port" --actor phoenix --rate 40 --loop --stats-interval 0 \
      --stats-json "$work/resume.json" >"$work/resume.log" 2>&1 & agent=$!; pids+=("$agent")
    sleep 3
    t_kill=$(date +%s.%N)
    kill -9 "$server_pid"; wait "$server_pid" 2>/dev/null || true
    start_server "127.0.0.1:$port"; wait_ready; t_ready=$(date +%s.%N)
    sleep 3
    kill -TERM "$agent"; wait "$agent" || true
    python3 - "$work/resume.json" "$t_kill" "$t_ready" "$i" <<'PY'
import json, sys
u = json.load(open(sys.argv[1]))['uplink']
t_kill, t_ready = float(sys.argv[2]), float(sys.argv[3])
outage = u['last_outage_s']
print(f"resume[{sys.argv[4]}]: server killed and restarted, ready after {t_ready - t_kill:.2f} s; "
      f"agent outage (break → first accepted frame) {outage:.2f} s → resumed "
      f"{outage - (t_ready - t_kill):.3f} s after the server was ready; reconnects "
      f"{u['reconnects']}, dropped while disconnected {u['dropped_disconnected']}, "
      f"lost in flight {u['lost_in_flight']}")
PY
  done
  kill "$server_pid"; wait "$server_pid" 2>/dev/null || true
fi

if [ "$what" = faults ] || [ "$what" = all ]; then
  start_server 127.0.0.1:0; wait_ready
  for faults in none garbage split lost silent; do
    spec=$faults; [ "$faults" = none ] && spec=""
    rm -f "$work/is900"
    "$AGENT" simulate-is900 --link "$work/is900" --rate 60 --faults "$spec" --stats-json "$work/sim.json" \
      >"$work/sim.log" 2>&1 & sim=$!; pids+=("$sim")
    for _ in $(seq 200); do [ -e "$work/is900" ] && break; sleep 0.05; done
    "$AGENT" is900 --device "$work/is900" --server "127.0.0.1:$port" --actor "f_$faults" \
      --duration 10 --stats-interval 0 --stats-json "$work/f.json" >"$work/f.log" 2>&1
    kill -TERM "$sim"; wait "$sim" || true
    python3 - "$work/f.json" "$faults" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); c = d['source_counters']; u = d['uplink']
expected = round(60 * d['elapsed_s'])
print(f"faults[{sys.argv[2]}]: {d['frames_read']} frames in {d['elapsed_s']:.2f} s "
      f"(60 Hz → {expected}; lost {max(0, expected - d['frames_read'])}), "
      f"records {c['records']}/{6 * d['frames_read']}, resyncs {c['resyncs']}, "
      f"bytes skipped {c['bytes_skipped']}, lost samples {c['lost_samples']}, "
      f"frames with a silent station {c['frames_with_silent_station']}, accepted {u['accepted']}")
PY
  done
  kill "$server_pid"; wait "$server_pid" 2>/dev/null || true
fi
