#!/usr/bin/env bash
# Load, soak and fault scenarios against real posecast-server processes on loopback; writes
# docs/performance.md with tables and PNG plots (tools/perf/report.py, python3-matplotlib).
#
# Usage: scripts/perf.sh [--quick] [--soak-seconds N] [--only LIST] [--repeat N] [--out DIR]
#                        [--doc FILE] [--no-build]
#   --quick          short durations (a smoke run); writes DIR/performance.md, not docs/
#   --soak-seconds N length of the soak (default 600; 20 with --quick)
#   --only LIST      comma-separated scenario names (default: all), from:
#                    one_by_eight one_by_eight_one_cpu sixteen_by_sixteen
#                    sixteen_by_sixteen_aligned fast_120hz soak
#                    agent_restart server_restart stalled_subscriber silent_sensor outlier_storm
#                    malformed_flood
#   --repeat N       run each load scenario N times (default 1), each against a fresh server,
#                    results in NAME, NAME.run2, ...; the page reports every run and the median
#   --out DIR        raw results (default out/perf, out/perf-quick with --quick)
#   --doc FILE       the page to write (default docs/performance.md; DIR/performance.md quick)
#   --no-build       use the binaries in build/ as they are
# Before each load run, tools/perf/stall_probe.py measures for 3 s how much time the machine
# takes from a busy thread on each CPU (other tasks, the hypervisor); the page shows it per run.
# Every process this script starts is stopped (by its pid) when it exits, also on Ctrl-C.
# The cluster's figures (NATS, edges, forwarding) come from tools/perf/cluster_perf.py, run on
# its own; the page includes its last section (tools/perf/cluster.md).
# Scenarios that need posecast-agent are skipped (and say so in the page) when it is not built.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BIN=$ROOT/${POSECAST_BUILD_DIR:-build}
PY=/usr/bin/python3  # Debian's, which has python3-matplotlib

quick=0
soak_seconds=""
only=""
out=""
doc=""
build=1
repeat=1
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1; shift ;;
    --soak-seconds) soak_seconds=$2; shift 2 ;;
    --only) only=$2; shift 2 ;;
    --repeat) repeat=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --doc) doc=$2; shift 2 ;;
    --no-build) build=0; shift ;;
    -h|--help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "perf: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ $quick -eq 1 ]; then
  : "${soak_seconds:=20}" "${out:=out/perf-quick}"
  run_s=5 pre_s=4 post_s=6 fault_s=3 down_s=2
else
  : "${soak_seconds:=600}" "${out:=out/perf}"
  run_s=30 pre_s=10 post_s=15 fault_s=5 down_s=2
fi
: "${doc:=$([ $quick -eq 1 ] && echo "$out/performance.md" || echo docs/performance.md)}"
case "$soak_seconds" in ''|*[!0-9]*) echo "perf: --soak-seconds expects whole seconds" >&2; exit 2 ;; esac
case "$repeat" in ''|0|*[!0-9]*) echo "perf: --repeat expects a positive whole number" >&2; exit 2 ;; esac

ALL="one_by_eight one_by_eight_one_cpu sixteen_by_sixteen sixteen_by_sixteen_aligned fast_120hz soak agent_restart server_restart stalled_subscriber silent_sensor outlier_storm malformed_flood"
selected=${only//,/ }
: "${selected:=$ALL}"
for s in $selected; do
  case " $ALL " in *" $s "*) ;; *) echo "perf: unknown scenario '$s'" >&2; exit 2 ;; esac
done

if [ $build -eq 1 ]; then
  targets=(posecast-server posecast-bench posecast-sub)
  if grep -q 'posecast-agent' sensor_agent/CMakeLists.txt 2>/dev/null; then targets+=(posecast-agent); fi
  scripts/build.sh "${targets[@]}" >/dev/null
