#!/usr/bin/python3
"""The cluster's measurements (docs/performance.md, "Cluster"; docs/scale-out.md, "Sizing").

Starts nats-server (JetStream, a temporary store, loopback), posecast servers and edges
(build/server/posecast-server with the cluster flags) and the load
(build/tests/cluster/cluster_load_for_tests), on this machine, one configuration after the other
in one run, and writes a Markdown section with the figures and their ratios:

  fanout    1 actor x N subscribers (default 1000) at 40 Hz: a single server serving them all,
            against 1 server + 4 edges (the subscribers spread over the edges); p50/p99 end to
            end, delivered of expected, the server's CPU per subscriber (CPU with the
            subscribers minus CPU with none, over N), and the NATS hop (owner publish → edge
            receive, from the edges' posecast_cluster_receive_seconds).
  actors    32 actors x 2 subscribers at 40 Hz: one server against two (actors alternate
            between them; subscribers on one edge in the cluster, on the server alone).
  forward   1 actor x 8 subscribers on an edge: the agent on the actor's owner, against the
            agent on the other server (frames forwarded over NATS): the forward's added
            latency and the forwarding server's CPU per frame.

  tools/perf/cluster_perf.py [--build build] [--seconds 20] [--subscribers 1000] [--out DIR]
                             [--doc docs/performance.md]

The section replaces the text between "<!-- cluster:begin -->" and "<!-- cluster:end -->" in
--doc (appended when the markers are missing). Every process started is stopped by its pid.
"""
import argparse
import json
import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
TICKS = os.sysconf("SC_CLK_TCK")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid):
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def http_get(port, path):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as r:
            return r.read().decode()
    except OSError:
        return ""


def histogram(text, name):
    """Cumulative buckets of `name` (summed over label sets) as [(le, count)]."""
    buckets = {}
    for line in text.splitlines():
        if not line.startswith(name + "_bucket{"):
            continue
        labels, value = line.rsplit(" ", 1)
        # the label named le, not the tail of another's name (role="edge" ends in 'le="')
        le = re.search(r'[{,]le="([^"]*)"', labels).group(1)
        bound = float("inf") if le == "+Inf" else float(le)
        buckets[bound] = buckets.get(bound, 0) + float(value)
    return sorted(buckets.items())


def quantile(buckets, q):
    """Linear interpolation inside the bucket (Prometheus' histogram_quantile)."""
    if not buckets or buckets[-1][1] == 0:
        return float("nan")
    total = buckets[-1][1]
    rank = q * total
    prev_bound, prev_count = 0.0, 0.0
    for bound, count in buckets:
        if count >= rank:
            if bound == float("inf"):
                return prev_bound
            width = count - prev_count
            return prev_bound + (bound - prev_bound) * ((rank - prev_count) / width if width else 1)
        prev_bound, prev_count = bound, count
    return prev_bound


def minus(after, before):
    b = dict(before)
    return [(le, c - b.get(le, 0)) for le, c in after]


class Processes:
    def __init__(self, tmp):
        self.tmp = pathlib.Path(tmp)
        self.tmp.mkdir(parents=True, exist_ok=True)
        self.procs = []

    def spawn(self, name, args):
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs.append(p)
        return p

    def stop(self, p):
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def stop_all(self):
        for p in reversed(self.procs):
            self.stop(p)
        self.procs = []


