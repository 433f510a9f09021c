#!/usr/bin/python3
"""Tests of the performance harness's own logic: tools/perf/report.py's grouping and median
choice of repeated load runs (scripts/perf.sh --repeat) and tools/perf/stall_probe.py."""
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import unittest

TOOLS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "perf")


def load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(TOOLS, name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


report = load("report")
stall_probe = load("stall_probe")


def fake_run(p99, missed=0, delivered=80, expected=80, stalled=0.01):
    stage = {"p50": 1.0, "p90": 1.5, "p99": p99, "max": p99 + 1}
    return {
        "meta": {"description": "fake", "cmds": ["posecast-bench ..."], "start_ns": "0",
                 "end_ns": "1000000000", "load_start": "0.1 0.2 0.3", "load_end": "0.1 0.2 0.3"},
        "samples": [],
        "stall_probe": {"stalled_fraction_max": stalled},
        "bench": {"latency_ms": stage, "frames_published": 10, "frames_rejected": 0,
                  "frames_delivered": delivered,
                  "subscribers": [{"missed": missed, "sequence_gaps": 0, "expected": expected}],
                  "publishers": [{"dropped_before_synthesis": 0}],
                  "stages": {s: stage for s in report.STAGES}},
    }


class GroupRunsTest(unittest.TestCase):
    def test_orders_further_runs_numerically_and_ignores_other_names(self):
        results = {"one_by_eight": "r1", "one_by_eight.run10": "r10", "one_by_eight.run2": "r2",
                   "one_by_eight.runx": "no", "one_by_eight_x": "no", "fast_120hz.run2": "no"}
        self.assertEqual(report.group_runs(results, "one_by_eight"), ["r1", "r2", "r10"])

    def test_single_run(self):
        self.assertEqual(report.group_runs({"soak": 1}, "soak"), [1])


class MedianRunTest(unittest.TestCase):
    def test_odd_count_takes_the_middle_p99(self):
        runs = [{"p99": 5.0}, {"p99": 1.0}, {"p99": 3.0}]
        self.assertEqual(report.median_run(runs)["p99"], 3.0)

    def test_even_count_takes_the_worse_middle(self):
        self.assertEqual(report.median_run([{"p99": 1.0}, {"p99": 9.0}])["p99"], 9.0)
        runs = [{"p99": x} for x in (4.0, 1.0, 3.0, 2.0)]
        self.assertEqual(report.median_run(runs)["p99"], 3.0)


class LoadSectionTest(unittest.TestCase):
    def test_reports_every_run_the_median_and_losses_over_all_runs(self):
        lines = []
        s = report.load_section("one_by_eight", [fake_run(2.0), fake_run(9.0, missed=3,
                                                                         delivered=77),
                                                 fake_run(3.0)], lines)
        self.assertEqual(s["runs"], 3)
        self.assertEqual(s["run"], 3)
        self.assertEqual(s["p99"], 3.0)
        self.assertEqual(s["all_missed"], 3)
        self.assertEqual(s["all_delivered"], 237)
        self.assertEqual(s["all_expected"], 240)
        text = "\n".join(lines)
        self.assertIn("3 runs, each against a fresh server; the figures below are run 3", text)
        self.assertIn("| 3 (median) | 1.00 % |", text)
        rows = report.target_rows("1 × 8 at 40 Hz", s, 2.0, 5.0, "nothing missed")
        self.assertEqual(rows[1], "| 1 × 8 at 40 Hz: p99 ≤ 5 ms | 3.00 ms (median of 3 runs) | "
                                  "**yes** |")
        self.assertIn("3 missed", rows[2])
        self.assertTrue(rows[2].endswith("**no** |"))

    def test_a_run_without_a_bench_report_is_named_and_skipped(self):
        lines = []
        broken = fake_run(1.0)
        del broken["bench"]
        s = report.load_section("one_by_eight", [broken, fake_run(4.0)], lines)
        self.assertEqual(s["run"], 2)
        self.assertIn("posecast-bench wrote no report for 1 of 2 runs", "\n".join(lines))


class StallProbeTest(unittest.TestCase):
    def test_summarise_counts_gaps_and_the_stalled_share(self):
        s = stall_probe.summarise(1, [500_000, 2_000_000, 4_000_000], 2.0)
        self.assertEqual(s, {"cpu": 1, "gaps": 3, "gaps_over_1ms": 2, "gaps_over_3ms": 1,
                             "stalled_ms": 6.5, "stalled_fraction": 0.00325, "max_gap_ms": 4.0})

    def test_no_gaps(self):
        s = stall_probe.summarise(0, [], 1.0)
        self.assertEqual((s["gaps"], s["stalled_fraction"], s["max_gap_ms"]), (0, 0.0, 0.0))

    def test_writes_one_entry_per_cpu(self):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "probe.json")
            subprocess.run([sys.executable, os.path.join(TOOLS, "stall_probe.py"), "--seconds",
                            "0.2", "--json", out], check=True, capture_output=True)
            with open(out) as f:
                probe = json.load(f)
        self.assertEqual([c["cpu"] for c in probe["cpus"]], sorted(os.sched_getaffinity(0)))
        self.assertEqual(probe["stalled_fraction_max"],
                         max(c["stalled_fraction"] for c in probe["cpus"]))
        for c in probe["cpus"]:
            self.assertGreaterEqual(c["stalled_fraction"], 0.0)
            self.assertLessEqual(c["stalled_fraction"], 1.0)

    def test_rejects_a_non_positive_duration(self):
        r = subprocess.run([sys.executable, os.path.join(TOOLS, "stall_probe.py"), "--seconds",
                            "0", "--json", os.devnull], capture_output=True, text=True)
        self.assertEqual(r.returncode, 2)
        self.assertIn("--seconds and --gap-us must be positive", r.stderr)


if __name__ == "__main__":
    unittest.main()