fi
SERVER=$BIN/server/posecast-server
BENCH=$BIN/client_sdk/posecast-bench
SUB=$BIN/client_sdk/posecast-sub
AGENT=$BIN/sensor_agent/posecast-agent
for b in "$SERVER" "$BENCH" "$SUB"; do
  [ -x "$b" ] || { echo "perf: $b is not built (scripts/build.sh $(basename "$b"))" >&2; exit 1; }
done
"$PY" -c 'import matplotlib' 2>/dev/null ||
  { echo "perf: $PY has no matplotlib: apt-get install python3-matplotlib (scripts/setup.sh)" >&2; exit 1; }
have_agent=0
[ -x "$AGENT" ] && have_agent=1

mkdir -p "$out"
out=$(cd "$out" && pwd)

# --- process bookkeeping: every pid we start, stopped by pid on exit -------------------------
pids=()
track() { pids+=("$1"); }
stop_pid() {  # stop_pid PID [signal]: CONT (it may be stopped), the signal, wait up to 10 s, KILL
  local pid=$1 sig=${2:-TERM}
  kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null || true; return 0; }
  kill -CONT "$pid" 2>/dev/null || true
  kill "-$sig" "$pid" 2>/dev/null || true
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -KILL "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
}
stop_all() {
  local pid
  for pid in "${pids[@]:-}"; do [ -n "$pid" ] && stop_pid "$pid"; done
  pids=()
}
cleanup() {
  trap - INT TERM EXIT
  stop_all
}
trap cleanup EXIT
trap 'echo; echo "perf: interrupted, stopping"; exit 130' INT TERM

now_ns() { date +%s%N; }
loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

# --- one scenario's directory and its meta file (key value lines, read by report.py) --------
dir=""
begin() {  # begin NAME DESCRIPTION
  dir=$out/$1
  rm -rf "$dir"; mkdir -p "$dir"
  {
    echo "name $1"
    echo "description $2"
    echo "start_ns $(now_ns)"
    echo "load_start $(loadavg)"
  } >"$dir/meta"
  echo "perf: [$1] $2 (load average $(loadavg))"
}
meta() { echo "$*" >>"$dir/meta"; }
event() { meta "event $1 $(now_ns)"; }
finish() {
  meta "load_end $(loadavg)"
  meta "end_ns $(now_ns)"
  stop_all
}
skip() {
  meta "skipped $1"
  echo "perf: [$(basename "$dir")] skipped: $1"
  finish
}

# --- server ----------------------------------------------------------------------------------
server_pid="" grpc_port="" metrics_port="" sampler_pid=""
cpu_wrap=()  # a command prefix for the server and the bench (taskset), empty by default
start_server() {  # start_server [--listen ADDR] [server flags...]
  local listen=127.0.0.1:0
  if [ "${1:-}" = --listen ]; then listen=$2; shift 2; fi
  rm -f "$dir/ports"
  "${cpu_wrap[@]}" "$SERVER" --listen "$listen" --metrics-listen 127.0.0.1:0 --port-file "$dir/ports" "$@" \
    >>"$dir/server.log" 2>&1 &
  server_pid=$!; track "$server_pid"
  for _ in $(seq 200); do [ -f "$dir/ports" ] && break; sleep 0.05; done
  [ -f "$dir/ports" ] || { echo "perf: the server did not start; see $dir/server.log" >&2; exit 1; }
  grpc_port=$(sed -n 's/^grpc_port=//p' "$dir/ports")
  metrics_port=$(sed -n 's/^metrics_port=//p' "$dir/ports")
  for _ in $(seq 600); do
    curl -sf "http://127.0.0.1:$metrics_port/readyz" >/dev/null 2>&1 && break
    sleep 0.05
  done
  curl -sf "http://127.0.0.1:$metrics_port/readyz" >/dev/null ||
    { echo "perf: the server did not become ready; see $dir/server.log" >&2; exit 1; }
  "$PY" "$ROOT/tools/perf/sample.py" --pid "$server_pid" --metrics-port "$metrics_port" \
    --out "$dir/samples.jsonl" &
  sampler_pid=$!; track "$sampler_pid"
  meta "server_pid $server_pid"
  meta "cmd ${cpu_wrap[*]}${cpu_wrap:+ }$(basename "$SERVER") --listen $listen --metrics-listen 127.0.0.1:0 --port-file ports${*:+ $*}"
}
server=""  # HOST:PORT of the current server
set_server() { server=127.0.0.1:$grpc_port; }

