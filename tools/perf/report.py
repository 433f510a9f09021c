#!/usr/bin/python3
"""Turns scripts/perf.sh results into docs/performance.md and its PNG plots.

Reads RESULTS/<scenario>/{meta, bench.json, samples.jsonl, sub*.json, watch.json, ...} as
written by scripts/perf.sh and writes the page (tables against the DESIGN.md §5 targets) and
PNGs under --plots. Needs python3-matplotlib (Debian).
"""
import argparse
import json
import os
import platform
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# DESIGN.md §5.
TARGET_1X8_P50_MS = 2.0
TARGET_1X8_P99_MS = 5.0
TARGET_16X16_P99_MS = 20.0
# "Memory flat": RSS growth from the end of the first minute to the end of the soak.
SOAK_FLAT_GROWTH_MIB = 2.0
# A pose counts as "fresh again" after a fault once its latency is within this many times the
# subscriber's pre-fault p99 (and never stricter than FRESH_FLOOR_MS).
FRESH_P99_FACTOR = 2.0
FRESH_FLOOR_MS = 5.0
# After a data-quality fault, the solver's position error counts as recovered once it is within
# this factor of its pre-fault median (and every site is back).
QUALITY_ERROR_FACTOR = 1.5
PUBLISH_RATE_HZ = 40.0

STAGES = ["ingest", "queue_wait", "solve", "fanout", "delivery", "end_to_end"]
E2E_BOUNDS = None  # filled from the first /metrics sample


def read_meta(path):
    meta = {"events": {}, "cmds": []}
    with open(path) as f:
        for line in f:
            key, _, value = line.rstrip("\n").partition(" ")
            if key == "event":
                name, _, ns = value.partition(" ")
                meta["events"][name] = int(ns)
            elif key == "cmd":
                meta["cmds"].append(value)
            else:
                meta[key] = value
    return meta


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def load_samples(path):
    rows = []
    try:
        with open(path) as f:
            for line in f:
                try:
                    rows.append(json.loads(line))
                except ValueError:
                    pass
    except OSError:
        pass
    return rows