class Cluster:
    """nats-server (optional), servers and edges, on free loopback ports."""

    def __init__(self, build, tmp, nats=True):
        self.build = pathlib.Path(build)
        self.tmp = pathlib.Path(tmp)
        self.procs = Processes(tmp)
        self.nats_url = None
        self.nats_pid = None
        self.monitor = None
        self.count = 0
        if nats:
            port, monitor = free_port(), free_port()
            self.monitor = monitor
            self.nats_pid = self.procs.spawn("nats", ["nats-server", "-a", "127.0.0.1", "-p", str(port), "-m",
                                                      str(monitor), "-js", "-sd", str(self.tmp / "js")]).pid
            for _ in range(500):
                if "ok" in http_get(monitor, "/healthz"):
                    break
                time.sleep(0.02)
            self.nats_url = f"nats://127.0.0.1:{port}"

    def node(self, role, name="perf"):
        self.count += 1
        d = self.tmp / f"node{self.count}"
        d.mkdir()
        args = [str(self.build / "server/posecast-server"), "--listen", "127.0.0.1:0",
                "--metrics-listen", "127.0.0.1:0", "--port-file", str(d / "ports"),
                "--workers", "2", "--log-level", "warn"]
        if self.nats_url:
            args += ["--nats", self.nats_url, "--cluster", name, "--role", role]
        p = self.procs.spawn(f"node{self.count}", args)
        for _ in range(3000):
            if (d / "ports").exists():
                text = (d / "ports").read_text()
                ports = dict(line.split("=") for line in text.split())
                grpc, metrics = int(ports["grpc_port"]), int(ports["metrics_port"])
                for _ in range(3000):
                    if "ready" in http_get(metrics, "/readyz"):
                        return {"pid": p.pid, "proc": p, "address": f"127.0.0.1:{grpc}",
                                "metrics": metrics}
                    time.sleep(0.02)
            if p.poll() is not None:
                break
            time.sleep(0.02)
        raise RuntimeError(f"node {self.count} did not start: {(self.tmp / f'node{self.count}.log').read_text()}")

    def load(self, name, config):
        cfg = self.tmp / f"{name}.config.json"
        report = self.tmp / f"{name}.report.json"
        cfg.write_text(json.dumps(config))
        p = subprocess.run([str(self.build / "tests/cluster/cluster_load_for_tests"), str(cfg), str(report)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"load {name} failed: {p.stdout}")
        return json.loads(report.read_text())

    def varz(self):
        """nats-server's message and byte counters and its CPU seconds."""
        v = json.loads(http_get(self.monitor, "/varz") or "{}")
        return {k: v.get(k, 0) for k in ("in_msgs", "out_msgs", "in_bytes", "out_bytes")} | \
            {"cpu_s": cpu_seconds(self.nats_pid)}

    def close(self):
        self.procs.stop_all()


def run_load(cluster, name, servers, config):
    """The load, with the CPU seconds each of `servers` spent during it."""
    before = {s["pid"]: cpu_seconds(s["pid"]) for s in servers}
    report = cluster.load(name, config)
    report["cpu_s"] = [cpu_seconds(s["pid"]) - before[s["pid"]] for s in servers]
    return report


def fanout(build, seconds, n, tmp):
    out = {}
    base = {"actors": 1, "rate": 40, "seconds": seconds, "warmup": 2}
    # A single server: the subscribers on it.
    c = Cluster(build, tmp + "/single", nats=False)
    try:
        s = c.node("server")
        out["single_idle"] = run_load(c, "single_idle", [s], {**base, "publish_servers": [s["address"]],
                                                            "subscribe_servers": [s["address"]],
                                                            "subscribers": 0, "actor_prefix": "idle"})
        out["single"] = run_load(c, "single", [s], {**base, "publish_servers": [s["address"]],
                                                  "subscribe_servers": [s["address"]],
                                                  "subscribers": n, "actor_prefix": "fan"})
    finally:
        c.close()
    # 1 server + 4 edges.
    c = Cluster(build, tmp + "/cluster")
    try:
        s = c.node("server", "fanout")
        edges = [c.node("edge", "fanout") for _ in range(4)]
        out["cluster_idle"] = run_load(c, "cluster_idle", [s], {**base, "publish_servers": [s["address"]],
                                                              "subscribe_servers": [edges[0]["address"]],
                                                              "subscribers": 0, "actor_prefix": "idle"})
        hist_before = [histogram(http_get(e["metrics"], "/metrics"), "posecast_cluster_receive_seconds")
                       for e in edges]
        varz_before = c.varz()
        out["cluster"] = run_load(c, "cluster", [s] + edges,
                                  {**base, "publish_servers": [s["address"]],
                                   "subscribe_servers": [e["address"] for e in edges],
                                   "subscribers": n, "actor_prefix": "fan"})
        varz_after = c.varz()
        out["nats"] = {k: varz_after[k] - varz_before[k] for k in varz_after}
        hop = []
        for e, hb in zip(edges, hist_before):
            hop.append(minus(histogram(http_get(e["metrics"], "/metrics"), "posecast_cluster_receive_seconds"), hb))
        merged = {}
        for h in hop:
            for le, cnt in h:
                merged[le] = merged.get(le, 0) + cnt
        merged = sorted(merged.items())
        out["hop_ms"] = {"p50": 1e3 * quantile(merged, 0.5), "p99": 1e3 * quantile(merged, 0.99),
                         "count": merged[-1][1] if merged else 0}
    finally:
        c.close()
    return out


def actors(build, seconds, tmp):
    out = {}
    base = {"actors": 32, "rate": 40, "seconds": seconds, "warmup": 2, "subscribers": 2,
            "actor_prefix": "many"}
    c = Cluster(build, tmp + "/one", nats=False)
    try:
        s = c.node("server")
        out["one"] = run_load(c, "one", [s], {**base, "publish_servers": [s["address"]],
                                            "subscribe_servers": [s["address"]]})
    finally:
        c.close()
    c = Cluster(build, tmp + "/two")
    try:
        a, b = c.node("server", "actors"), c.node("server", "actors")
        e = c.node("edge", "actors")
        out["two"] = run_load(c, "two", [a, b, e], {**base, "publish_servers": [a["address"], b["address"]],
                                                  "subscribe_servers": [e["address"]]})
    finally:
        c.close()
    return out


def forward(build, seconds, tmp):
    out = {}
    base = {"actors": 1, "rate": 40, "seconds": seconds, "warmup": 2, "subscribers": 8,
            "actor_prefix": "fwd"}
    c = Cluster(build, tmp + "/forward")
    try:
        a, b = c.node("server", "forward"), c.node("server", "forward")
        e = c.node("edge", "forward")
        # A claims the actor; then the same load through A (direct) and through B (forwarded).
        c.load("claim", {**base, "seconds": 1, "warmup": 0, "subscribers": 0,
                         "publish_servers": [a["address"]], "subscribe_servers": [e["address"]]})
        out["direct"] = run_load(c, "direct", [a, b], {**base, "publish_servers": [a["address"]],
                                                     "subscribe_servers": [e["address"]]})
        out["forwarded"] = run_load(c, "forwarded", [a, b], {**base, "publish_servers": [b["address"]],
                                                           "subscribe_servers": [e["address"]]})
    finally:
        c.close()
    return out


def fmt(v, digits=2):
    return "–" if v is None or v != v else f"{v:.{digits}f}"


def section(r, n, seconds, commit):
    L = ["<!-- cluster:begin -->", "## Cluster (NATS): edges, servers, forwarding", ""]
    L.append(f"`tools/perf/cluster_perf.py --seconds {seconds} --subscribers {n}` at {commit}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, every configuration in one "
             f"run on this machine (2 vCPUs shared by every process: nats-server, the servers, the "
             f"edges and the load; load average before the run {r['loadavg']}). Figures are "
             "medians over the window's poses; ratios are cluster / single.")
    L.append("")
    f = r["fanout"]
    single, cluster = f["single"], f["cluster"]
    per_sub_single = (single["cpu_s"][0] - f["single_idle"]["cpu_s"][0]) / n
    per_sub_cluster = (cluster["cpu_s"][0] - f["cluster_idle"]["cpu_s"][0]) / n
    L.append(f"### 1 actor x {n} subscribers at 40 Hz: a single server against 1 server + 4 edges")
    L.append("")
    L.append("| | end to end p50 ms | p99 ms | delivered of expected | server CPU s (run) | "
             "server CPU per subscriber, ms/s | edges' CPU s |")
    L.append("|---|---|---|---|---|---|---|")
    for name, rep, per, edges_cpu in (("single server", single, per_sub_single, None),
                                      ("1 server + 4 edges", cluster, per_sub_cluster,
                                       sum(cluster["cpu_s"][1:]))):
        L.append(f"| {name} | {fmt(rep['end_to_end_ms']['p50'])} | {fmt(rep['end_to_end_ms']['p99'])} | "
                 f"{rep['delivered']} of {rep['expected']} ({100 * rep['delivered'] / max(1, rep['expected']):.2f} %) | "
                 f"{fmt(rep['cpu_s'][0])} | {fmt(1e3 * per / (seconds + 4), 3)} | "
                 f"{fmt(edges_cpu) if edges_cpu is not None else '–'} |")
    ratio = lambda a, b: fmt(a / b if b else float("nan"))  # noqa: E731
    L.append(f"| ratio | {ratio(cluster['end_to_end_ms']['p50'], single['end_to_end_ms']['p50'])} | "
             f"{ratio(cluster['end_to_end_ms']['p99'], single['end_to_end_ms']['p99'])} | | "
             f"{ratio(cluster['cpu_s'][0], single['cpu_s'][0])} | "
             f"{ratio(per_sub_cluster, per_sub_single)} | |")
    L.append("")
    L.append(f"The NATS hop (owner's publish → an edge's receive, `posecast_cluster_receive_seconds`, "
             f"{int(f['hop_ms']['count'])} poses): p50 {fmt(f['hop_ms']['p50'], 3)} ms, p99 "
             f"{fmt(f['hop_ms']['p99'], 3)} ms (bucket-interpolated). Server CPU with no subscriber: "
             f"{fmt(f['single_idle']['cpu_s'][0])} s alone, {fmt(f['cluster_idle']['cpu_s'][0])} s "
             "as a cluster member (its publish and announcements included).")
    nz = f["nats"]
    if nz.get("in_msgs"):
        L.append("")
        L.append(f"NATS during the 1 server + 4 edges run: {int(nz['in_msgs'])} messages in "
                 f"({nz['in_bytes'] / nz['in_msgs']:.0f} bytes each on average: poses with their global "
                 f"transforms, announcements, KV renewals), {int(nz['out_msgs'])} out, "
                 f"nats-server CPU {fmt(nz['cpu_s'])} s.")
    L.append("")
    a = r["actors"]
    L.append("### 32 actors x 2 subscribers at 40 Hz: one server against two")
    L.append("")
    L.append("| | end to end p50 ms | p99 ms | delivered of expected | servers' CPU s (run) |")
    L.append("|---|---|---|---|---|")
    for name, rep, cpus in (("1 server (subscribers on it)", a["one"], a["one"]["cpu_s"]),
                            ("2 servers + 1 edge (subscribers on the edge)", a["two"], a["two"]["cpu_s"][:2])):
        L.append(f"| {name} | {fmt(rep['end_to_end_ms']['p50'])} | {fmt(rep['end_to_end_ms']['p99'])} | "
                 f"{rep['delivered']} of {rep['expected']} | {' + '.join(fmt(x) for x in cpus)} |")
    L.append(f"| ratio | {ratio(a['two']['end_to_end_ms']['p50'], a['one']['end_to_end_ms']['p50'])} | "
             f"{ratio(a['two']['end_to_end_ms']['p99'], a['one']['end_to_end_ms']['p99'])} | | "
             f"{ratio(sum(a['two']['cpu_s'][:2]), a['one']['cpu_s'][0])} |")
    L.append("")
    L.append(f"The edge spent {fmt(a['two']['cpu_s'][2])} s. On this 2-vCPU machine the two servers share "
             "the same cores, so the run shows the cluster's overhead and each server's share of the "
             "work, not the capacity a second machine adds (docs/scale-out.md, \"Sizing\").")
    L.append("")
    w = r["forward"]
    L.append("### Forwarding: 1 actor x 8 edge subscribers, the agent on the owner against on the other server")
    L.append("")
    L.append("| agent on | end to end p50 ms | p99 ms | delivered of expected | owner CPU s | other server CPU s |")
    L.append("|---|---|---|---|---|---|")
    for name, rep in (("the owner", w["direct"]), ("the other server (forwarded)", w["forwarded"])):
        L.append(f"| {name} | {fmt(rep['end_to_end_ms']['p50'])} | {fmt(rep['end_to_end_ms']['p99'])} | "
                 f"{rep['delivered']} of {rep['expected']} | {fmt(rep['cpu_s'][0])} | {fmt(rep['cpu_s'][1])} |")
    frames = 40 * seconds
    L.append("")
    L.append(f"Added by the forward: p50 {fmt(w['forwarded']['end_to_end_ms']['p50'] - w['direct']['end_to_end_ms']['p50'], 3)} ms, "
             f"p99 {fmt(w['forwarded']['end_to_end_ms']['p99'] - w['direct']['end_to_end_ms']['p99'], 3)} ms; "
             f"the forwarding server's CPU {fmt(1e6 * (w['forwarded']['cpu_s'][1] - w['direct']['cpu_s'][1]) / frames, 0)} µs "
             "per frame (its run's CPU minus its idle run's, over the frames).")
    L.append("<!-- cluster:end -->")
    return "\n".join(L) + "\n"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--build", default=str(ROOT / "build"))
    p.add_argument("--seconds", type=float, default=20)
    p.add_argument("--subscribers", type=int, default=1000)
    p.add_argument("--out", default=str(ROOT / "out/perf-cluster"))
    p.add_argument("--doc", default=str(ROOT / "docs/performance.md"))
    p.add_argument("--only", default="fanout,actors,forward")
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="cluster-perf-", dir=args.out)
    results = {"loadavg": " ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])}
    only = args.only.split(",")
    if "fanout" in only:
        results["fanout"] = fanout(args.build, args.seconds, args.subscribers, tmp)
    if "actors" in only:
        results["actors"] = actors(args.build, args.seconds, tmp)
    if "forward" in only:
        results["forward"] = forward(args.build, args.seconds, tmp)
    (pathlib.Path(args.out) / "cluster.json").write_text(json.dumps(results, indent=1))
    if len(only) < 3:
        print(json.dumps(results, indent=1))
        return 0
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            stdout=subprocess.PIPE, text=True).stdout.strip()
    text = section(results, args.subscribers, args.seconds, commit)
    doc = pathlib.Path(args.doc)
    page = doc.read_text() if doc.exists() else ""
    if "<!-- cluster:begin -->" in page and "<!-- cluster:end -->" in page:
        head, rest = page.split("<!-- cluster:begin -->", 1)
        tail = rest.split("<!-- cluster:end -->", 1)[1].lstrip("\n")
        page = head + text + ("\n" + tail if tail else "")
    else:
        page = page.rstrip() + "\n\n" + text
    doc.write_text(page)
    (pathlib.Path(__file__).resolve().parent / "cluster.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
