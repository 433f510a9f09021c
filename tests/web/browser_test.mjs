// posecast-web in a real browser (headless Debian chromium, driven by puppeteer-core), against a
// real posecast-server on the embedded default fed by the simulated IS-900 through the sensor
// agent, as scripts/demo.sh runs them (and a second gateway over HTTPS). Run by CTest
// (WebBrowserTest) with node's test runner:
//
//   node --test tests/web/browser_test.mjs   (binaries from POSECAST_*_BIN, see CMakeLists.txt)
//
// Actors: "demo" (simulated IS-900, every station), "limp" (a second simulated IS-900 whose
// station 5 — the left ankle — loses tracking 3 s in) and "perf" (a simulated performer holding
// the eight calibration poses, web_test_helper perform). The truth for the rendered joints
// comes from the SDK (web_test_helper truth), never from the gateway.
//
// Exit 77 (CTest: skipped) with a message when no browser can run here — never in CI (CI=true),
// where that is a failure.
import {test, before, after} from 'node:test';
import assert from 'node:assert/strict';
import {spawn, execFile} from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import zlib from 'node:zlib';
import {fileURLToPath} from 'node:url';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const BIN = {
  server: process.env.POSECAST_SERVER_BIN,
  agent: process.env.POSECAST_AGENT_BIN,
  web: process.env.POSECAST_WEB_BIN,
  helper: process.env.POSECAST_WEB_HELPER_BIN,
};
const CHROMIUM = process.env.POSECAST_CHROMIUM || '/usr/bin/chromium';
const OUT = process.env.POSECAST_WEB_TEST_OUT || fs.mkdtempSync(path.join(os.tmpdir(), 'posecast-web-test-'));
fs.mkdirSync(OUT, {recursive: true});

function skipOrFail(why) {
  if (process.env.CI) {
    console.error(`WebBrowserTest: ${why}; in CI the browser tests must run (scripts/setup.sh installs chromium and the npm packages)`);
    process.exit(1);
  }
  console.error(`WebBrowserTest: SKIPPED: ${why} (scripts/setup.sh installs what is missing)`);
  process.exit(77);
}
for (const [name, file] of Object.entries(BIN)) {
  if (!file || !fs.existsSync(file)) skipOrFail(`the ${name} binary (${file}) is missing`);
}
if (!fs.existsSync(CHROMIUM)) skipOrFail(`no browser at ${CHROMIUM} (Debian package chromium)`);
let puppeteer;
try {
  puppeteer = (await import('puppeteer-core')).default;
} catch (e) {
  skipOrFail(`puppeteer-core is not installed in tests/web/node_modules (npm ci --prefix tests/web): ${e.message}`);
}

