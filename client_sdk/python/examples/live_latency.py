#!/usr/bin/env python3
"""Prints an actor's live latency, one line per second: poses received, and the capture →
client latency p50 / p99 / max over that second, split into the server's stages.

    PYTHONPATH=build/client_sdk/python python3 live_latency.py --server 127.0.0.1:50051 --actor alice

--count N stops after N poses (and prints the totals line), --token-file FILE sends a token.
"""
import argparse
import sys
import time

import posecast


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default="127.0.0.1:50051", help="HOST:PORT")
    parser.add_argument("--actor", required=True)
    parser.add_argument("--token-file")
    parser.add_argument("--count", type=int, help="stop after N poses")
    args = parser.parse_args()

    window, everything = [], []
    next_line = time.monotonic() + 1.0
    with posecast.Client(args.server, token_file=args.token_file) as client:
        try:
            for pose in client.subscribe(args.actor, max_poses=args.count):
                t = pose.times
                window.append((pose.latency_s, (t.solved_ns - t.capture_ns) * 1e-9,
                               (t.client_received_ns - t.solved_ns) * 1e-9))
                everything.append(pose.latency_s)
                if time.monotonic() >= next_line:
                    next_line += 1.0
                    print_line(args.actor, window)
                    window = []
        except posecast.Error as e:
            print("live_latency: %s" % e, file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            pass
    if window:
        print_line(args.actor, window)
    if everything:
        print("total %s: %d poses, latency p50 %.3f ms p99 %.3f ms max %.3f ms" % (
            args.actor, len(everything), 1e3 * percentile(everything, 0.5),
            1e3 * percentile(everything, 0.99), 1e3 * max(everything)))
    return 0


def print_line(actor, window):
    latency = [w[0] for w in window]
    print("%s: %d poses/s latency p50 %.3f ms p99 %.3f ms max %.3f ms "
          "(capture->solved p50 %.3f ms, solved->client p50 %.3f ms)" % (
              actor, len(window), 1e3 * percentile(latency, 0.5),
              1e3 * percentile(latency, 0.99), 1e3 * max(latency),
              1e3 * percentile([w[1] for w in window], 0.5),
              1e3 * percentile([w[2] for w in window], 0.5)), flush=True)


if __name__ == "__main__":
    sys.exit(main())