run_bench() {  # run_bench NAME BENCH-FLAGS... (waits for it; its CPU time to NAME.cpu.json)
  local name=$1; shift
  meta "cmd ${cpu_wrap[*]}${cpu_wrap:+ }$(basename "$BENCH") --server 127.0.0.1:PORT $* --json $name.json"
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -o "$dir/$name.cpu.json" -f '{"user_s": %U, "sys_s": %S, "wall_s": %e}' \
      "${cpu_wrap[@]}" "$BENCH" --server "$server" "$@" --json "$dir/$name.json" 2>"$dir/$name.log"
  else
    "${cpu_wrap[@]}" "$BENCH" --server "$server" "$@" --json "$dir/$name.json" 2>"$dir/$name.log"
  fi
}
start_sub() {  # start_sub NAME ACTOR SECONDS: posecast-sub with per-frame JSON; sets sub_pid
  meta "cmd $(basename "$SUB") --server 127.0.0.1:PORT --actor $2 --seconds $3 --json $1.json --quiet"
  "$SUB" --server "$server" --actor "$2" --seconds "$3" --json "$dir/$1.json" --quiet \
    2>"$dir/$1.log" &
  sub_pid=$!; track "$sub_pid"
}
start_agent() {  # start_agent NAME ACTOR AGENT-SOURCE-ARGS...: sets agent_pid
  local name=$1 actor=$2; shift 2
  meta "cmd $(basename "$AGENT") $* --server 127.0.0.1:PORT --actor $actor --stats-json $name.json"
  "$AGENT" "$@" --server "$server" --actor "$actor" --stats-json "$dir/$name.json" \
    >>"$dir/$name.log" 2>&1 &
  agent_pid=$!; track "$agent_pid"
}
wait_pids() { local p; for p in "$@"; do wait "$p" || true; done; }

# --- load scenarios --------------------------------------------------------------------------
load_scenario() {  # load_scenario NAME DESCRIPTION ACTORS SUBSCRIBERS RATE [BENCH-FLAGS...]
  local run name
  rm -rf "$out/$1".run*  # earlier runs of a larger --repeat
  for run in $(seq "$repeat"); do
    name=$1; [ "$run" -gt 1 ] && name=$1.run$run
    begin "$name" "$2"
    meta "run $run of $repeat"
    echo "perf: [$name] machine before the run: $("$PY" "$ROOT/tools/perf/stall_probe.py" \
      --seconds 3 --json "$dir/stall_probe.json")"
    start_server; set_server
    meta "target $3 $4 $5"
    run_bench bench --actors "$3" --subscribers "$4" --rate "$5" --seconds "$run_s" "${@:6}" ||
      echo "perf: [$name] posecast-bench failed; see $dir/bench.log" >&2
    finish
  done
}

scenario_one_by_eight() { load_scenario one_by_eight "1 actor x 8 subscribers at 40 Hz" 1 8 40; }
# The same with the server and the bench on one CPU (the first this script may use): no
# hand-off of a frame has to wake the other vCPU, which is what this VM makes slow
# (docs/operations.md, "Latency on virtual machines").
scenario_one_by_eight_one_cpu() {
  cpu_wrap=(taskset -c "$(taskset -pc $$ | sed 's/.*: //; s/[-,].*//')")
  load_scenario one_by_eight_one_cpu \
    "1 actor x 8 subscribers at 40 Hz, server and bench on one CPU (${cpu_wrap[*]})" 1 8 40
  cpu_wrap=()
}
scenario_sixteen_by_sixteen() {
  load_scenario sixteen_by_sixteen "16 actors x 16 subscribers at 40 Hz" 16 16 40
}
scenario_sixteen_by_sixteen_aligned() {
  load_scenario sixteen_by_sixteen_aligned \
    "16 actors x 16 subscribers at 40 Hz, publishers aligned (all capture at the same instant)" \
    16 16 40 --aligned
}
scenario_fast_120hz() { load_scenario fast_120hz "4 actors x 4 subscribers at 120 Hz" 4 4 120; }

