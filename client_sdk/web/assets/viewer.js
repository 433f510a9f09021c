// posecast-web's viewer (docs/web.md): live avatars in three.js (Debian libjs-three, served by the
// gateway), fed by the gateway's event stream (/api/actor/NAME/stream), with a health overlay per
// actor; and the guided calibration page built on it.
//
// What the page drew is exposed on window.posecastViewer for tests and tools:
//   poses                      poses decoded, every actor
//   actors[name].rendered      Map sequence → joint world positions [[x,y,z], …] as rendered
//                              (read back from the scene after the frame was drawn; last 4000)
//   actors[name].sites         per sensor site {site, missing, color, marker, reading}: the
//                              marker drawn on the body and where the reading's axes were drawn
//   actors[name].latency_ms    each pose of the last 5 s: {t, ms: capture → page, gateway_ms:
//                              capture → gateway, to_page_ms: gateway's write → page}
//   actors[name].dropped       frames the gateway dropped for this tab (it says so)
//   clock                      {offset_ns, rtt_ms}: gateway clock − browser clock
//   calibration                the calibration page's state
'use strict';
(function () {
const SITES = ['head', 'torso', 'left_hand', 'right_hand', 'left_ankle', 'right_ankle'];
const BODY_COLOURS = [0xd9823b, 0x3b8fd9, 0xb04fd9, 0xd9c23b];
const RED = 0xe5484d, GREEN = 0x4fc16f, TARGET = 0x58d26a;
const HEADER = 64, JOINT_FLOATS = 7, SENSOR_FLOATS = 8;
const FLAG_PRIOR_ONLY = 1, FLAG_COLD_START = 2, FLAG_RESTARTED = 4, FLAG_CONVERGED = 8;

const P = window.posecastViewer = {poses: 0, actors: {}, clock: null, calibration: null};
const nowMs = () => performance.timeOrigin + performance.now();

async function api(path, options) {
  const r = await fetch(path, Object.assign({credentials: 'same-origin'}, options || {}));
  let body = null;
  try { body = await r.json(); } catch (e) { body = {error: r.statusText}; }
  if (r.status === 401) { location.href = '/login?next=' + encodeURIComponent(location.pathname + location.search); }
  if (!r.ok) { const e = new Error(body.error || r.statusText); e.status = r.status; throw e; }
  return body;
}

// The gateway's clock against ours: offset = gateway time − the midpoint of the request's send
// and the response's first byte, both as the network stack timed them (Resource Timing, so a
// busy page script does not skew them); the sample with the shortest round trip wins, kept
// across measurements unless it is over a minute old.
let clockSerial = 0;
async function measureClock() {
  let best = P.clock && nowMs() - P.clock.at < 60000 ? P.clock : null;
  for (let i = 0; i < 7; ++i) {
    const url = '/api/clock?n=' + (++clockSerial);
    const t0 = nowMs();
    const j = await api(url);
    const t1 = nowMs();
    let sent = t0, received = t1;
    const entry = performance.getEntriesByName(new URL(url, location.href).href).pop();
    if (entry && entry.requestStart > 0 && entry.responseStart > 0) {
      sent = performance.timeOrigin + entry.requestStart;
      received = performance.timeOrigin + entry.responseStart;
    }
    const sample = {rtt_ms: received - sent, offset_ns: j.gateway_ns - (sent + received) / 2 * 1e6, at: t1};
    if (!best || sample.rtt_ms < best.rtt_ms) best = sample;
  }
  performance.clearResourceTimings();
  P.clock = best;
  return best;
}

// One pose of the wire layout (docs/web.md, "Wire layout").
function decodePose(b64) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
  const dv = new DataView(bytes.buffer);
  const version = dv.getUint32(0, true);
  if (version !== 1) throw new Error('pose layout version ' + version + ' (this page reads 1)');
  const nj = dv.getUint16(4, true), ns = dv.getUint16(6, true);
  const pose = {
    sequence: Number(dv.getBigUint64(8, true)),
    capture_ns: Number(dv.getBigInt64(16, true)),
    solved_ns: Number(dv.getBigInt64(24, true)),
    gateway_ns: Number(dv.getBigInt64(32, true)),
    flags: dv.getUint32(40, true),
    missing: dv.getUint32(44, true),
    position_error_m: dv.getFloat32(48, true),
    synth_s: dv.getFloat32(52, true),
    iterations: dv.getUint32(56, true),
    server_missed: dv.getUint32(60, true),
  };
  pose.joints = new Float32Array(bytes.buffer, HEADER, nj * JOINT_FLOATS);
  pose.sensors = new Float32Array(bytes.buffer, HEADER + 4 * nj * JOINT_FLOATS, ns * SENSOR_FLOATS);
  pose.num_joints = nj;
  pose.num_sensors = ns;
  return pose;
}

function percentile(sorted, p) {
  if (!sorted.length) return NaN;
  return sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
}

// ---- the 3D body ------------------------------------------------------------------------------
const UP = new THREE.Vector3(0, 1, 0);
class Body {
  // skeleton: GET /api/actor/NAME/skeleton. colour: the bones' colour. options.target: a flat,
  // see-through green body (the calibration target), no sensors.
  constructor(scene, skeleton, colour, options) {
    this.options = options || {};
    this.group = new THREE.Group();
    scene.add(this.group);
    this.setSkeleton(skeleton, colour);
  }
  setSkeleton(skeleton, colour) {
    while (this.group.children.length) this.group.remove(this.group.children[0]);
    this.skeleton = skeleton;
    const target = this.options.target;
    const material = target
        ? new THREE.MeshLambertMaterial({color: TARGET, transparent: true, opacity: 0.75})
        : new THREE.MeshPhongMaterial({color: colour, shininess: 30});
    this.material = material;
    const joint = new THREE.SphereGeometry(0.035, 12, 8);
    const bone = new THREE.CylinderGeometry(0.028, 0.028, 1, 10, 1);
    this.jointMeshes = skeleton.joints.map(() => {
      const m = new THREE.Mesh(joint, material);
      this.group.add(m);
      return m;
    });
    // A bone from each joint to its parent, and from joints to their end sites.
    this.bones = [];
    skeleton.joints.forEach((j, i) => {
      if (j.parent >= 0) this.bones.push({from: j.parent, to: i, mesh: new THREE.Mesh(bone, material)});
    });
    this.endBones = skeleton.end_sites.map((e) => ({parent: e.parent,
      offset: new THREE.Vector3(...e.offset_m), mesh: new THREE.Mesh(bone, material)}));
    for (const b of this.bones.concat(this.endBones)) this.group.add(b.mesh);
    // Sensor sites on the body (green: tracking; red: missing) and each reading as small axes.
    this.sites = [];
    if (!target) {
      const marker = new THREE.SphereGeometry(0.05, 16, 12);
      for (const s of skeleton.sensor_sites) {
        const mesh = new THREE.Mesh(marker, new THREE.MeshBasicMaterial({color: GREEN}));
        const axes = new THREE.AxesHelper(0.2);
        axes.visible = false;
        this.group.add(mesh);
        this.group.add(axes);
        const o = s.offset;
        this.sites.push({site: s.site, joint: s.joint_index, mesh, axes, missing: false,
          offset: new THREE.Matrix4().compose(new THREE.Vector3(o[0], o[1], o[2]),
              new THREE.Quaternion(o[4], o[5], o[6], o[3]), new THREE.Vector3(1, 1, 1))});
      }
    }
    this.frames = skeleton.joints.map(() => new THREE.Matrix4());
    this.offset = new THREE.Vector3();  // added to every position (the calibration target)
  }
  // joints: Float32Array of x y z qw qx qy qz per joint (world). sensors: x y z qw qx qy qz validity.
  update(joints, sensors, missingMask) {
    const n = Math.min(this.skeleton.joints.length, Math.floor(joints.length / JOINT_FLOATS));
    const p = new THREE.Vector3(), q = new THREE.Quaternion(), one = new THREE.Vector3(1, 1, 1);
    for (let j = 0; j < n; ++j) {
      const k = j * JOINT_FLOATS;
      p.set(joints[k], joints[k + 1], joints[k + 2]).add(this.offset);
      q.set(joints[k + 4], joints[k + 5], joints[k + 6], joints[k + 3]);
      this.frames[j].compose(p, q, one);
      this.jointMeshes[j].position.copy(p);
    }
    const a = new THREE.Vector3(), b = new THREE.Vector3();
    const place = (mesh, from, to) => {
      const d = b.copy(to).sub(from);
      const len = d.length();
      mesh.visible = len > 1e-4;
      if (!mesh.visible) return;
      mesh.position.copy(from).addScaledVector(d, 0.5);
      mesh.scale.set(1, len, 1);
      mesh.quaternion.setFromUnitVectors(UP, d.divideScalar(len));
    };
    for (const bone of this.bones) {
      place(bone.mesh, this.jointMeshes[bone.from].position, this.jointMeshes[bone.to].position);
    }
    for (const e of this.endBones) {
      a.copy(e.offset).applyMatrix4(this.frames[e.parent]);
      place(e.mesh, this.jointMeshes[e.parent].position, a.clone());
    }
    const m = new THREE.Matrix4();
    this.sites.forEach((s, i) => {
      if (s.joint >= 0 && s.joint < n) {
        m.multiplyMatrices(this.frames[s.joint], s.offset);
        s.mesh.position.setFromMatrixPosition(m);
      }
      s.missing = ((missingMask >>> i) & 1) === 1;
      s.mesh.material.color.setHex(s.missing ? RED : GREEN);
      s.mesh.scale.setScalar(s.missing ? 1.5 : 1.0);
      const k = i * SENSOR_FLOATS;
      const valid = sensors && sensors.length >= k + SENSOR_FLOATS ? sensors[k + 7] : 0;
      s.axes.visible = (valid & 1) === 1;
      if (s.axes.visible) {
        s.axes.position.set(sensors[k], sensors[k + 1], sensors[k + 2]).add(this.offset);
        if (valid & 2) s.axes.quaternion.set(sensors[k + 4], sensors[k + 5], sensors[k + 6], sensors[k + 3]);
      }
    });
  }
  root() { return this.jointMeshes[0].position; }
  // The joint positions as drawn (world, after the scene's matrices were updated).
  renderedPositions() {
    const v = new THREE.Vector3();
    return this.jointMeshes.map((mesh) => { mesh.getWorldPosition(v); return [v.x, v.y, v.z]; });
  }
}

// ---- the scene --------------------------------------------------------------------------------
function makeScene(container) {
  const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(container.clientWidth || window.innerWidth, container.clientHeight || window.innerHeight);
  renderer.setClearColor(0x14171c);
  container.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(45, renderer.domElement.width / renderer.domElement.height, 0.05, 200);
  camera.position.set(0, 1.6, 4.5);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 0.9, 0);
  controls.update();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 0.9));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(3, 6, 4);
  scene.add(sun);
  const grid = new THREE.GridHelper(40, 80, 0x555d68, 0x2d333c);
  scene.add(grid);
  window.addEventListener('resize', () => {
    const w = container.clientWidth || window.innerWidth, h = container.clientHeight || window.innerHeight;
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  });
  return {renderer, scene, camera, controls, grid};
}

