#!/usr/bin/env bash
# The web gateway's load figures (docs/performance.md, "Web gateway"): posecast-server on the
# embedded default, the simulated IS-900 at 60 Hz through the sensor agent (actor "demo"),
# posecast-web, and tools/web/load.mjs holding N browser-protocol connections for S seconds.
# Everything on loopback; everything stopped at the end.
# Usage: tools/web/load.sh [--connections N] [--seconds S] [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
connections=200 seconds=30 out=out/web-load
while [ $# -gt 0 ]; do
  case "$1" in
    --connections) connections=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "load: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
BIN=${POSECAST_BUILD_DIR:-build}
[ -n "${POSECAST_SKIP_BUILD:-}" ] || scripts/build.sh posecast-server posecast-agent posecast-web >/dev/null
mkdir -p "$out"; out=$(cd "$out" && pwd)
rm -f "$out/ports" "$out/web_ports" "$out/is900"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
"$BIN/server/posecast-server" --listen 127.0.0.1:0 --metrics-listen off --port-file "$out/ports" \
  >"$out/server.log" 2>&1 & pids+=($!)
for _ in $(seq 600); do [ -f "$out/ports" ] && break; sleep 0.1; done
server=127.0.0.1:$(sed -n 's/^grpc_port=//p' "$out/ports")
"$BIN/sensor_agent/posecast-agent" simulate-is900 --link "$out/is900" --rate 60 >"$out/simulator.log" 2>&1 & pids+=($!)
for _ in $(seq 100); do [ -e "$out/is900" ] && break; sleep 0.1; done
"$BIN/sensor_agent/posecast-agent" is900 --device "$out/is900" --server "$server" --actor demo \
  >"$out/agent.log" 2>&1 & pids+=($!)
"$BIN/client_sdk/web/posecast-web" --server "$server" --listen 127.0.0.1:0 --port-file "$out/web_ports" \
  --max-streams $((connections + 16)) >"$out/web.log" 2>&1 & web_pid=$!; pids+=($web_pid)
for _ in $(seq 300); do [ -f "$out/web_ports" ] && break; sleep 0.1; done
url=http://127.0.0.1:$(sed -n 's/^http_port=//p' "$out/web_ports")
sleep 5  # the server's database and the agent's first frames
node tools/web/load.mjs --url "$url" --actor demo --connections "$connections" --seconds "$seconds" \
  --gateway-pid "$web_pid" --json "$out/load.json"
