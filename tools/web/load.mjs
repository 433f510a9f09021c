// Browser-protocol load on posecast-web (docs/performance.md, "Web gateway"): N event-stream
// clients (node's http, not tabs) on one actor for S seconds, each reading every event as a
// browser's EventSource would. Reports delivered and dropped poses (the gateway tells each
// stream how many it dropped), the gateway latency (gateway receipt → client receipt, both this
// machine's clock) and, given the gateway's pid, its CPU per connection.
//
//   node tools/web/load.mjs --url http://127.0.0.1:8080 --actor demo --connections 200 \
//       --seconds 30 [--gateway-pid PID] [--token T] [--json FILE]
// Only loopback URLs are accepted; every connection is closed when the run ends.
import http from 'node:http';
import fs from 'node:fs';
import {Worker, isMainThread, parentPort, workerData} from 'node:worker_threads';

const args = isMainThread ? Object.fromEntries(process.argv.slice(2).reduce((acc, a, i, all) => {
  if (a.startsWith('--')) acc.push([a.slice(2), all[i + 1] && !all[i + 1].startsWith('--') ? all[i + 1] : 'true']);
  return acc;
}, [])) : workerData.args;
const url = new URL(args.url || 'http://127.0.0.1:8080');
if (!['127.0.0.1', 'localhost', '[::1]'].includes(url.hostname) && !url.hostname.startsWith('127.')) {
  console.error(`load: ${url.hostname} is not a loopback address; this tool loads only this machine`);
  process.exit(2);
}
const actor = args.actor || 'demo';
const connections = Number(args.connections || 200);
const seconds = Number(args.seconds || 30);
const warmup = Number(args.warmup || 3);
const pid = args['gateway-pid'] ? Number(args['gateway-pid']) : null;
const nowNs = () => (performance.timeOrigin + performance.now()) * 1e6;
const clockTicks = 100;  // USER_HZ on Linux
function cpuSeconds(p) {
  const fields = fs.readFileSync(`/proc/${p}/stat`, 'utf8').split(') ')[1].split(' ');
  return (Number(fields[11]) + Number(fields[12])) / clockTicks;  // utime + stime
}

