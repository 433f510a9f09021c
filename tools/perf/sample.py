#!/usr/bin/python3
"""Samples a posecast-server process once per interval for scripts/perf.sh.

Each line of --out is one JSON object: unix time (s), the process's VmRSS/VmHWM (KiB), its
threads, its CPU time (utime+stime, s) from /proc/PID/stat, and the server's counters and
end-to-end / stage histogram buckets scraped from GET /metrics. Stops when the process is gone
or on SIGTERM. Standard library only.
"""
import argparse
import json
import os
import signal
import sys
import time
import urllib.request

KEEP_PREFIXES = (
    "posecast_frames_", "posecast_rejects_total", "posecast_solve_failures_total",
    "posecast_subscribers", "posecast_publishers", "posecast_actors", "posecast_ready",
    "posecast_end_to_end_seconds_bucket", "posecast_queue_wait_seconds_bucket",
    "posecast_ingest_seconds_bucket", "posecast_fanout_seconds_bucket",
    "posecast_solve_seconds_bucket", "posecast_actor_frames_in_total",
    "posecast_actor_frames_rejected_total")

stop = False


def on_term(signum, frame):
    global stop
    stop = True


def proc_status(pid):
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key.lower() + "_kb"] = int(value.split()[0])
            elif key == "Threads":
                out["threads"] = int(value)
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    out["cpu_s"] = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
    return out


def scrape(port):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=0.8) as r:
            text = r.read().decode()
    except OSError:
        return None
    samples = {}
    for line in text.splitlines():
        if not line or line[0] == "#" or not line.startswith(KEEP_PREFIXES):
            continue
        name, _, value = line.rpartition(" ")
        samples[name] = float(value)
    return samples


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pid", type=int, required=True)
    parser.add_argument("--metrics-port", type=int, default=0)
    parser.add_argument("--interval", type=float, default=1.0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    next_t = time.time()
    with open(args.out, "a") as out:
        while not stop:
            try:
                row = {"t": time.time(), **proc_status(args.pid)}
            except (FileNotFoundError, ProcessLookupError):
                break
            if args.metrics_port:
                row["metrics"] = scrape(args.metrics_port)
            out.write(json.dumps(row) + "\n")
            out.flush()
            next_t += args.interval
            time.sleep(max(0.0, next_t - time.time()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