def percentile(values, q):
    """Nearest rank, like posecast-bench."""
    if not values:
        return float("nan")
    v = sorted(values)
    k = max(0, min(len(v) - 1, int(-(-q * len(v) // 1)) - 1))
    return v[k]


def fmt(x, digits=2):
    if x is None or (isinstance(x, float) and x != x):
        return "–"
    if isinstance(x, int):
        return str(x)
    return f"{x:.{digits}f}"


def ok(flag):
    return "**yes**" if flag else "**no**"


def cpu_and_rss(samples, t0=None, t1=None):
    rows = [r for r in samples if (t0 is None or r["t"] >= t0) and (t1 is None or r["t"] <= t1)]
    if len(rows) < 2:
        return float("nan"), float("nan")
    cpu = (rows[-1]["cpu_s"] - rows[0]["cpu_s"]) / max(1e-9, rows[-1]["t"] - rows[0]["t"])
    return cpu, max(r["vmrss_kb"] for r in rows) / 1024.0


def cpu_per_pose(res, t0, t1):
    """(server µs, bench µs) of CPU per pose the server wrote, and the bench's CPU in cores.

    Server: its CPU time and posecast_frames_out_total between the first and last samples of
    the scenario. Bench: its user + system time (bench.cpu.json, from /usr/bin/time) over the
    poses the server wrote to it in the same window (the bench is its only subscriber)."""
    rows = [r for r in res.get("samples", []) if t0 <= r["t"] <= t1 and r.get("metrics")]
    nan = float("nan")
    if len(rows) < 2:
        return nan, nan, nan
    out = (rows[-1]["metrics"].get("posecast_frames_out_total", 0) -
           rows[0]["metrics"].get("posecast_frames_out_total", 0))
    if out <= 0:
        return nan, nan, nan
    server_us = 1e6 * (rows[-1]["cpu_s"] - rows[0]["cpu_s"]) / out
    usage = res.get("bench.cpu")
    if not usage:
        return server_us, nan, nan
    bench_s = usage["user_s"] + usage["sys_s"]
    # The bench's poses all fall inside the server's sampled window; its wall time includes its
    # set-up (database build, connections), so cores are over its own wall time.
    all_out = rows[-1]["metrics"].get("posecast_frames_out_total", 0)
    return server_us, 1e6 * bench_s / max(1, all_out), bench_s / max(1e-9, usage["wall_s"])


def histogram_quantile(buckets, q):
    """buckets: [(upper bound, cumulative count)] sorted, last +Inf. Prometheus-style."""
    if not buckets or buckets[-1][1] <= 0:
        return float("nan")
    total = buckets[-1][1]
    rank = q * total
    prev_bound, prev_count = 0.0, 0.0
    for bound, count in buckets:
        if count >= rank:
            if bound == float("inf"):
                return prev_bound
            if count == prev_count:
                return bound
            return prev_bound + (bound - prev_bound) * (rank - prev_count) / (count - prev_count)
        prev_bound, prev_count = bound, count
    return prev_bound


def e2e_buckets(metrics, family="posecast_end_to_end_seconds_bucket"):
    out = []
    for key, value in (metrics or {}).items():
        if key.startswith(family + "{le="):
            le = key.split('"')[1]
            out.append((float("inf") if le == "+Inf" else float(le), value))
    return sorted(out)


def server_quantile_series(samples, q, window_s=10.0):
    """Server-side end-to-end quantile per window from histogram deltas."""
    rows = [r for r in samples if r.get("metrics")]
    ts, vs = [], []
    i = 0
    while i < len(rows):
        j = i
        while j < len(rows) and rows[j]["t"] - rows[i]["t"] < window_s:
            j += 1
        if j >= len(rows):
            break
        a, b = e2e_buckets(rows[i]["metrics"]), e2e_buckets(rows[j]["metrics"])
        if a and b and len(a) == len(b):
            delta = [(bb[0], bb[1] - aa[1]) for aa, bb in zip(a, b)]
            ts.append(rows[j]["t"])
            vs.append(histogram_quantile(delta, q) * 1e3)
        i = j
    return ts, vs


# ---------------------------------------------------------------------------------------------
# Load scenarios


def group_runs(results, name):
    """results[name] and its further runs NAME.run2, NAME.run3, ... (scripts/perf.sh --repeat),
    in run order."""
    prefix = name + ".run"
    extra = sorted((int(k[len(prefix):]), k) for k in results
                   if k.startswith(prefix) and k[len(prefix):].isdigit())
    return [results[name]] + [results[k] for _, k in extra]


def load_summary(name, res):
    """The figures of one load run (None when posecast-bench wrote no report)."""
    meta, bench, samples = res["meta"], res.get("bench"), res.get("samples", [])
    if bench is None:
        return None
    lat = bench["latency_ms"]
    subs = bench["subscribers"]
    t0 = int(meta["start_ns"]) / 1e9
    t1 = int(meta["end_ns"]) / 1e9
    cpu, rss = cpu_and_rss(samples, t0, t1)
    server_us, bench_us, bench_cores = cpu_per_pose(res, t0, t1)
    probe = res.get("stall_probe")
    return {
        "name": name,
        "p50": lat["p50"],
        "p90": lat["p90"],
        "p99": lat["p99"],
        "max": lat["max"],
        "missed": sum(s["missed"] for s in subs),
        "gaps": sum(s["sequence_gaps"] for s in subs),
        "dropped": sum(p.get("dropped_before_synthesis", 0) for p in bench["publishers"]),
        "published": bench["frames_published"],
        "rejected": bench["frames_rejected"],
        "delivered": bench["frames_delivered"],
        "expected": sum(s["expected"] for s in subs),
        "stages": bench["stages"],
        "load_span": f"{meta.get('load_start', '?')} → {meta.get('load_end', '?')}",
        "load": f"{meta.get('load_start', '?').split()[0]}",
        "stalled": probe["stalled_fraction_max"] if probe else float("nan"),
        "cpu": cpu,
        "bench_cpu": bench_cores,
        "server_us": server_us,
        "bench_us": bench_us,
        "rss": rss,
    }


def median_run(summaries):
    """The run whose end-to-end p99 is the median (the worse middle one of an even count)."""
    ranked = sorted(summaries, key=lambda s: s["p99"])
    return ranked[len(ranked) // 2]


def load_section(name, runs, lines):
    """Writes one load scenario (one or more runs, each {"meta", "bench", ...}); returns the
    summary that stands for it: the only run, or the median run by p99 with all of them."""
    meta = runs[0]["meta"]
    lines.append(f"### {meta.get('description', name)}\n")
    summaries = [load_summary(name, r) for r in runs]
    if any(s is None for s in summaries):
        lines.append("posecast-bench wrote no report for "
                     f"{sum(s is None for s in summaries)} of {len(runs)} runs (see its log in "
                     "the results folder).\n")
    for i, s in enumerate(summaries):
        if s is not None:
            s["run"] = i + 1
    summaries = [s for s in summaries if s is not None]
    if not summaries:
        return None
    chosen = median_run(summaries)
    res = runs[chosen["run"] - 1]
    lines.append("```sh\n" + "\n".join(res["meta"]["cmds"]) + "\n```\n")
    if len(summaries) > 1:
        lines.append(
            f"{len(summaries)} runs, each against a fresh server; the figures below are run "
            f"{chosen['run']}, the median by end-to-end p99. *Machine stalled* is the largest "
            "per-CPU share of time `tools/perf/stall_probe.py` lost in the 3 s before the run "
            "(a pinned busy loop; gaps over 0.2 ms).\n")
        lines.append("| run | machine stalled | p50 (ms) | p90 | p99 | max | solve p50 / p99 | "
                     "fan-out p99 | delivery p99 | missed | delivered of expected |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for s in summaries:
            st = s["stages"]
            lines.append(
                f"| {s['run']}{' (median)' if s is chosen else ''} | {fmt(100 * s['stalled'])} % "
                f"| {fmt(s['p50'])} | {fmt(s['p90'])} | {fmt(s['p99'])} | {fmt(s['max'], 1)} | "
                f"{fmt(st['solve']['p50'])} / {fmt(st['solve']['p99'])} | "
                f"{fmt(st['fanout']['p99'])} | {fmt(st['delivery']['p99'])} | {s['missed']} | "
                f"{s['delivered']} of {s['expected']} |")
        lines.append("")
    s = chosen
    lines.append(
        "| load avg (start → end) | machine stalled | published | delivered of expected | "
        "missed (subscriber queues) | superseded before synthesis | sequence gaps | rejected | "
        "server CPU (cores) | bench CPU (cores) | CPU µs per pose written, server / bench | "
        "server RSS max (MiB) |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines.append(
        f"| {s['load_span']} | {fmt(100 * s['stalled'])} % | {s['published']} | "
        f"{s['delivered']} of {s['expected']} | {s['missed']} | {s['dropped']} | {s['gaps']} | "
        f"{s['rejected']} | {fmt(s['cpu'])} | {fmt(s['bench_cpu'])} | "
        f"{fmt(s['server_us'], 1)} / {fmt(s['bench_us'], 1)} | {fmt(s['rss'], 1)} |\n")
    # The server's own histograms over the whole run (last scrape), for comparison: its ingest
    # is the Publish reactor's work only, its end_to_end stops at the write's start (sent_ns).
    last = next((r["metrics"] for r in reversed(res.get("samples", [])) if r.get("metrics")),
                None)
    lines.append("| stage (ms) | p50 | p90 | p99 | max | server histogram p50 / p99 |")
    lines.append("|---|---|---|---|---|---|")
    for stage in STAGES:
        st = s["stages"][stage]
        srv = "–"
        if last and stage != "delivery":
            b = e2e_buckets(last, f"posecast_{stage}_seconds_bucket")
            srv = (f"{fmt(histogram_quantile(b, 0.5) * 1e3)} / "
                   f"{fmt(histogram_quantile(b, 0.99) * 1e3)}")
        lines.append(f"| {stage} | {fmt(st['p50'])} | {fmt(st['p90'])} | {fmt(st['p99'])} | "
                     f"{fmt(st['max'], 1)} | {srv} |")
    lines.append("")
    # Losses count over every run, not only the median one.
    s["runs"] = len(summaries)
    for key in ("missed", "dropped", "delivered", "expected"):
        s["all_" + key] = sum(r[key] for r in summaries)
    return s


def target_rows(label, s, p50_target, p99_target, missed_label):
    """The target table's rows for one load scenario's summary (see load_section)."""
    runs = f" (median of {s['runs']} runs)" if s["runs"] > 1 else ""
    rows = []
    for q, target in (("p50", p50_target), ("p99", p99_target)):
        if target is not None:
            rows.append(f"| {label}: {q} ≤ {target:g} ms | {fmt(s[q])} ms{runs} | "
                        f"{ok(s[q] <= target)} |")
    every = " (all runs)" if s["runs"] > 1 else ""
    rows.append(f"| {label}: {missed_label} | {s['all_missed']} missed, {s['all_dropped']} "
                f"superseded before synthesis, {s['all_delivered']} of {s['all_expected']} "
                f"delivered{every} | "
                f"{ok(s['all_missed'] == 0 and s['all_delivered'] == s['all_expected'])} |")
    return rows


def plot_stages(summaries, path):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(1, len(summaries))
    for k, (q, ax) in enumerate(zip(["p50", "p99"], axes)):
        for i, s in enumerate(summaries):
            xs = [j + i * width for j in range(len(STAGES))]
            ax.bar(xs, [s["stages"][st][q] for st in STAGES], width, label=s["name"])
        ax.set_xticks([j + 0.4 - width / 2 for j in range(len(STAGES))])
        ax.set_xticklabels(STAGES, rotation=30, ha="right")
        ax.set_ylabel("ms")
        ax.set_title(f"{q} by stage")
        if q == "p99":
            ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Soak


def soak_section(res, plots_dir, rel_plots, lines, soak_seconds):
    meta, bench, samples = res["meta"], res.get("bench"), res.get("samples", [])
    watch = res.get("watch")
    lines.append(f"### {meta.get('description', 'soak')}\n")
    lines.append("```sh\n" + "\n".join(meta["cmds"]) + "\n```\n")
    rows = [r for r in samples if "vmrss_kb" in r]
    if len(rows) < 10:
        lines.append("Too few RSS samples were taken.\n")
        return None
    t_start = rows[0]["t"]
    ts = [(r["t"] - t_start) for r in rows]
    rss = [r["vmrss_kb"] / 1024.0 for r in rows]
    after_first_min = [m for t, m in zip(ts, rss) if t >= 60.0] or rss
    first = after_first_min[0]
    last = rss[-1]
    growth = last - first
    # Least-squares slope over the samples after the first minute.
    pts = [(t, m) for t, m in zip(ts, rss) if t >= 60.0]
    slope = float("nan")
    if len(pts) > 2:
        mt = statistics.fmean(t for t, _ in pts)
        mm = statistics.fmean(m for _, m in pts)
        den = sum((t - mt) ** 2 for t, _ in pts)
        if den > 0:
            slope = sum((t - mt) * (m - mm) for t, m in pts) / den * 60.0  # MiB per minute
    flat = growth <= SOAK_FLAT_GROWTH_MIB
    cpu, _ = cpu_and_rss(samples)

    # Latency over time: the watching subscriber's every pose, in 10 s bins.
    lat_t, lat_p50, lat_p99, lat_max = [], [], [], []
    if watch and watch.get("frames"):
        frames = watch["frames"]
        t0 = frames[0]["client_received_ns"]
        bins = {}
        for f in frames:
            bins.setdefault(int((f["client_received_ns"] - t0) / 1e10), []).append(f["latency_ms"])
        for b in sorted(bins):
            lat_t.append((b + 0.5) * 10 + (t0 / 1e9 - t_start))
            lat_p50.append(percentile(bins[b], 0.5))
            lat_p99.append(percentile(bins[b], 0.99))
            lat_max.append(max(bins[b]))
    srv_t, srv_p99 = server_quantile_series(samples, 0.99)
    srv_t = [t - t_start for t in srv_t]

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    if lat_t:
        ax1.plot(lat_t, lat_p50, label="bench-0 subscriber p50 (10 s bins)")
        ax1.plot(lat_t, lat_p99, label="bench-0 subscriber p99")
    if srv_t:
        ax1.plot(srv_t, srv_p99, label="server posecast_end_to_end_seconds p99 (capture → sent, 16 subscribers)", alpha=0.7)
    ax1.axhline(TARGET_16X16_P99_MS, color="red", linestyle=":", label="20 ms budget")
    ax1.set_yscale("log")
    ax1.set_ylabel("latency (ms)")
    ax1.legend(fontsize=8)
    ax2.plot(ts, rss, label="server VmRSS")
    ax2.set_ylabel("RSS (MiB)")
    ax2.set_xlabel("seconds since the server started")
    ax2.set_ylim(0, max(rss) * 1.2)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(plots_dir, "soak.png"), dpi=90)
    plt.close(fig)

    lines.append(f"![soak: latency and RSS over time]({rel_plots}/soak.png)\n")
    lines.append("| duration (s) | load avg (start → end) | RSS after 1 min (MiB) | RSS at end (MiB) | "
                 "growth (MiB) | slope after 1 min (MiB/min) | RSS max (MiB) | server CPU (cores) |")
    lines.append("|---|---|---|---|---|---|---|---|")
    lines.append(f"| {soak_seconds} | {meta.get('load_start')} → {meta.get('load_end')} | "
                 f"{fmt(first, 1)} | {fmt(last, 1)} | {fmt(growth, 2)} | {fmt(slope, 3)} | "
                 f"{fmt(max(rss), 1)} | {fmt(cpu)} |\n")
    if bench:
        subs = bench["subscribers"]
        lines.append(
            f"posecast-bench over the whole soak: end-to-end p50 {fmt(bench['latency_ms']['p50'])} "
            f"ms, p90 {fmt(bench['latency_ms']['p90'])}, p99 {fmt(bench['latency_ms']['p99'])}, "
            f"max {fmt(bench['latency_ms']['max'], 1)} ms; delivered "
            f"{bench['frames_delivered']} of {sum(s['expected'] for s in subs)}, missed "
            f"{sum(s['missed'] for s in subs)}, superseded before synthesis "
            f"{sum(p.get('dropped_before_synthesis', 0) for p in bench['publishers'])}, "
            f"rejected {bench['frames_rejected']}.\n")
    if lat_p99:
        lines.append(f"10-s bins of the watching subscriber: p99 ranges "
                     f"{fmt(min(lat_p99))}–{fmt(max(lat_p99))} ms (median bin "
                     f"{fmt(statistics.median(lat_p99))} ms).\n")
    return {"growth": growth, "flat": flat, "slope": slope, "first": first, "last": last,
            "p99": bench["latency_ms"]["p99"] if bench else float("nan")}


# ---------------------------------------------------------------------------------------------
# Faults


def sub_frames(res, name):
    j = res.get(name)
    return j.get("frames", []) if j else []


def quality_analysis(frames, fault_start_ns, fault_end_ns):
    """What the server saw in the poses: sites missing and the solver's position error."""
    if not frames or "sites_missing" not in frames[0]:
        return None
    before = [f for f in frames if f["capture_ns"] < fault_start_ns]
    during = [f for f in frames if fault_start_ns <= f["capture_ns"] < fault_end_ns]
    after = [f for f in frames if f["capture_ns"] >= fault_end_ns]
    med = lambda xs: statistics.median(xs) if xs else float("nan")  # noqa: E731
    base_err = med([f["position_error_m"] for f in before])
    all_sites = next((f for f in after if f["sites_missing"] == 0), None)
    good_err = base_err * QUALITY_ERROR_FACTOR if base_err == base_err else float("nan")
    err_ok = next((f for f in after if f["sites_missing"] == 0 and
                   f["position_error_m"] <= good_err), None)
    gone = [f for f in frames if f["sites_missing"] > 0]
    observed_s = ((gone[-1]["capture_ns"] - gone[0]["capture_ns"]) / 1e9 if gone else 0.0)
    return {
        "observed_s": observed_s,
        "missing_during": max((f["sites_missing"] for f in during), default=0),
        "poses_missing_sites": sum(1 for f in during if f["sites_missing"] > 0),
        "during_n": len(during),
        "err_before_mm": base_err * 1e3,
        "err_during_mm": med([f["position_error_m"] for f in during]) * 1e3,
        "err_after_mm": med([f["position_error_m"] for f in after]) * 1e3,
        "sites_back_ms": (all_sites["capture_ns"] - fault_end_ns) / 1e6 if all_sites else float("nan"),
        "error_back_ms": (err_ok["capture_ns"] - fault_end_ns) / 1e6 if err_ok else float("nan"),
    }


def fault_analysis(frames, fault_start_ns, fault_end_ns, rate_hz=PUBLISH_RATE_HZ):
    """Per subscriber: baseline, outage, poses lost, recovery."""
    if not frames:
        return None
    before = [f for f in frames if f["client_received_ns"] < fault_start_ns]
    during = [f for f in frames if fault_start_ns <= f["client_received_ns"] < fault_end_ns]
    after = [f for f in frames if f["client_received_ns"] >= fault_end_ns]
    base_p50 = percentile([f["latency_ms"] for f in before], 0.5)
    base_p99 = percentile([f["latency_ms"] for f in before], 0.99)
    fresh_ms = max(FRESH_FLOOR_MS, FRESH_P99_FACTOR * base_p99) if before else FRESH_FLOOR_MS
    first_fresh = next((f for f in after if f["latency_ms"] <= fresh_ms), None)
    recovery_ms = ((first_fresh["client_received_ns"] - fault_end_ns) / 1e6
                   if first_fresh else float("nan"))
    # Longest silence at the subscriber from 1 s before the fault to its first fresh pose.
    lo = fault_start_ns - 1_000_000_000
    hi = first_fresh["client_received_ns"] if first_fresh else frames[-1]["client_received_ns"]
    times = [f["client_received_ns"] for f in frames if lo <= f["client_received_ns"] <= hi]
    gap_ms = max((b - a) / 1e6 for a, b in zip(times, times[1:])) if len(times) > 1 else 0.0
    # Poses lost: captured-time coverage. Expected poses over [fault start, first fresh pose]
    # at the publish rate, minus the poses captured in that span that did arrive.
    lost = float("nan")
    if first_fresh:
        span_s = (first_fresh["capture_ns"] - fault_start_ns) / 1e9
        arrived = sum(1 for f in frames
                      if fault_start_ns <= f["capture_ns"] < first_fresh["capture_ns"])
        lost = max(0, round(span_s * rate_hz) - arrived)
    post = [f["latency_ms"] for f in after
            if first_fresh and f["client_received_ns"] >= first_fresh["client_received_ns"]]
    return {
        "poses": len(frames),
        "base_p50": base_p50,
        "base_p99": base_p99,
        "during_p99": percentile([f["latency_ms"] for f in during], 0.99),
        "during_n": len(during),
        "missed": sum(f["missed"] for f in frames),
        "gap_ms": gap_ms,
        "lost": lost,
        "recovery_ms": recovery_ms,
        "post_p99": percentile(post, 0.99),
        "fresh_ms": fresh_ms,
    }


TAIL_MS = 5.0


def tail_attribution(frame_lists, fault_start_ns, fault_end_ns):
    """Slow poses (> TAIL_MS) slow at every subscriber vs only at some, outside the fault."""
    by_seq = []
    for frames in frame_lists:
        by_seq.append({f["sequence"]: f["latency_ms"] for f in frames
                       if not (fault_start_ns - 1e9 <= f["client_received_ns"] <= fault_end_ns + 1e9)})
    common = set.intersection(*(set(d) for d in by_seq)) if by_seq else set()
    if not common:
        return None
    slow_any = [q for q in common if any(d[q] > TAIL_MS for d in by_seq)]
    slow_all = [q for q in slow_any if all(d[q] > TAIL_MS for d in by_seq)]
    return {"common": len(common), "slow_any": len(slow_any), "slow_all": len(slow_all)}


def plot_fault(res, names, events, path, title):
    fig, ax = plt.subplots(figsize=(10, 3.6))
    t0 = None
    for n in names:
        fr = sub_frames(res, n)
        if fr:
            t0 = fr[0]["client_received_ns"] if t0 is None else min(t0, fr[0]["client_received_ns"])
    if t0 is None:
        plt.close(fig)
        return False
    for n in names:
        fr = sub_frames(res, n)
        ax.plot([(f["client_received_ns"] - t0) / 1e9 for f in fr], [f["latency_ms"] for f in fr],
                ".", markersize=2, label=n)
    if "fault_start" in events and "fault_end" in events:
        ax.axvspan((events["fault_start"] - t0) / 1e9, (events["fault_end"] - t0) / 1e9,
                   color="orange", alpha=0.25, label="fault")
    ax.set_yscale("log")
    ax.set_xlabel("seconds")
    ax.set_ylabel("pose latency (ms)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, markerscale=4)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def fault_section(name, res, plots_dir, rel_plots, lines, summary):
    meta = res["meta"]
    lines.append(f"### {meta.get('description', name)}\n")
    if "skipped" in meta:
        lines.append(f"Not run: {meta['skipped']}.\n")
        summary.append((name, "not run", meta["skipped"], "–"))
        return
    lines.append("```sh\n" + "\n".join(meta["cmds"]) + "\n```\n")
    lines.append(f"Load average {meta.get('load_start')} → {meta.get('load_end')}.\n")
    ev = meta["events"]
    if name == "malformed_flood":
        base, flood = res.get("baseline"), res.get("bench")
        samples = res.get("samples", [])
        if not base or not flood:
            lines.append("A bench run wrote no report.\n")
            return
        cpu_base, _ = cpu_and_rss(samples, None, ev.get("fault_start", 0) / 1e9)
        cpu_flood, _ = cpu_and_rss(samples, ev.get("fault_start", 0) / 1e9,
                                   ev.get("fault_end", 0) / 1e9)
        m = flood.get("malformed", {})
        lines.append("| run | end-to-end p50 (ms) | p99 | max | delivered of expected | missed | "
                     "good frames rejected | server CPU (cores) |")
        lines.append("|---|---|---|---|---|---|---|---|")
        for label, b, cpu in (("baseline", base, cpu_base),
                              (f"+ {fmt(m.get('rate_hz', 0), 0)} malformed/s", flood, cpu_flood)):
            subs = b["subscribers"]
            lines.append(
                f"| {label} | {fmt(b['latency_ms']['p50'])} | {fmt(b['latency_ms']['p99'])} | "
                f"{fmt(b['latency_ms']['max'], 1)} | {b['frames_delivered']} of "
                f"{sum(s['expected'] for s in subs)} | {sum(s['missed'] for s in subs)} | "
                f"{b['frames_rejected']} | {fmt(cpu)} |")
        lines.append("")
        lines.append(f"Malformed stream: {m.get('sent')} sent, {m.get('rejected')} rejected, "
                     f"{m.get('accepted')} accepted; last reject: `{m.get('last_reject')}`.\n")
        missed = sum(s["missed"] for s in flood["subscribers"])
        summary.append((name, f"{flood['frames_rejected']} good frames rejected, {missed} poses "
                        f"missed; {m.get('rejected')} of {m.get('sent')} malformed rejected",
                        "no outage", f"p99 {fmt(base['latency_ms']['p99'])} → "
                        f"{fmt(flood['latency_ms']['p99'])} ms"))
        return

    subs = sorted(k for k in res if k.startswith("sub") and isinstance(res[k], dict))
    if "fault_start" not in ev or "fault_end" not in ev:
        lines.append("The fault was not injected (no events recorded).\n")
        return
    fs, fe = ev["fault_start"], ev["fault_end"]
    rate_hz = float(meta.get("rate", PUBLISH_RATE_HZ))
    lines.append(f"Fault for {fmt((fe - fs) / 1e9, 2)} s: start → end of the injected fault. "
                 f"Recovery: from the fault's end to the first pose whose latency is within "
                 f"max({FRESH_FLOOR_MS:g} ms, {FRESH_P99_FACTOR:g} × the subscriber's pre-fault "
                 f"p99). Poses lost: expected at {rate_hz:g} Hz between the fault's start "
                 f"and that pose, minus those that arrived.\n")
    lines.append("| subscriber | poses | pre-fault p50 / p99 (ms) | p99 during the fault | "
                 "longest silence (ms) | poses lost | missed (server queue) | recovery (ms) | "
                 "p99 after recovery | reconnects |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    stalled = meta.get("stalled", "")
    rows = []
    for s in subs:
        a = fault_analysis(res[s].get("frames", []), fs, fe, rate_hz)
        if a is None:
            lines.append(f"| {s} | 0 | – | – | – | – | – | – | – | – |")
            continue
        label = s + (" (stalled)" if s == stalled else "")
        rows.append((s, a))
        lines.append(
            f"| {label} | {a['poses']} | {fmt(a['base_p50'])} / {fmt(a['base_p99'])} | "
            f"{fmt(a['during_p99'])} ({a['during_n']} poses) | {fmt(a['gap_ms'], 0)} | "
            f"{fmt(a['lost'], 0)} | {a['missed']} | {fmt(a['recovery_ms'], 0)} | "
            f"{fmt(a['post_p99'])} | {res[s].get('reconnects', '–')} |")
    lines.append("")
    quality = [(s, quality_analysis(res[s].get("frames", []), fs, fe)) for s in subs]
    quality = [(s, q) for s, q in quality if q]
    if name in ("silent_sensor", "outlier_storm") and quality:
        lines.append("What the poses carried (`PoseFrame.status`, by capture time): sites missing "
                     "and the solver's position error (distance between the pose's sensor sites "
                     "and the measured ones, median). Quality back: from the fault's end to the "
                     "first pose with every site and an error within "
                     f"{QUALITY_ERROR_FACTOR:g} × the pre-fault median.\n")
        lines.append("| subscriber | poses missing a site during the fault | first → last pose "
                     "missing a site (s) | most sites missing | "
                     "position error before / during / after (mm) | all sites back (ms) | "
                     "quality back (ms) |")
        lines.append("|---|---|---|---|---|---|---|")
        for s, q in quality:
            lines.append(f"| {s} | {q['poses_missing_sites']} of {q['during_n']} | "
                         f"{fmt(q['observed_s'])} | "
                         f"{q['missing_during']} | {fmt(q['err_before_mm'], 1)} / "
                         f"{fmt(q['err_during_mm'], 1)} / {fmt(q['err_after_mm'], 1)} | "
                         f"{fmt(q['sites_back_ms'], 0)} | {fmt(q['error_back_ms'], 0)} |")
        lines.append("")
    others = [s for s in subs if s != stalled]
    if stalled and len(others) >= 2:
        t = tail_attribution([res[s].get("frames", []) for s in others], fs, fe)
        if t:
            lines.append(
                f"Where the tail comes from (poses outside the fault window, subscribers "
                f"{', '.join(others)}): {t['slow_any']} of {t['common']} poses took more than "
                f"{TAIL_MS:g} ms at some subscriber; {t['slow_all']} of those were slow at every "
                f"subscriber (delayed before fan-out or the whole machine stalled), "
                f"{t['slow_any'] - t['slow_all']} at only some (delayed in delivery to that "
                f"subscriber).\n")
    for extra in ("agent", "agent1", "agent2", "storm", "clean1", "clean2"):
        if isinstance(res.get(extra), dict):
            lines.append(f"`{extra}` counters: `{json.dumps(res[extra], sort_keys=True)}`\n")
    png = f"fault_{name}.png"
    if plot_fault(res, subs, ev, os.path.join(plots_dir, png), meta.get("description", name)):
        lines.append(f"![{name}]({rel_plots}/{png})\n")
    if rows:
        if stalled:
            st = [a for s, a in rows if s == stalled]
            others = [a for s, a in rows if s != stalled]
            lost = f"stalled: {st[0]['missed']} missed" if st else "?"
            lost += "; others: " + ", ".join(f"{a['missed']} missed" for a in others)
            rec = f"stalled: {fmt(st[0]['recovery_ms'], 0)} ms" if st else "?"
            impact = "others' p99 during " + ", ".join(fmt(a["during_p99"]) for a in others) + " ms"
            summary.append((name, lost, rec, impact))
        elif name in ("silent_sensor", "outlier_storm") and quality:
            q = quality[0][1]
            a = rows[0][1]
            summary.append((name, f"{fmt(a['lost'], 0)} poses lost; {q['poses_missing_sites']} of "
                            f"{q['during_n']} poses without a site; position error "
                            f"{fmt(q['err_before_mm'], 1)} → {fmt(q['err_during_mm'], 1)} mm",
                            f"quality back {fmt(q['error_back_ms'], 0)} ms after the fault",
                            f"p99 {fmt(a['base_p99'])} → {fmt(a['during_p99'])} ms during"))
        else:
            summary.append((name, ", ".join(fmt(a["lost"], 0) for _, a in rows) + " poses lost",
                            ", ".join(fmt(a["recovery_ms"], 0) for _, a in rows) + " ms",
                            "longest silence " + ", ".join(fmt(a["gap_ms"], 0) for _, a in rows)
                            + " ms"))


# ---------------------------------------------------------------------------------------------


def machine():
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} cores ({model}), {platform.system()} {platform.release()}"


note_text = ("bench stages: ingest = server receive − capture (client send, loopback, the "
             "server's read), queue_wait, solve, fanout = write start − solved, delivery = "
             "client receive − write start. Server histograms: `posecast_*_seconds` "
             "(docs/metrics.md) over the whole run; their ingest is the reactor's own work and "
             "their end_to_end stops at the write's start.\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--results", required=True)
    parser.add_argument("--doc", required=True)
    parser.add_argument("--plots", required=True)
    parser.add_argument("--soak-seconds", type=int, default=600)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    os.makedirs(args.plots, exist_ok=True)
    rel_plots = os.path.relpath(args.plots, os.path.dirname(os.path.abspath(args.doc)))

    results = {}
    for name in sorted(os.listdir(args.results)):
        d = os.path.join(args.results, name)
        if not os.path.isfile(os.path.join(d, "meta")):
            continue
        res = {"meta": read_meta(os.path.join(d, "meta")),
               "samples": load_samples(os.path.join(d, "samples.jsonl"))}
        for f in os.listdir(d):
            if f.endswith(".json"):
                j = load_json(os.path.join(d, f))
                if j is not None:
                    res[f[:-5]] = j
        results[name] = res

    L = []
    L.append("# Performance: load, soak and faults\n")
    L.append("Generated by `scripts/perf.sh` (raw results in `out/perf/`; `tools/perf/report.py` "
             "writes this page and its plots). Every scenario starts its own `posecast-server` "
             "(embedded default database, `--workers` = cores) on loopback; `posecast-bench`, "
             "`posecast-sub` and `posecast-agent` run on the same machine and share its cores. "
             "Latency is end to end: capture (publisher clock) → the subscriber's receive "
             "(same machine, same clock).\n")
    if args.quick:
        L.append("**Quick smoke run (`--quick`): durations are too short for figures to "
                 "mean much.**\n")
    L.append(f"Machine: {machine()}, shared with other sessions (the load averages are the "
             "1/5/15-minute figures from /proc/loadavg at the start and end of each "
             "scenario).\n")
    load_names = [n for n in ("one_by_eight", "one_by_eight_one_cpu", "sixteen_by_sixteen",
                              "sixteen_by_sixteen_aligned", "fast_120hz") if n in results]
    load_runs = {n: group_runs(results, n) for n in load_names}
    repeat = max((len(r) for r in load_runs.values()), default=1)
    L.append("```sh\nnice -n 5 scripts/perf.sh" + (" --quick" if args.quick else "") +
             ("" if args.soak_seconds == 600 else f" --soak-seconds {args.soak_seconds}") +
             ("" if repeat == 1 else f" --repeat {repeat}") + "\n```\n")
    head_len = len(L)

    summaries = []
    verdict = []
    if load_names:
        L.append("## Load\n")
        L.append(note_text)
        for n in load_names:
            s = load_section(n, load_runs[n], L)
            if s:
                summaries.append(s)
        if summaries:
            plot_stages(summaries, os.path.join(args.plots, "stages.png"))
            L.append(f"![per-stage latency]({rel_plots}/stages.png)\n")
    soak = None
    if "soak" in results:
        L.append("## Soak\n")
        soak = soak_section(results["soak"], args.plots, rel_plots, L, args.soak_seconds)

    fault_names = [n for n in ("agent_restart", "server_restart", "stalled_subscriber",
                               "silent_sensor", "outlier_storm", "malformed_flood")
                   if n in results]
    fault_summary = []
    fault_lines = []
    for n in fault_names:
        fault_section(n, results[n], args.plots, rel_plots, fault_lines, fault_summary)

    # Targets first, details after.
    by = {s["name"]: s for s in summaries}
    T = ["## Against the targets (DESIGN.md §5)\n",
         "| target | measured | met |", "|---|---|---|"]
    for name, label, p50_target, p99_target, missed_label in (
            ("one_by_eight", "1 × 8 at 40 Hz", TARGET_1X8_P50_MS, TARGET_1X8_P99_MS,
             "nothing missed"),
            ("one_by_eight_one_cpu", "1 × 8 at 40 Hz, server and bench on one CPU",
             TARGET_1X8_P50_MS, TARGET_1X8_P99_MS, "nothing missed"),
            ("sixteen_by_sixteen", "16 × 16 at 40 Hz", None, TARGET_16X16_P99_MS,
             "nothing missed by subscribers that keep up")):
        if name in by:
            T.extend(target_rows(label, by[name], p50_target, p99_target, missed_label))
    if soak:
        T.append(f"| memory flat over {args.soak_seconds} s (growth after the first minute ≤ "
                 f"{SOAK_FLAT_GROWTH_MIB:g} MiB) | {fmt(soak['first'], 1)} → "
                 f"{fmt(soak['last'], 1)} MiB ({fmt(soak['growth'], 2)} MiB, slope "
                 f"{fmt(soak['slope'], 3)} MiB/min) | {ok(soak['flat'])} |")
    T.append("")
    if summaries:
        T.append("| scenario | load avg (1 min) | machine stalled | p50 (ms) | p90 | p99 | max | "
                 "superseded | server CPU (cores) | bench CPU (cores) | "
                 "CPU µs/pose server / bench |")
        T.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for s in summaries:
            name = s["name"] + (f" (median of {s['runs']} runs)" if s["runs"] > 1 else "")
            T.append(f"| {name} | {s['load']} | {fmt(100 * s['stalled'])} % | "
                     f"{fmt(s['p50'])} | {fmt(s['p90'])} | "
                     f"{fmt(s['p99'])} | {fmt(s['max'], 1)} | {s['dropped']} | {fmt(s['cpu'])} | "
                     f"{fmt(s['bench_cpu'])} | {fmt(s['server_us'], 1)} / "
                     f"{fmt(s['bench_us'], 1)} |")
        T.append("")
    if fault_summary:
        T.append("| fault | what was lost | recovery | impact |")
        T.append("|---|---|---|---|")
        for row in fault_summary:
            T.append("| " + " | ".join(row) + " |")
        T.append("")
    L[head_len:head_len] = T
    if fault_lines:
        L.append("## Faults\n")
        L.extend(fault_lines)
    notes = os.path.join(os.path.dirname(os.path.abspath(__file__)), "notes.md")
    if os.path.isfile(notes) and not args.quick:
        with open(notes) as f:
            L.append(f.read())
    # The cluster's section, written by tools/perf/cluster_perf.py (its own run, kept as it is).
    cluster = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cluster.md")
    if os.path.isfile(cluster) and not args.quick:
        with open(cluster) as f:
            L.append(f.read())
    with open(args.doc, "w") as f:
        f.write("\n".join(L).rstrip() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