// ---- processes --------------------------------------------------------------------------------
const children = [];
function start(name, file, args, stdin = 'ignore') {
  const log = fs.openSync(path.join(OUT, name + '.log'), 'w');
  const child = spawn(file, args, {stdio: [stdin, log, log]});
  child.name = name;
  child.exited = new Promise((resolve) => child.on('exit', (code, signal) => resolve({code, signal})));
  children.push(child);
  return child;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function waitFor(what, fn, timeoutMs = 60000, everyMs = 100) {
  const end = Date.now() + timeoutMs;
  let last;
  while (Date.now() < end) {
    try {
      last = await fn();
      if (last) return last;
    } catch (e) { last = e; }
    await sleep(everyMs);
  }
  throw new Error(`timed out waiting for ${what} (last: ${last instanceof Error ? last.message : JSON.stringify(last)})`);
}
function readPorts(file) {
  if (!fs.existsSync(file)) return null;
  const out = {};
  for (const line of fs.readFileSync(file, 'utf8').split('\n')) {
    const [k, v] = line.split('=');
    if (v) out[k] = Number(v);
  }
  return out;
}
function run(file, args) {
  return new Promise((resolve, reject) => {
    execFile(file, args, {maxBuffer: 1 << 24}, (err, stdout, stderr) => {
      if (err) reject(new Error(`${path.basename(file)} ${args.join(' ')}: ${stderr || err.message}`));
      else resolve(stdout);
    });
  });
}

const TOKENS = {
  admin: 'admin-token-0123456789abcdef',
  viewer: 'viewer-token-0123456789abcdef',
  demo: 'publish-demo-0123456789abcdef',
  limp: 'publish-limp-0123456789abcdef',
  perf: 'publish-perf-0123456789abcdef',
};
const tokenFile = (name) => path.join(OUT, name + '.token');
let server, base, browser;

before(async () => {
  fs.writeFileSync(path.join(OUT, 'tokens'),
      `admin ${TOKENS.admin}\nviewer ${TOKENS.viewer}\npublish ${TOKENS.demo} demo\n` +
      `publish ${TOKENS.limp} limp\npublish ${TOKENS.perf} perf\n`);
  for (const [name, token] of Object.entries(TOKENS)) fs.writeFileSync(tokenFile(name), token + '\n');
  for (const f of ['ports', 'web_ports']) fs.rmSync(path.join(OUT, f), {force: true});
  start('server', BIN.server, ['--listen', '127.0.0.1:0', '--metrics-listen', '127.0.0.1:0',
    '--port-file', path.join(OUT, 'ports'), '--tokens', path.join(OUT, 'tokens')]);
  const ports = await waitFor('the server port file', () => {
    const p = readPorts(path.join(OUT, 'ports'));
    return p && p.grpc_port && p.metrics_port ? p : null;
  });
  server = `127.0.0.1:${ports.grpc_port}`;
  await waitFor('the server to be ready', async () =>
    (await fetch(`http://127.0.0.1:${ports.metrics_port}/readyz`)).status === 200, 120000, 200);
  for (const [actor, faults] of [['demo', null], ['limp', 'lost:5:3:100000']]) {
    const link = path.join(OUT, `is900-${actor}`);
    fs.rmSync(link, {force: true});
    start(`simulator-${actor}`, BIN.agent, ['simulate-is900', '--link', link, '--rate', '60',
      ...(faults ? ['--faults', faults] : [])]);
    await waitFor(`the simulated IS-900 of ${actor}`, () => fs.existsSync(link));
    start(`agent-${actor}`, BIN.agent, ['is900', '--device', link, '--server', server,
      '--actor', actor, '--token-file', tokenFile(actor)]);
  }
  start('web', BIN.web, ['--server', server, '--listen', '127.0.0.1:0', '--port-file',
    path.join(OUT, 'web_ports'), '--tokens', path.join(OUT, 'tokens'),
    '--token-file', tokenFile('viewer')]);
  const web = await waitFor('the gateway port file', () => readPorts(path.join(OUT, 'web_ports'))?.http_port);
  base = `http://127.0.0.1:${web}`;
  await waitFor('the gateway to answer', async () => (await fetch(`${base}/api/clock`)).ok);
  try {
    browser = await puppeteer.launch({
      executablePath: CHROMIUM,
      headless: true,
      userDataDir: fs.mkdtempSync(path.join(OUT, 'chromium-profile-')),
      args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
        '--disable-background-networking', '--disable-component-update', '--disable-sync',
        '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--window-size=1280,720'],
      defaultViewport: {width: 1280, height: 720},
      timeout: 120000,
      protocolTimeout: 180000,
    });
  } catch (e) {
    skipOrFail(`chromium does not start here: ${e.message}`);
  }
});

after(async () => {
  if (browser) await browser.close();
  for (const child of children.reverse()) {
    if (child.exitCode === null && child.signalCode === null) child.kill('SIGTERM');
  }
  await Promise.race([Promise.all(children.map((c) => c.exited)), sleep(10000)]);
  for (const child of children) if (child.exitCode === null && child.signalCode === null) child.kill('SIGKILL');
});

// A loaded 2-core machine (CI's too) can take tens of seconds to load a page with three.js.
async function newPage() {
  const page = await browser.newPage();
  page.setDefaultNavigationTimeout(180000);
  page.setDefaultTimeout(180000);
  return page;
}
async function openPage(url) {
  const page = await newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.errors = errors;
  const response = await page.goto(url, {waitUntil: 'load'});
  page.response = response;
  return page;
}
const viewer = (page, expr) => page.evaluate(expr);

