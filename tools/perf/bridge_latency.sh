#!/usr/bin/env bash
# The latency posecast-bridge adds (pose received by the SDK → its last datagram sent), at one
# actor: a posecast-server (embedded default database), `posecast-agent simulate` publishing at
# RATE Hz, and posecast-bridge sending every pose as VMC and VRChat OSC to UDP sinks on loopback
# and as a BVH stream to one TCP client, for SECONDS. Prints the bridge's --stats-json and a
# summary line. Every process it starts is stopped by pid at exit.
# Usage: [BRIDGE_NICE=N] tools/perf/bridge_latency.sh [SECONDS (default 60)] [RATE (default 120)]
#        [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_RUN=${1:-60}
RATE=${2:-120}
OUT=${3:-out/perf/bridge_${RATE}hz}
BIN=${POSECAST_BUILD_DIR:-build}
mkdir -p "$OUT"
for b in server/posecast-server sensor_agent/posecast-agent client_sdk/posecast-bridge; do
  [ -x "$BIN/$b" ] || { echo "bridge_latency: $BIN/$b is not built" >&2; exit 1; }
done
pids=()
cleanup() { for p in "${pids[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

free_port() { /usr/bin/python3 -c 'import socket,sys; s=socket.socket(socket.AF_INET, getattr(socket, sys.argv[1])); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])' "$1"; }
VMC_PORT=$(free_port SOCK_DGRAM)
VRCHAT_PORT=$(free_port SOCK_DGRAM)
BVH_PORT=$(free_port SOCK_STREAM)

# UDP sinks and a BVH stream client that read and discard (counting bytes).
sink='import socket,sys
s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", int(sys.argv[1])))
n=0
while True:
    n += len(s.recv(65536))'
/usr/bin/python3 -c "$sink" "$VMC_PORT" & pids+=($!)
/usr/bin/python3 -c "$sink" "$VRCHAT_PORT" & pids+=($!)

"$BIN/server/posecast-server" --listen 127.0.0.1:0 --metrics-listen off --port-file "$OUT/port" \
    --workers 2 > "$OUT/server.log" 2>&1 & pids+=($!)
for _ in $(seq 600); do [ -s "$OUT/port" ] && break; sleep 0.1; done
PORT=$(sed -n 's/^grpc_port=//p' "$OUT/port")
[ -n "$PORT" ] || { echo "bridge_latency: the server wrote no port" >&2; cat "$OUT/server.log" >&2; exit 1; }
SERVER=127.0.0.1:$PORT

# BRIDGE_NICE=-10 (as root) runs the bridge ahead of everything else on a busy machine, to
# separate its own cost from waiting for a CPU.
nice -n "${BRIDGE_NICE:-0}" /usr/bin/time -f "%U %S" -o "$OUT/bridge.cpu" "$BIN/client_sdk/posecast-bridge" --server "$SERVER" --actor perf \
    --vmc "127.0.0.1:$VMC_PORT" --vrchat "127.0.0.1:$VRCHAT_PORT" --bvh-stream "127.0.0.1:$BVH_PORT" \
    --duration "$((SECONDS_RUN + 5))" --stats-json "$OUT/bridge.json" > "$OUT/bridge.log" 2>&1 &
bridge=$!; pids+=($bridge)
for _ in $(seq 100); do (exec 3<>/dev/tcp/127.0.0.1/"$BVH_PORT") 2>/dev/null && break; sleep 0.1; done
/usr/bin/python3 -c 'import socket,sys
c=socket.create_connection(("127.0.0.1", int(sys.argv[1])))
while c.recv(65536): pass' "$BVH_PORT" & pids+=($!)
sleep 1
"$BIN/sensor_agent/posecast-agent" simulate --server "$SERVER" --actor perf --rate "$RATE" --loop \
    --duration "$SECONDS_RUN" --stats-interval 0 > "$OUT/agent.log" 2>&1 & pids+=($!)
wait "$bridge" || { echo "bridge_latency: posecast-bridge failed" >&2; tail "$OUT/bridge.log" >&2; exit 1; }
cat "$OUT/bridge.json"
/usr/bin/python3 - "$OUT/bridge.json" "$RATE" "$SECONDS_RUN" "$OUT/bridge.cpu" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = s["actors"][0]
l = a["added_latency_ms"]
user, system = (float(x) for x in open(sys.argv[4]).read().split()[-2:])
print("bridge_latency: 1 actor x %s Hz for %s s: %d poses in, %d out, added latency p50 %.3f ms "
      "p99 %.3f ms max %.3f ms; send errors %d; bridge CPU %.1f us/pose (user %.2f s, system "
      "%.2f s, the SDK's threads included); load %s" % (
          sys.argv[2], sys.argv[3], a["poses_in"], a["poses_out"], l["p50"], l["p99"], l["max"],
          a["send_errors"], 1e6 * (user + system) / max(1, a["poses_in"]), user, system,
          open("/proc/loadavg").read().split()[0]))
PY