const clients = [];
let measuring = false;
let latencies = [];  // gateway receipt → here, ms, measured window only
function connect(i) {
  const c = {i, events: 0, dropped: 0, droppedAtStart: 0, eventsAtStart: 0, connected: false, error: null, buffer: ''};
  const headers = {Accept: 'text/event-stream'};
  if (args.token) headers.Authorization = `Bearer ${args.token}`;
  c.req = http.get({host: url.hostname, port: url.port, path: `/api/actor/${encodeURIComponent(actor)}/stream`, headers, agent: false}, (res) => {
    if (res.statusCode !== 200) { c.error = `HTTP ${res.statusCode}`; res.resume(); return; }
    c.connected = true;
    res.setEncoding('utf8');
    res.on('data', (chunk) => {
      c.buffer += chunk;
      let end;
      while ((end = c.buffer.indexOf('\n\n')) >= 0) {
        const block = c.buffer.slice(0, end);
        c.buffer = c.buffer.slice(end + 2);
        if (!block.startsWith('event: pose')) continue;
        const lines = block.split('\n').filter((l) => l.startsWith('data: ')).map((l) => l.slice(6));
        if (lines.length < 2) continue;
        const t = nowNs();
        const header = Buffer.from(lines[0].slice(0, 64), 'base64');
        const gatewayNs = Number(header.readBigInt64LE(32));
        const [, droppedTotal] = lines[1].split(' ').map(Number);
        c.events++;
        c.dropped = droppedTotal;
        if (measuring) latencies.push((t - gatewayNs) / 1e6);
      }
    });
    res.on('error', (e) => { c.error = e.message; });
  });
  c.req.on('error', (e) => { c.error = e.message; });
  clients.push(c);
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// A worker thread holds its share of the connections; the main thread measures.
if (!isMainThread) {
  for (let i = 0; i < workerData.count; ++i) {
    connect(i);
    if (i % 10 === 9) await sleep(50);
  }
  parentPort.on('message', (m) => {
    if (m === 'status') {
      parentPort.postMessage({connected: clients.filter((c) => c.connected).length,
                              pending: clients.filter((c) => !c.connected && !c.error).length});
    } else if (m === 'start') {
      for (const c of clients) { c.eventsAtStart = c.events; c.droppedAtStart = c.dropped; }
      measuring = true;
    } else if (m === 'stop') {
      measuring = false;
      for (const c of clients) c.req.destroy();
      parentPort.postMessage({
        delivered: clients.reduce((s, c) => s + c.events - c.eventsAtStart, 0),
        dropped: clients.reduce((s, c) => s + c.dropped - c.droppedAtStart, 0),
        errors: clients.filter((c) => c.error).map((c) => c.error),
        cpu_s: process.cpuUsage().user / 1e6 + process.cpuUsage().system / 1e6,
        latencies});
      process.exit(0);
    }
  });
} else {
// Connections spread over --workers threads (default: one per 50), so that the clients' own
// parsing is not the bottleneck on a small machine.
const workers = Number(args.workers || Math.max(1, Math.ceil(connections / 50)));
const pool = [];
for (let w = 0; w < workers; ++w) {
  const count = Math.floor(connections / workers) + (w < connections % workers ? 1 : 0);
  pool.push(new Worker(new URL(import.meta.url), {workerData: {args, count}}));
}
const ask = (worker, message) => new Promise((resolve) => { worker.once('message', resolve); worker.postMessage(message); });
const openBy = Date.now() + 60000;
let status = [];
while (Date.now() < openBy) {
  status = await Promise.all(pool.map((w) => ask(w, 'status')));
  if (status.every((s) => s.pending === 0)) break;
  await sleep(200);
}
await sleep(warmup * 1000);
const connected = status.reduce((s, x) => s + x.connected, 0);
const statsUrl = `${url.origin}/api/stats`;
const statsHeaders = args.token ? {Authorization: `Bearer ${args.token}`} : {};
async function stats() {
  for (let attempt = 1; ; ++attempt) {
    try {
      return await (await fetch(statsUrl, {headers: statsHeaders, signal: AbortSignal.timeout(5000)})).json();
    } catch (e) {
      if (attempt >= 5) throw new Error(`GET ${statsUrl}: ${e.cause?.message || e.message}`);
      await sleep(200);
    }
  }
}
const stats0 = await stats();
const cpu0 = pid ? cpuSeconds(pid) : null;
const clientCpu0 = cpuSeconds(process.pid);
const t0 = performance.now();
for (const w of pool) w.postMessage('start');
await sleep(seconds * 1000);
const cpu1 = pid ? cpuSeconds(pid) : null;
const stats1 = await stats();
const results = await Promise.all(pool.map((w) => ask(w, 'stop')));
const elapsed = (performance.now() - t0) / 1000;  // the workers' window: start … stop
const clientCpu = cpuSeconds(process.pid) - clientCpu0;
latencies = results.flatMap((r) => r.latencies);

const feed0 = stats0.feeds.find((f) => f.actor === actor) || {poses: 0};
const feed1 = stats1.feeds.find((f) => f.actor === actor) || {poses: 0};
const poses = feed1.poses - feed0.poses;  // poses the gateway received from the server
const delivered = results.reduce((s, r) => s + r.delivered, 0);
const dropped = results.reduce((s, r) => s + r.dropped, 0);
latencies.sort((a, b) => a - b);
const pct = (p) => latencies.length ? latencies[Math.min(latencies.length - 1, Math.floor(p * latencies.length))] : NaN;
const report = {
  connections, connected, workers, errors: results.flatMap((r) => r.errors).slice(0, 5),
  seconds: elapsed, poses_in: poses, poses_in_per_s: poses / elapsed,
  delivered, delivered_per_connection_per_s: delivered / connections / elapsed,
  dropped, delivered_fraction: delivered / (delivered + dropped),
  gateway_latency_ms: {p50: pct(0.5), p90: pct(0.9), p99: pct(0.99), max: latencies[latencies.length - 1]},
  gateway_cpu_s_per_s: pid ? (cpu1 - cpu0) / elapsed : null,
  gateway_cpu_percent_per_connection: pid ? 100 * (cpu1 - cpu0) / elapsed / connections : null,
  clients_cpu_s_per_s: clientCpu / elapsed,
  machine_load_average: fs.readFileSync('/proc/loadavg', 'utf8').split(' ').slice(0, 3).map(Number),
};
console.log(JSON.stringify(report, null, 2));
if (args.json) fs.writeFileSync(args.json, JSON.stringify(report, null, 2) + '\n');
process.exit(connected === connections ? 0 : 1);
}