// One actor: its skeleton, its stream, its body and its overlay.
class ActorView {
  constructor(name, world, index, overlays) {
    this.name = name;
    this.world = world;
    this.index = index;
    this.pending = null;
    this.times = [];     // arrival times (ms) over the last 5 s, for poses/s
    this.state = P.actors[name] = {poses: 0, dropped: 0, server_missed: 0, rendered: new Map(),
      latency_ms: [], sites: [], last: null, connected: false, info: null, errors: []};
    this.overlay = document.createElement('div');
    this.overlay.className = 'overlay';
    this.overlay.style.top = (10 + index * 250) + 'px';
    overlays.appendChild(this.overlay);
  }
  async start() {
    await this.loadSkeleton();
    this.connect();
    this.refreshInfo();
    setInterval(() => this.refreshInfo(), 1000);
  }
  async loadSkeleton() {
    this.skeleton = await api('/api/actor/' + encodeURIComponent(this.name) + '/skeleton');
    if (this.body) this.body.setSkeleton(this.skeleton, BODY_COLOURS[this.index % BODY_COLOURS.length]);
    else this.body = new Body(this.world.scene, this.skeleton, BODY_COLOURS[this.index % BODY_COLOURS.length]);
    this.calibrated = this.skeleton.calibrated;
  }
  async refreshInfo() {
    try {
      this.state.info = await api('/api/actor/' + encodeURIComponent(this.name));
      if (this.state.info.calibrated !== this.calibrated) await this.loadSkeleton();
    } catch (e) { this.state.info = {error: e.message}; }
  }
  connect() {
    const source = new EventSource('/api/actor/' + encodeURIComponent(this.name) + '/stream');
    this.source = source;
    source.addEventListener('hello', () => { this.state.connected = true; });
    source.addEventListener('pose', (ev) => this.onPose(ev.data));
    source.onerror = () => { this.state.connected = false; };
  }
  onPose(data) {
    const nl = data.indexOf('\n');
    const pose = decodePose(nl < 0 ? data : data.slice(0, nl));
    const tail = nl < 0 ? [] : data.slice(nl + 1).split(' ').map(Number);
    const arrival = nowMs();
    P.poses++;
    const s = this.state;
    s.poses++;
    if (tail.length >= 2) s.dropped = tail[1];
    s.server_missed += pose.server_missed;
    if (P.clock && pose.capture_ns) {
      const here = arrival * 1e6 + P.clock.offset_ns;  // now, on the gateway's clock
      s.latency_ms.push({t: arrival, ms: (here - pose.capture_ns) / 1e6,
                         gateway_ms: (pose.gateway_ns - pose.capture_ns) / 1e6,
                         to_page_ms: tail.length >= 3 ? (here - tail[2]) / 1e6 : NaN});
    }
    while (s.latency_ms.length && s.latency_ms[0].t < arrival - 5000) s.latency_ms.shift();
    this.times.push(arrival);
    while (this.times.length && this.times[0] < arrival - 5000) this.times.shift();
    s.last = {sequence: pose.sequence, flags: pose.flags, missing: pose.missing,
              iterations: pose.iterations, position_error_m: pose.position_error_m};
    this.pending = pose;
  }
  // Applies the newest pose to the body; returns its sequence (or null when none came).
  apply() {
    const pose = this.pending;
    if (!pose || !this.body) return null;
    this.pending = null;
    this.body.update(pose.joints, pose.sensors, pose.missing);
    this.lastApplied = pose;
    return pose.sequence;
  }
  afterRender(sequence) {
    if (sequence === null) return;
    const s = this.state;
    s.rendered.set(sequence, this.body.renderedPositions());
    if (s.rendered.size > 4000) s.rendered.delete(s.rendered.keys().next().value);
    // Each site as drawn: the marker on the body and the sensor's reading (axes; null when the
    // reading had no valid position).
    s.sites = this.body.sites.map((x) => ({site: x.site, missing: x.missing,
                                           color: '#' + x.mesh.material.color.getHexString(),
                                           marker: x.mesh.position.toArray(),
                                           reading: x.axes.visible ? x.axes.position.toArray() : null}));
  }
  drawOverlay() {
    const s = this.state, info = s.info || {};
    const lat = s.latency_ms.map((x) => x.ms).sort((a, b) => a - b);
    s.p50_ms = percentile(lat, 0.5);
    s.p99_ms = percentile(lat, 0.99);
    const last = s.last;
    let solver = '—';
    if (last) {
      solver = last.flags & FLAG_PRIOR_ONLY ? '<span class="bad">prior only</span>'
          : last.flags & FLAG_RESTARTED ? '<span class="warn">restarted</span>'
          : last.flags & FLAG_COLD_START ? '<span class="warn">cold start</span>'
          : (last.flags & FLAG_CONVERGED ? '<span class="ok">tracking</span>' : 'not converged');
      solver += ' · ' + last.iterations + ' it · ' + (1000 * last.position_error_m).toFixed(1) + ' mm';
    }
    const missing = last ? SITES.filter((_, i) => (last.missing >>> i) & 1) : [];
    const esc = (t) => String(t).replace(/[&<>"]/g, (c) => ({'&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;'}[c]));
    const row = (k, v) => '<div class="row"><span class="dim">' + k + '</span><span>' + v + '</span></div>';
    this.overlay.innerHTML = '<h2>' + esc(this.name) + ' <span class="pill ' + (s.connected ? 'ok' : 'bad') + '">' +
        (s.connected ? 'live' : 'connecting') + '</span></h2>' +
        row('poses/s', (this.times.length / 5).toFixed(1)) +
        row('latency p50 / p99', isNaN(s.p50_ms) ? '—' : s.p50_ms.toFixed(1) + ' / ' + s.p99_ms.toFixed(1) + ' ms') +
        row('missing sites', missing.length ? '<span class="bad">' + missing.join(', ') + '</span>' : '<span class="ok">none</span>') +
        row('solver', solver) +
        row('calibrated', info.calibrated ? '<span class="ok">yes</span>' : 'no (database skeleton)') +
        row('recording', info.recording_take ? '<span class="warn">● ' + esc(info.recording_take) + '</span>' : 'no take') +
        row('dropped here / server', s.dropped + ' / ' + s.server_missed) +
        row('publishers', info.publishers === undefined ? '—' : info.publishers) +
        (info.error ? row('error', '<span class="bad">' + esc(info.error) + '</span>') : '');
  }
}

// ---- the viewer page -------------------------------------------------------------------------
async function startViewer(opts) {
  const world = makeScene(opts.container);
  P.world = world;
  await measureClock();
  setInterval(measureClock, 10000);
  const views = opts.actors.map((name, i) => new ActorView(name, world, i, opts.overlays));
  P.views = views;
  await Promise.all(views.map((v) => v.start().catch((e) => { v.state.errors.push(e.message); })));
  const follow = document.getElementById('follow');
  const lastRoot = new THREE.Vector3();
  let haveRoot = false;
  let overlayAt = 0;
  const frame = () => {
    requestAnimationFrame(frame);
    const sequences = views.map((v) => v.apply());
    if (opts.beforeRender) opts.beforeRender(views);
    if (follow && follow.checked && views.length && views[0].lastApplied) {
      const centre = new THREE.Vector3();
      for (const v of views) centre.add(v.body.root());
      centre.divideScalar(views.length);
      centre.x += opts.cameraShiftX || 0;
      if (haveRoot) {
        const d = centre.clone().sub(lastRoot);
        d.y = 0;
        world.camera.position.add(d);
        world.controls.target.add(d);
      } else {
        world.controls.target.set(centre.x, 0.9, centre.z);
        world.camera.position.set(centre.x, 1.6, centre.z + 4.5);
      }
      lastRoot.copy(centre);
      haveRoot = true;
    }
    // The floor moves with the actors in whole metres, so that it is always under them.
    if (views.length && views[0].lastApplied) {
      const r = views[0].body.root();
      world.grid.position.set(Math.round(r.x), 0, Math.round(r.z));
    }
    world.controls.update();
    world.renderer.render(world.scene, world.camera);
    views.forEach((v, i) => v.afterRender(sequences[i]));
    // Where the first body is on screen (CSS pixels), for a test checking the picture.
    if (views.length && views[0].lastApplied) {
      const box = {x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity};
      const c = world.renderer.domElement, v = new THREE.Vector3();
      for (const mesh of views[0].body.jointMeshes) {
        mesh.getWorldPosition(v).project(world.camera);
        const x = (v.x + 1) / 2 * c.clientWidth, y = (1 - v.y) / 2 * c.clientHeight;
        box.x0 = Math.min(box.x0, x); box.x1 = Math.max(box.x1, x);
        box.y0 = Math.min(box.y0, y); box.y1 = Math.max(box.y1, y);
      }
      P.screenBox = box;
    }
    const now = nowMs();
    if (now - overlayAt > 250) {
      overlayAt = now;
      views.forEach((v) => v.drawOverlay());
    }
  };
  requestAnimationFrame(frame);
  return {world, views};
}

// ---- the calibration page --------------------------------------------------------------------
// Still for how long: the time since any valid sensor position moved more than 2.5 cm from where
// it was when the stretch began (the server's own hold detector decides; this guides).
// Without sensor readings in the stream, the joints stand in for them.
class Stillness {
  constructor() { this.ref = null; this.since = 0; }
  update(pose, t) {
    const pos = [];
    if (pose.num_sensors > 0) {
      for (let i = 0; i < pose.num_sensors; ++i) {
        const k = i * SENSOR_FLOATS;
        pos.push((pose.sensors[k + 7] & 1) ? [pose.sensors[k], pose.sensors[k + 1], pose.sensors[k + 2]] : null);
      }
    } else {
      for (let j = 0; j < pose.num_joints; ++j) {
        const k = j * JOINT_FLOATS;
        pos.push([pose.joints[k], pose.joints[k + 1], pose.joints[k + 2]]);
      }
    }
    const n = pos.length;
    let moved = !this.ref;
    if (this.ref) {
      for (let i = 0; i < n; ++i) {
        if (!pos[i] || !this.ref[i]) continue;
        const d = Math.hypot(pos[i][0] - this.ref[i][0], pos[i][1] - this.ref[i][1], pos[i][2] - this.ref[i][2]);
        if (d > 0.025) moved = true;
      }
    }
    if (moved) { this.ref = pos; this.since = t; }
    return (t - this.since) / 1000;
  }
}

async function startCalibration(opts) {
  const name = opts.actor;
  const C = P.calibration = {state: 'loading', actor: name, pose: -1, round: 0, rounds: 1,
                             holds: [], outcome: null, message: '', still_s: 0, session: null,
                             log: []};  // log: every capture attempt {pose, round, ok | error}
  let target = null;
  let targetJoints = null, targetRoot = [0, 0, 0];
  const stillness = new Stillness();
  const viewer = await startViewer({actors: [name], container: opts.container, overlays: opts.overlays,
    cameraShiftX: 0.45,  // both figures in the part of the screen the panel leaves free
    beforeRender: (views) => {
      const live = views[0];
      if (live.lastApplied && C.state === 'capturing') C.still_s = stillness.update(live.lastApplied, nowMs());
      if (target) target.group.visible = C.state === 'capturing' && targetJoints !== null;
      if (target && targetJoints && live.lastApplied) {
        // The target stands beside the live avatar, 1.1 m to its left on the screen (the panel
        // covers the right).
        const r = live.body.root();
        target.offset.set(r.x - 1.1 - targetRoot[0], 0, r.z - targetRoot[2]);
        target.update(targetJoints, null, 0);
      }
    }});
  const el = (id) => document.getElementById(id);
  const esc = (t) => String(t).replace(/[&<>"]/g, (c) => ({'&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;'}[c]));
  const setTarget = (pose) => {
    if (!pose || !pose.joints) return;
    targetJoints = new Float32Array(pose.joints.flat());
    targetRoot = pose.joints[0];
  };
  const render = () => {
    el('state').textContent = C.state + (C.message ? ': ' + C.message : '');
    el('state').className = C.state === 'failed' ? 'bad' : (C.state === 'applied' ? 'ok' : '');
    const list = el('poses');
    list.replaceChildren();
    (C.poses || []).forEach((p, i) => {
      const li = document.createElement('li');
      const hold = C.holds.filter((h) => h.pose === i);
      li.className = i === C.pose && C.state === 'capturing' ? 'current' : '';
      li.textContent = (i + 1) + '. ' + p.name + (hold.length ? '  ✓ ' + hold.map((h) => h.hold_s.toFixed(2) + ' s').join(', ') : '');
      list.appendChild(li);
    });
    const current = C.poses && C.pose >= 0 ? C.poses[C.pose] : null;
    el('current').innerHTML = current && C.state === 'capturing'
        ? '<b class="target">' + esc(current.name) + '</b> (round ' + (C.round + 1) + ' of ' + C.rounds + '): ' +
          esc(current.instructions) + '<br>still for <b>' + C.still_s.toFixed(1) + ' s</b> (the server needs about 1 s)' +
          (C.attempt > 1 ? '<br><span class="warn">attempt ' + C.attempt + ': ' + esc(C.lastError) + '</span>' : '')
        : '';
    el('start').disabled = C.state === 'capturing' || C.state === 'solving' || C.state === 'starting';
    el('cancel').disabled = !C.session || C.state === 'applied' || C.state === 'discarded';
    el('apply').disabled = C.state !== 'result';
    el('discard').disabled = C.state !== 'result';
    el('result').innerHTML = C.outcome ? resultHtml(C.outcome) : '';
  };
  setInterval(render, 200);
  const resultHtml = (o) => {
    let h = '<p>' + (o.converged ? '<span class="ok">converged</span>' : '<span class="bad">did not converge</span>') +
        ' in ' + o.iterations + ' iterations; rms ' + o.rms_position_mm.toFixed(2) + ' mm, ' +
        o.rms_orientation_deg.toFixed(3) + '°' + (o.applied ? ' — <b class="ok">applied</b>' : '') + '</p>';
    h += '<table class="result"><tr><th>bone</th><th>length</th><th>σ</th><th>model mean</th></tr>';
    for (const b of o.bones) {
      h += '<tr><td>' + esc(b.bone) + '</td><td>' + (100 * b.length_m).toFixed(1) + ' cm</td><td>± ' +
           (100 * b.sd_m).toFixed(1) + ' cm</td><td>' + (100 * b.model_mean_m).toFixed(1) + ' cm' +
           (b.observed ? '' : ' <span class="dim">[prior only]</span>') + '</td></tr>';
    }
    h += '</table><table class="result"><tr><th>sensor</th><th>on</th><th>offset</th><th>σ rot</th></tr>';
    for (const s of o.sensors) {
      const t = s.offset;
      h += '<tr><td>' + esc(s.site) + '</td><td>' + esc(s.joint) + '</td><td>(' +
           [t[0], t[1], t[2]].map((x) => (100 * x).toFixed(1)).join(', ') + ') cm</td><td>' +
           (s.rotation_sd_deg === undefined ? '—' : s.rotation_sd_deg.toFixed(2) + '°') + '</td></tr>';
    }
    h += '</table>';
    for (const w of o.warnings) h += '<p class="warn">warning: ' + esc(w) + '</p>';
    return h;
  };
  const post = (path) => api(path, {method: 'POST'});
  const qs = (o) => Object.entries(o).map(([k, v]) => k + '=' + encodeURIComponent(v)).join('&');
  async function run() {
    C.rounds = Number(el('rounds').value) || 1;
    C.holds = []; C.outcome = null; C.message = ''; C.state = 'starting';
    try {
      const s = await post('/api/actor/' + encodeURIComponent(name) + '/calibration/start');
      C.session = s.session;
      C.poses = s.poses;
      C.state = 'capturing';
      for (let k = 0; k < C.rounds * C.poses.length; ++k) {
        C.round = Math.floor(k / C.poses.length);
        C.pose = k % C.poses.length;
        setTarget(C.poses[C.pose]);
        stillness.ref = null;
        let held = null;
        // A hook for whoever stands in for the performer (the browser tests' simulated one).
        if (typeof window.posecastOnCapture === 'function') window.posecastOnCapture(C.pose, C.round);
        for (C.attempt = 1; C.attempt <= 3 && !held; ++C.attempt) {
          try {
            held = await post('/api/calibration/capture?' + qs({session: C.session, pose: C.pose, round: C.round, timeout_s: 20}));
            C.log.push({pose: C.pose, round: C.round, at: Date.now(), ok: held.hold_s});
          } catch (e) {
            C.log.push({pose: C.pose, round: C.round, at: Date.now(), error: e.message});
            if (e.status !== 409) throw e;
            C.lastError = e.message;
          }
        }
        if (!held) throw new Error(C.lastError);
        C.attempt = 1;
        C.holds.push(held);
      }
      C.state = 'solving';
      C.outcome = await post('/api/calibration/finish?' + qs({session: C.session, apply: 0}));
      C.state = 'result';
    } catch (e) {
      C.state = 'failed';
      C.message = e.message;
    }
  }
  // The green target pose: a body of its own on the actor's skeleton.
  el('start').onclick = async () => {
    if (!target) target = new Body(viewer.world.scene, viewer.views[0].skeleton, TARGET, {target: true});
    await run();
  };
  el('apply').onclick = async () => {
    try {
      C.state = 'solving';
      C.outcome = await post('/api/calibration/finish?' + qs({session: C.session, apply: 1}));
      C.state = C.outcome.applied ? 'applied' : 'result';
      await viewer.views[0].loadSkeleton();
    } catch (e) { C.state = 'failed'; C.message = e.message; }
  };
  const cancel = async (state) => {
    try { await post('/api/calibration/cancel?' + qs({session: C.session})); } catch (e) { C.message = e.message; }
    C.state = state;
  };
  el('discard').onclick = () => cancel('discarded');
  el('cancel').onclick = () => cancel('cancelled');
  C.state = 'idle';  // the buttons work from now on
  render();
}

window.posecast = {startViewer, startCalibration, decodePose, measureClock};
})();