scenario_soak() {
  begin soak "soak: 4 actors x 4 subscribers at 40 Hz for $soak_seconds s, RSS sampled every second"
  start_server; set_server
  start_sub watch bench-0 $((soak_seconds + 2))
  local watch=$sub_pid
  run_bench bench --actors 4 --subscribers 4 --rate 40 --seconds "$soak_seconds" --warmup 1 ||
    echo "perf: [soak] posecast-bench failed; see $dir/bench.log" >&2
  wait_pids "$watch"
  finish
}

# --- fault scenarios -------------------------------------------------------------------------
# Each: a steady stream observed by posecast-sub processes that write every pose (sequence,
# capture and receive times, latency, missed); the script stamps the fault's start and end as
# events; report.py derives the outage, the poses lost and the recovery time from them.
total_fault_s=$((pre_s + fault_s + post_s))

scenario_stalled_subscriber() {
  begin stalled_subscriber "one of three subscribers SIGSTOPped for ${fault_s} s (publisher: posecast-bench)"
  start_server; set_server
  local subs=() i
  for i in 0 1 2; do start_sub "sub$i" stall-0 $((total_fault_s + 3)); subs+=("$sub_pid"); done
  meta "stalled sub0"
  run_bench bench --actors 1 --subscribers 0 --rate 40 --seconds "$total_fault_s" --warmup 0 \
    --actor-prefix stall >/dev/null &
  local bench=$!; track "$bench"
  sleep "$((pre_s + 1))"
  event fault_start; kill -STOP "${subs[0]}"
  sleep "$fault_s"
  kill -CONT "${subs[0]}"; event fault_end
  wait_pids "$bench" "${subs[@]}"
  finish
}

scenario_malformed_flood() {
  begin malformed_flood "1 actor x 4 subscribers at 40 Hz, then the same with 2000 malformed frames/s on another stream"
  start_server; set_server
  run_bench baseline --actors 1 --subscribers 4 --rate 40 --seconds "$run_s" --actor-prefix base ||
    echo "perf: [malformed_flood] baseline failed; see $dir/baseline.log" >&2
  event fault_start
  run_bench bench --actors 1 --subscribers 4 --rate 40 --seconds "$run_s" --actor-prefix flood \
    --malformed-rate 2000 || echo "perf: [malformed_flood] flood failed; see $dir/bench.log" >&2
  event fault_end
  finish
}

agent_sim=(simulate --loop --rate 40)
scenario_agent_restart() {
  begin agent_restart "agent (posecast-agent simulate, 40 Hz) killed with SIGKILL, restarted ${down_s} s later"
  [ $have_agent -eq 1 ] || { skip "posecast-agent is not built"; return; }
  start_server; set_server
  local subs=() i
  for i in 0 1; do start_sub "sub$i" agent $((total_fault_s + 3)); subs+=("$sub_pid"); done
  start_agent agent1 agent "${agent_sim[@]}"
  sleep "$pre_s"
  event fault_start; kill -KILL "$agent_pid"; wait "$agent_pid" 2>/dev/null || true
  sleep "$down_s"
  event fault_end; start_agent agent2 agent "${agent_sim[@]}"
  local agent2=$agent_pid
  wait_pids "${subs[@]}"
  stop_pid "$agent2" INT
  finish
}

