#!/usr/bin/python3
"""Measures how much CPU time this machine takes away from a busy thread, per CPU.

One process per CPU, pinned to it, reads the monotonic clock in a tight loop for --seconds and
records every gap longer than --gap-us between consecutive reads. On an otherwise idle machine a
loop like this is only ever interrupted for microseconds; gaps of milliseconds mean the CPU went
to something else (another runnable task such as a kernel thread, or, in a VM, the hypervisor
running another guest's vCPU). scripts/perf.sh runs it before each load run, so every latency
figure comes with the share of time the machine was losing at the time. Writes one JSON object:
{"seconds", "gap_us", "cpus": [{"cpu", "gaps", "gaps_over_1ms", "gaps_over_3ms",
"stalled_ms", "stalled_fraction", "max_gap_ms"}], "stalled_fraction_max"}. Standard library only.
"""
import argparse
import json
import multiprocessing
import os
import sys
import time


def probe(cpu, seconds, gap_ns, results):
    os.sched_setaffinity(0, {cpu})
    clock = time.perf_counter_ns
    last = clock()
    end = last + int(seconds * 1e9)
    gaps = []
    while last < end:
        now = clock()
        if now - last > gap_ns:
            gaps.append(now - last)
        last = now
    results.put((cpu, gaps))


def summarise(cpu, gaps_ns, seconds):
    gaps_ms = [g / 1e6 for g in gaps_ns]
    stalled = sum(gaps_ms)
    return {
        "cpu": cpu,
        "gaps": len(gaps_ms),
        "gaps_over_1ms": sum(g > 1.0 for g in gaps_ms),
        "gaps_over_3ms": sum(g > 3.0 for g in gaps_ms),
        "stalled_ms": round(stalled, 3),
        "stalled_fraction": round(stalled / (seconds * 1e3), 5),
        "max_gap_ms": round(max(gaps_ms, default=0.0), 3),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--gap-us", type=float, default=200.0)
    parser.add_argument("--json", required=True, help="file to write")
    args = parser.parse_args()
    if not args.seconds > 0 or not args.gap_us > 0:
        parser.error("--seconds and --gap-us must be positive")
    cpus = sorted(os.sched_getaffinity(0))
    results = multiprocessing.Queue()
    workers = [multiprocessing.Process(target=probe,
                                       args=(c, args.seconds, int(args.gap_us * 1e3), results))
               for c in cpus]
    for w in workers:
        w.start()
    per_cpu = [summarise(cpu, gaps, args.seconds)
               for cpu, gaps in sorted(results.get() for _ in workers)]
    for w in workers:
        w.join()
    report = {"seconds": args.seconds, "gap_us": args.gap_us, "cpus": per_cpu,
              "stalled_fraction_max": max(c["stalled_fraction"] for c in per_cpu)}
    with open(args.json, "w") as f:
        json.dump(report, f, indent=1)
    print(" ".join(f"cpu{c['cpu']}: {100 * c['stalled_fraction']:.2f} % stalled "
                   f"({c['gaps_over_1ms']} gaps > 1 ms, max {c['max_gap_ms']:.1f} ms)"
                   for c in per_cpu))
    return 0


if __name__ == "__main__":
    sys.exit(main())