// ---- tests -------------------------------------------------------------------------------------
test('a wrong token, or none, gets the login page and no actor data', async () => {
  const page = await openPage(`${base}/actor/demo?token=not-a-token-0123456789`);
  assert.equal(page.response.status(), 401);
  assert.ok(await page.$('form#login'), 'the login form is shown');
  assert.equal(await page.$eval('#message', (e) => e.textContent), 'unknown token');
  assert.equal(await page.evaluate(() => typeof window.posecastViewer), 'undefined');
  const api = await fetch(`${base}/api/actor/demo/stream`);
  assert.equal(api.status, 401);
  assert.match((await api.json()).error, /log in/);
  // A publish token watches only its own actors.
  const publish = await fetch(`${base}/actor/limp?token=${TOKENS.demo}`, {redirect: 'manual'});
  assert.equal(publish.status, 401);
  assert.match(await publish.text(), /may not view actor &#39;limp&#39;|may not view actor 'limp'/);
  // The login form with the viewer token sets the cookie and goes on to the page.
  await page.type('#token', TOKENS.viewer);
  await Promise.all([page.waitForNavigation({waitUntil: 'load'}), page.click('button[type=submit]')]);
  assert.equal(new URL(page.url()).pathname, '/actor/demo');
  await waitFor('the page to receive poses', () => viewer(page, () => window.posecastViewer?.poses > 0));
  await page.close();
});

let demoPage;
test('the page receives the live poses and renders the server\'s joint positions within 1 mm', async () => {
  const truthFile = path.join(OUT, 'truth.jsonl');
  const truth = start('truth', BIN.helper, ['truth', '--server', server, '--actor', 'demo',
    '--token-file', tokenFile('viewer'), '--seconds', '45', '--out', truthFile]);
  await sleep(1000);
  demoPage = await openPage(`${base}/actor/demo?token=${TOKENS.viewer}`);
  assert.equal(new URL(demoPage.url()).search, '', 'the token left the address bar for a cookie');
  // Software WebGL on a loaded 2-core machine draws a few frames a second: every pose arrives,
  // the newest is drawn.
  await waitFor('100 poses and 30 rendered frames', () => viewer(demoPage, () =>
    window.posecastViewer.actors.demo?.poses >= 100 && window.posecastViewer.actors.demo.rendered.size >= 30), 120000);
  const state = await viewer(demoPage, () => {
    const a = window.posecastViewer.actors.demo;
    const pct = (key, p) => {
      const v = a.latency_ms.map((x) => x[key]).filter(Number.isFinite).sort((x, y) => x - y);
      return v[Math.min(v.length - 1, Math.floor(p * v.length))];
    };
    return {poses: a.poses, rendered: Object.fromEntries(a.rendered), p50: a.p50_ms, p99: a.p99_ms,
      gateway_p50: pct('gateway_ms', 0.5), gateway_p99: pct('gateway_ms', 0.99),
      to_page_p50: pct('to_page_ms', 0.5), to_page_p99: pct('to_page_ms', 0.99),
      dropped: a.dropped, clock: window.posecastViewer.clock, sites: a.sites};
  });
  assert.ok(state.poses >= 100, `${state.poses} poses received`);
  await truth.exited;
  const truthBySeq = new Map();
  for (const line of fs.readFileSync(truthFile, 'utf8').split('\n')) {
    if (!line) continue;
    const j = JSON.parse(line);
    truthBySeq.set(j.seq, j.joints);
  }
  let matched = 0, worst = 0;
  for (const [seq, joints] of Object.entries(state.rendered)) {
    const t = truthBySeq.get(Number(seq));
    if (!t) continue;
    assert.equal(joints.length, t.length, 'one rendered joint per skeleton joint');
    for (let j = 0; j < t.length; ++j) {
      const d = Math.hypot(joints[j][0] - t[j][0], joints[j][1] - t[j][1], joints[j][2] - t[j][2]);
      worst = Math.max(worst, d);
    }
    ++matched;
  }
  assert.ok(matched >= 20, `${matched} rendered frames matched the truth by sequence`);
  assert.ok(worst < 1e-3, `worst rendered joint error ${(worst * 1e3).toFixed(3)} mm`);
  assert.ok(Number.isFinite(state.p50) && Number.isFinite(state.p99), 'the overlay has latency figures');
  assert.ok(state.sites.length === 6 && state.sites.every((s) => !s.missing && s.color === '#4fc16f'),
      `every site tracked and green: ${JSON.stringify(state.sites)}`);
  // The six readings are drawn where the trackers put them: at their sites on the solved body
  // (the simulated IS-900 is the default layout with 3 mm noise; the solve fits it to ~1 mm).
  for (const s of state.sites) {
    assert.ok(s.reading, `${s.site}: its reading is drawn`);
    const d = Math.hypot(...s.reading.map((v, i) => v - s.marker[i]));
    assert.ok(d < 0.05, `${s.site}: reading ${(d * 100).toFixed(1)} cm from its site on the body`);
  }
  assert.deepEqual(demoPage.errors, []);
  const figures = {poses: state.poses, matched, worst_mm: worst * 1e3, latency_p50_ms: state.p50,
    latency_p99_ms: state.p99, capture_to_gateway_ms: [state.gateway_p50, state.gateway_p99],
    gateway_write_to_page_ms: [state.to_page_p50, state.to_page_p99], dropped: state.dropped,
    clock: state.clock, load_average: fs.readFileSync('/proc/loadavg', 'utf8').split(' ').slice(0, 3)};
  fs.writeFileSync(path.join(OUT, 'figures.json'), JSON.stringify(figures, null, 2));
  console.log(`# browser: ${state.poses} poses, ${matched} rendered frames matched, worst ${(worst * 1e3).toFixed(4)} mm, ` +
      `capture→browser latency p50 ${state.p50.toFixed(1)} ms p99 ${state.p99.toFixed(1)} ms ` +
      `(capture→gateway p50 ${state.gateway_p50.toFixed(1)} p99 ${state.gateway_p99.toFixed(1)}; ` +
      `gateway write→page p50 ${state.to_page_p50.toFixed(1)} p99 ${state.to_page_p99.toFixed(1)}); ` +
      `load average ${figures.load_average.join(' ')}`);
});

// Minimal PNG reader (8-bit RGB/RGBA, not interlaced), enough for chromium's screenshots.
function decodePng(buffer) {
  let pos = 8, width = 0, height = 0, type = 0;
  const idat = [];
  while (pos < buffer.length) {
    const len = buffer.readUInt32BE(pos);
    const kind = buffer.toString('ascii', pos + 4, pos + 8);
    const data = buffer.subarray(pos + 8, pos + 8 + len);
    if (kind === 'IHDR') {
      width = data.readUInt32BE(0); height = data.readUInt32BE(4);
      assert.equal(data[8], 8, 'bit depth 8');
      type = data[9];
      assert.equal(data[12], 0, 'not interlaced');
    } else if (kind === 'IDAT') idat.push(data);
    pos += 12 + len;
  }
  const bpp = type === 6 ? 4 : type === 2 ? 3 : 0;
  assert.ok(bpp, `PNG colour type ${type}`);
  const raw = zlib.inflateSync(Buffer.concat(idat));
  const stride = width * bpp, out = Buffer.alloc(height * stride);
  for (let y = 0; y < height; ++y) {
    const f = raw[y * (stride + 1)];
    for (let x = 0; x < stride; ++x) {
      const v = raw[y * (stride + 1) + 1 + x];
      const a = x >= bpp ? out[y * stride + x - bpp] : 0;
      const b = y > 0 ? out[(y - 1) * stride + x] : 0;
      const c = x >= bpp && y > 0 ? out[(y - 1) * stride + x - bpp] : 0;
      let p = 0;
      if (f === 1) p = a; else if (f === 2) p = b; else if (f === 3) p = (a + b) >> 1;
      else if (f === 4) { const pa = Math.abs(b - c), pb = Math.abs(a - c), pc = Math.abs(a + b - 2 * c); p = pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      out[y * stride + x] = (v + p) & 255;
    }
  }
  return {width, height, bpp, pixel: (x, y) => out.subarray((y * width + x) * bpp, (y * width + x) * bpp + 3)};
}

test('the screenshot shows the avatar where the page projected it, not a blank canvas', async () => {
  assert.ok(demoPage, 'the live page of the previous test');
  await demoPage.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const file = path.join(OUT, 'web-viewer.png');
  const [png, box] = await Promise.all([demoPage.screenshot({type: 'png'}), viewer(demoPage, () => window.posecastViewer.screenBox)]);
  fs.writeFileSync(file, png);
  const image = decodePng(Buffer.from(png));
  // The body's colour (#d9823b, shaded): clearly orange.
  let count = 0, inside = 0;
  const margin = 80;
  for (let y = 0; y < image.height; ++y) {
    for (let x = 0; x < image.width; ++x) {
      const [r, g, b] = image.pixel(x, y);
      if (r > 120 && r - b > 70 && g > b + 20 && r > g + 25) {
        ++count;
        if (x >= box.x0 - margin && x <= box.x1 + margin && y >= box.y0 - margin && y <= box.y1 + margin) ++inside;
      }
    }
  }
  console.log(`# screenshot ${file}: ${count} avatar pixels, ${inside} inside the projected box ${JSON.stringify(box)}`);
  assert.ok(count > 1500, `${count} avatar-coloured pixels`);
  assert.ok(inside / count > 0.95, `${inside} of ${count} avatar pixels inside the projected body`);
  assert.ok(box.x1 - box.x0 > 20 && box.y1 - box.y0 > 100, `the body spans the screen: ${JSON.stringify(box)}`);
  await demoPage.close();
});

test('a dropped sensor turns its site red', async () => {
  const page = await openPage(`${base}/actor/limp?token=${TOKENS.viewer}`);
  const sites = await waitFor('the left ankle to be missing', () => viewer(page, () => {
    const a = window.posecastViewer.actors.limp;
    return a && a.sites.length === 6 && a.sites.find((s) => s.site === 'left_ankle').missing ? a.sites : null;
  }), 60000);
  for (const s of sites) {
    if (s.site === 'left_ankle') assert.equal(s.color, '#e5484d', 'the missing site is red');
    else assert.deepEqual([s.site, s.missing, s.color], [s.site, false, '#4fc16f']);
  }
  const overlay = await page.$eval('.overlay', (e) => e.textContent);
  assert.match(overlay, /missing sites\s*left_ankle/);
  await page.close();
});

test('a calibration run from the page completes and changes the actor\'s skeleton', async () => {
  await run(BIN.helper, ['create', '--server', server, '--actor', 'perf', '--token-file', tokenFile('admin')]);
  const before = JSON.parse(await run(BIN.helper, ['skeleton', '--server', server, '--actor', 'perf', '--token-file', tokenFile('admin')]));
  assert.equal(before.calibrated, false);
  // The actor's publish token may calibrate it (the server checks it again).
  // The performer follows the page as a person follows the guide: it holds each pose until the
  // page asks for the next one (window.posecastOnCapture, called as each capture starts, writes
  // the pose to its standard input).
  let performer = null;
  const page = await newPage();
  await page.exposeFunction('posecastOnCapture', (pose) => { if (performer) performer.stdin.write(`${pose}\n`); });
  await page.goto(`${base}/actor/perf/calibrate?token=${TOKENS.perf}`, {waitUntil: 'load'});
  await waitFor('the calibration page', () => viewer(page, () => window.posecastViewer?.calibration?.state === 'idle'));
  await page.click('#start');
  await waitFor('the first capture', () => viewer(page, () => window.posecastViewer.calibration.state === 'capturing'), 30000);
  await sleep(700);  // the capture is listening at the server before the performer starts
  performer = start('performer', BIN.helper, ['perform', '--server', server, '--actor', 'perf',
    '--token-file', tokenFile('perf'), '--seed', '7', '--follow', '1'], 'pipe');
  // A picture of the guide at work for docs/web.md (the third pose, held).
  await waitFor('the third pose', () => viewer(page, () => window.posecastViewer.calibration.pose >= 2 ||
      window.posecastViewer.calibration.state !== 'capturing'), 120000, 250);
  await sleep(1500);
  await page.screenshot({path: path.join(OUT, 'web-calibrate.png')});
  const result = await waitFor('the result', () => viewer(page, () => {
    const c = window.posecastViewer.calibration;
    return c.state === 'result' || c.state === 'failed'
        ? {state: c.state, message: c.message, holds: c.holds, outcome: c.outcome, log: c.log} : null;
  }), 240000, 250);
  performer.stdin.end('end\n');
  console.log(`# calibration captures: ${JSON.stringify(result.log)}`);
  fs.writeFileSync(path.join(OUT, 'calibration-result.json'), JSON.stringify(result, null, 2));
  assert.equal(result.state, 'result', `calibration: ${result.message}`);
  assert.equal(result.holds.length, 8);
  assert.ok(result.outcome.converged, result.outcome.message);
  assert.equal(result.outcome.applied, false, 'not applied before Apply');
  assert.equal(result.outcome.bones.length, 30);
  assert.ok(result.outcome.bones.every((b) => b.sd_m > 0 && b.length_m > 0));
  // Every hold was the pose asked for: the solve fits them to the noise (3 mm, 0.5°).
  assert.ok(result.outcome.rms_position_mm < 5, `rms position misfit ${result.outcome.rms_position_mm} mm`);
  assert.match(await page.$eval('#result', (e) => e.textContent), /lfemur/);
  await page.click('#apply');
  const applied = await waitFor('applied', () => viewer(page, () => {
    const c = window.posecastViewer.calibration;
    return c.state === 'applied' || c.state === 'failed' ? {state: c.state, message: c.message} : null;
  }), 60000);
  assert.equal(applied.state, 'applied', applied.message);
  const after = JSON.parse(await run(BIN.helper, ['skeleton', '--server', server, '--actor', 'perf', '--token-file', tokenFile('admin')]));
  assert.equal(after.calibrated, true);
  assert.ok(Object.keys(before.lengths).length >= 30, 'the skeleton has its bones');
  assert.deepEqual(Object.keys(after.lengths).sort(), Object.keys(before.lengths).sort());
  const changed = Object.keys(before.lengths).filter((b) => Math.abs(before.lengths[b] - after.lengths[b]) > 1e-3);
  assert.ok(changed.length >= 10, `bones whose length changed: ${changed.join(', ')}`);
  console.log(`# calibration: ${changed.length} bone lengths changed; rms ${result.outcome.rms_position_mm.toFixed(2)} mm`);
  await performer.exited;
  await page.close();
});

test('several actors share one scene', async () => {
  const page = await openPage(`${base}/scene?actors=demo,limp&token=${TOKENS.viewer}`);
  const counts = await waitFor('poses of both actors', () => viewer(page, () => {
    const a = window.posecastViewer.actors;
    return a.demo?.poses > 20 && a.limp?.poses > 20 && a.demo.rendered.size > 0 && a.limp.rendered.size > 0
        ? {demo: a.demo.poses, limp: a.limp.poses, overlays: document.querySelectorAll('.overlay').length} : null;
  }), 90000);
  assert.equal(counts.overlays, 2, 'one overlay per actor');
  // One SDK subscription per actor, however many streams watch it.
  const stats = await (await fetch(`${base}/api/stats`, {headers: {Authorization: `Bearer ${TOKENS.viewer}`}})).json();
  for (const actor of ['demo', 'limp']) {
    const feeds = stats.feeds.filter((f) => f.actor === actor);
    assert.equal(feeds.length, 1, `${actor}: one feed`);
    assert.ok(feeds[0].streams >= 1);
  }
  await page.close();
});

test('with --tls-cert and --tls-key the gateway serves HTTPS', async () => {
  const cert = path.join(OUT, 'web-cert.pem'), key = path.join(OUT, 'web-key.pem');
  await run('/usr/bin/openssl', ['req', '-x509', '-newkey', 'rsa:2048', '-nodes', '-days', '1',
    '-subj', '/CN=127.0.0.1', '-keyout', key, '-out', cert]);
  const portFile = path.join(OUT, 'tls_ports');
  fs.rmSync(portFile, {force: true});
  const tls = start('web-tls', BIN.web, ['--server', server, '--listen', '127.0.0.1:0', '--port-file',
    portFile, '--tokens', path.join(OUT, 'tokens'), '--token-file', tokenFile('viewer'),
    '--tls-cert', cert, '--tls-key', key]);
  const port = await waitFor('the TLS gateway', () => readPorts(portFile)?.http_port);
  const page = await newPage();
  const client = await page.createCDPSession();
  await client.send('Security.setIgnoreCertificateErrors', {ignore: true});
  const response = await page.goto(`https://127.0.0.1:${port}/actor/demo?token=wrong-token-0123456789`, {waitUntil: 'load'});
  assert.equal(response.status(), 401);
  assert.ok(await page.$('form#login'), 'the login page, over HTTPS');
  await page.goto(`https://127.0.0.1:${port}/actor/demo?token=${TOKENS.viewer}`, {waitUntil: 'load'});
  const cookies = await page.cookies();
  assert.ok(cookies.some((c) => c.name === 'posecast_token' && c.secure && c.httpOnly), JSON.stringify(cookies));
  await waitFor('poses over HTTPS', () => viewer(page, () => window.posecastViewer?.actors.demo?.poses > 10), 90000);
  const plain = await fetch(`http://127.0.0.1:${port}/api/clock`).then(() => 'answered', (e) => 'refused');
  assert.equal(plain, 'refused', 'no plain HTTP on the TLS port');
  await page.close();
  tls.kill('SIGTERM');
  assert.equal((await tls.exited).code, 0, 'the gateway stops cleanly on SIGTERM');
});