scenario_server_restart() {
  begin server_restart "server killed with SIGKILL, restarted on the same port ${down_s} s later (agent and subscribers reconnect)"
  [ $have_agent -eq 1 ] || { skip "posecast-agent is not built"; return; }
  start_server; set_server
  local port=$grpc_port subs=() i
  for i in 0 1; do start_sub "sub$i" agent $((total_fault_s + 8)); subs+=("$sub_pid"); done
  start_agent agent agent "${agent_sim[@]}" --reconnect-max-ms 500
  local agent=$agent_pid
  sleep "$pre_s"
  event fault_start
  kill -KILL "$sampler_pid" "$server_pid"; wait "$server_pid" 2>/dev/null || true
  sleep "$down_s"
  event restart
  start_server --listen "127.0.0.1:$port"
  event fault_end
  wait_pids "${subs[@]}"
  stop_pid "$agent" INT
  finish
}

scenario_silent_sensor() {
  begin silent_sensor "IS-900 station 3 (left hand) silent for ${fault_s} s (posecast-agent simulate-is900 -> is900, 60 Hz)"
  [ $have_agent -eq 1 ] || { skip "posecast-agent is not built"; return; }
  start_server; set_server
  meta "rate 60"
  local link=$dir/is900 silent_at=$((pre_s + 2))
  local subs=() i
  for i in 0 1; do start_sub "sub$i" silent $((total_fault_s + 4)); subs+=("$sub_pid"); done
  meta "cmd $(basename "$AGENT") simulate-is900 --link is900 --faults silent:3:$silent_at:$fault_s"
  local t0; t0=$(now_ns)
  "$AGENT" simulate-is900 --link "$link" --faults "silent:3:$silent_at:$fault_s" \
    >"$dir/simulator.log" 2>&1 &
  track $!
  for _ in $(seq 100); do [ -e "$link" ] && break; sleep 0.05; done
  start_agent agent silent is900 --device "$link"
  local agent=$agent_pid
  # The simulator's fault clock starts with the simulator.
  meta "event fault_start $((t0 + silent_at * 1000000000))"
  meta "event fault_end $((t0 + (silent_at + fault_s) * 1000000000))"
  wait_pids "${subs[@]}"
  stop_pid "$agent" INT
  finish
}

# posecast-agent simulate applies --noise to a whole run, so the storm is a second agent run
# between two clean ones on the same actor (each swap costs the agent's start-up).
scenario_outlier_storm() {
  begin outlier_storm "position outliers on 30 % of site readings (0.3-1.0 m) for ${fault_s} s between clean runs (posecast-agent simulate, 40 Hz)"
  [ $have_agent -eq 1 ] || { skip "posecast-agent is not built"; return; }
  start_server; set_server
  local subs=() i
  for i in 0 1; do start_sub "sub$i" storm $((total_fault_s + 6)); subs+=("$sub_pid"); done
  start_agent clean1 storm "${agent_sim[@]}"
  sleep "$pre_s"
  event swap1
  stop_pid "$agent_pid" INT
  start_agent storm storm "${agent_sim[@]}" --noise outliers=0.3,outlier_min=0.3,outlier_max=1.0
  event fault_start
  sleep "$fault_s"
  event swap2
  stop_pid "$agent_pid" INT
  start_agent clean2 storm "${agent_sim[@]}"
  event fault_end
  local agent=$agent_pid
  wait_pids "${subs[@]}"
  stop_pid "$agent" INT
  finish
}

echo "perf: results in $out, page $doc (machine: $(nproc) cores, load average $(loadavg))"
for s in $selected; do "scenario_$s"; done
"$PY" "$ROOT/tools/perf/report.py" --results "$out" --doc "$doc" \
  --plots "$(dirname "$doc")/performance" --soak-seconds "$soak_seconds" \
  $([ $quick -eq 1 ] && echo --quick)
echo "perf: wrote $doc"
