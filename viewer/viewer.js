// SPDX-License-Identifier: MIT
// The earshot viewer: the grid points of each sphere coloured blue (low) to red (high) by the frame's energy
// (normalised to the frame's maximum), the microphones, the estimate and tracks with short trails, one polar
// sector map per height layer, and a readout. Array frame: x forward, y left, z up (z is up on screen).
// The page's state is on window.earshot for tests.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const state = {
  config_loaded: false, frames_received: 0, last_frame: -1, last_t: 0, fps: 0, dropped_frames: 0,
  reddest_point: null, reddest_point_azimuth: null, reddest_point_elevation: null,
  sector_max: null, peak: null, estimate: null, tracks: [], errors: [], webgl: null, connected: false,
};
window.earshot = state;
window.addEventListener('error', (e) => state.errors.push(String(e.message)));

// Blue (low) .. green .. red (high), v in [0, 1].
const color_of = (v, c) => c.setHSL((1 - Math.min(Math.max(v, 0), 1)) * 2 / 3, 1, 0.5);
const css_color_of = (v) => `hsl(${Math.round((1 - Math.min(Math.max(v, 0), 1)) * 240)},100%,50%)`;
const deg = (r) => (r * 180) / Math.PI;
const decode = (b64) => { const s = atob(b64); const a = new Uint8Array(s.length); for (let i = 0; i < s.length; ++i) a[i] = s.charCodeAt(i); return a; };

const container = document.getElementById('scene');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
container.appendChild(renderer.domElement);
const gl = renderer.getContext();
state.webgl = gl ? gl.getParameter(gl.VERSION) : null;
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x111111);
const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 100);
camera.up.set(0, 0, 1);
camera.position.set(-4, -3, 3);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0, 0);
scene.add(new THREE.AxesHelper(0.3));
function resize() {
  const w = container.clientWidth, h = container.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

let config = null, spheres = [], colours = null, estimate_mesh = null;
const track_objects = new Map();  // id -> {mesh, line, trail: []}
const trail_length = 40;
const talk_colour = new THREE.Color(0x33ff66);  // tracks whose source is talking
const sector_canvases = [];
const tmp = new THREE.Color();

function build(cfg) {
  config = cfg;
  const g = cfg.grid, n = g.points_per_sphere;
  colours = new Float32Array(g.points.length * 3).fill(0.3);
  const select = document.getElementById('sphere');
  for (let s = 0; s < g.num_spheres; ++s) {
    const pos = new Float32Array(n * 3);
    for (let i = 0; i < n; ++i) for (let k = 0; k < 3; ++k) pos[i * 3 + k] = g.points[s * n + i][k];
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.BufferAttribute(pos, 3));
    geom.setAttribute('color', new THREE.BufferAttribute(colours.subarray(s * n * 3, (s + 1) * n * 3), 3));
    const pts = new THREE.Points(geom, new THREE.PointsMaterial({ size: 0.035 + 0.01 * s, vertexColors: true }));
    scene.add(pts);
    spheres.push(pts);
    const o = document.createElement('option');
    o.value = String(s);
    o.textContent = `${s} (r = ${g.radii_m[s]} m)`;
    select.appendChild(o);
  }
  select.addEventListener('change', () => spheres.forEach((p, s) => { p.visible = select.value === 'all' || select.value === String(s); }));
  const mic_geom = new THREE.SphereGeometry(0.02, 12, 8);
  const mic_mat = new THREE.MeshBasicMaterial({ color: 0xffffff });
  for (const m of cfg.mics) { const mesh = new THREE.Mesh(mic_geom, mic_mat); mesh.position.set(m[0], m[1], m[2]); scene.add(mesh); }
  estimate_mesh = new THREE.Mesh(new THREE.SphereGeometry(0.06, 16, 12), new THREE.MeshBasicMaterial({ color: 0xffff00, wireframe: true }));
  estimate_mesh.visible = false;
  scene.add(estimate_mesh);
  const holder = document.getElementById('sectors');
  for (let l = 0; l < cfg.sectors.num_layers; ++l) {
    const cap = document.createElement('div');
    cap.className = 'caption';
    cap.textContent = `sector map, height ${cfg.sectors.heights_m[l]} m`;
    const c = document.createElement('canvas');
    c.width = c.height = 200;
    holder.appendChild(cap);
    holder.appendChild(c);
    sector_canvases.push(c);
  }
  const R = Math.max(...g.radii_m);
  camera.position.set(-1.6 * R, -1.2 * R, 1.2 * R);
  camera.far = 20 * R;
  camera.updateProjectionMatrix();
  state.config_loaded = true;
}

function update_tracks(tracks) {
  const seen = new Set();
  for (const t of tracks) {
    seen.add(t.id);
    let o = track_objects.get(t.id);
    if (!o) {
      const hue = (t.id * 0.27) % 1;
      const mat = new THREE.MeshBasicMaterial({ color: new THREE.Color().setHSL(hue, 0.6, 0.7) });
      o = { mesh: new THREE.Mesh(new THREE.SphereGeometry(0.05, 12, 8), mat), trail: [], talking: false,
            base_colour: mat.color.clone(),
            line: new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color: mat.color })) };
      scene.add(o.mesh); scene.add(o.line);
      track_objects.set(t.id, o);
    }
    // A talking track (speech >= 0.5) is green and larger; the others keep their dim colour.
    const talking = (t.speech ?? 0) >= 0.5;
    if (o.talking !== talking) {
      o.talking = talking;
      o.mesh.material.color.copy(talking ? talk_colour : o.base_colour);
      o.mesh.scale.setScalar(talking ? 1.8 : 1.0);
    }
    o.mesh.position.set(t.x, t.y, t.z);
    o.trail.push(new THREE.Vector3(t.x, t.y, t.z));
    if (o.trail.length > trail_length) o.trail.shift();
    o.line.geometry.setFromPoints(o.trail);
  }
  state.talking_tracks = tracks.filter((t) => (t.speech ?? 0) >= 0.5).map((t) => t.id);  // drawn green (for tests)
  for (const [id, o] of track_objects) if (!seen.has(id)) { scene.remove(o.mesh); scene.remove(o.line); track_objects.delete(id); }
}

function draw_sectors(q) {
  const S = config.sectors.num_sectors, F = config.sectors.num_fields, L = config.sectors.num_layers;
  let max = 0, best = null;
  const per_layer = [];
  for (let l = 0; l < L; ++l) {
    let lb = { layer: l, sector: 0, field: 0, value: -1 };
    for (let s = 0; s < S; ++s) for (let f = 0; f < F; ++f) {
      const v = q[(l * S + s) * F + f];
      if (v > lb.value) lb = { layer: l, sector: s, field: f, value: v };
    }
    per_layer.push(lb);
    if (!best || lb.value > best.value) best = lb;
    max = Math.max(max, lb.value);
  }
  for (let l = 0; l < L; ++l) {
    const c = sector_canvases[l], ctx = c.getContext('2d'), cx = c.width / 2, cy = c.height / 2, R = c.width / 2 - 4;
    ctx.clearRect(0, 0, c.width, c.height);
    const step = (2 * Math.PI) / S;
    for (let s = 0; s < S; ++s) for (let f = 0; f < F; ++f) {
      const v = q[(l * S + s) * F + f] / Math.max(max, 1);
      // Sector s is centred on azimuth s * step, counter-clockwise; azimuth 0 (x, forward) points up.
      const a0 = -Math.PI / 2 - (s + 0.5) * step, a1 = a0 + step;
      ctx.beginPath();
      ctx.arc(cx, cy, (R * (f + 1)) / F, a0, a1);
      ctx.arc(cx, cy, (R * f) / F, a1, a0, true);
      ctx.closePath();
      ctx.fillStyle = css_color_of(v);
      ctx.fill();
    }
    ctx.strokeStyle = '#fff';
    ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx, cy - R); ctx.stroke();
  }
  const centre = (s) => { let a = (s * 360) / S; if (a > 180) a -= 360; return a; };
  state.sector_max = { ...best, azimuth: centre(best.sector), per_layer: per_layer.map((b) => ({ ...b, azimuth: centre(b.sector) })) };
}

const arrivals = [];
function on_frame(f) {
  const now = performance.now();
  if (state.last_frame >= 0 && f.frame > state.last_frame + 1) state.dropped_frames += f.frame - state.last_frame - 1;
  state.frames_received += 1;
  state.last_frame = f.frame;
  state.last_t = f.t;
  arrivals.push(now);
  while (arrivals.length > 1 && now - arrivals[0] > 2000) arrivals.shift();
  state.fps = arrivals.length > 1 ? ((arrivals.length - 1) * 1000) / (now - arrivals[0]) : 0;
  const q = decode(f.energies_q8);
  let best = 0;
  for (let i = 0; i < q.length; ++i) {
    const v = q[i] / 255;
    colours[i * 3] = color_of(v, tmp).r; colours[i * 3 + 1] = tmp.g; colours[i * 3 + 2] = tmp.b;
    if (q[i] > q[best]) best = i;
  }
  for (const p of spheres) p.geometry.attributes.color.needsUpdate = true;
  const p = config.grid.points[best];
  const az = deg(Math.atan2(p[1], p[0])), el = deg(Math.atan2(p[2], Math.hypot(p[0], p[1])));
  state.reddest_point = { index: best, sphere: Math.floor(best / config.grid.points_per_sphere), azimuth: az, elevation: el };
  state.reddest_point_azimuth = az;
  state.reddest_point_elevation = el;
  state.peak = f.peak; state.estimate = f.estimate; state.tracks = f.tracks;
  if (f.estimate) { estimate_mesh.visible = true; estimate_mesh.position.set(f.estimate.x, f.estimate.y, f.estimate.z); }
  update_tracks(f.tracks || []);
  draw_sectors(decode(f.sectors_q8));
  const e = f.estimate;
  document.getElementById('readout').textContent =
    `frame ${f.frame}  t ${f.t.toFixed(2)} s  ${f.active ? 'ACTIVE' : 'silent'}\n` +
    `rate ${state.fps.toFixed(1)} frames/s  dropped ${state.dropped_frames}\n` +
    `peak  az ${f.peak.azimuth.toFixed(1)} el ${f.peak.elevation.toFixed(1)} d ${f.peak.distance.toFixed(2)} m\n` +
    (e ? `est.  az ${e.azimuth.toFixed(1)} el ${e.elevation.toFixed(1)} d ${e.distance.toFixed(2)} m\n` : 'est.  (averaging)\n') +
    `tracks ${(f.tracks || []).length}` +
    (f.tracks || []).map((t) => `\n  #${t.id} az ${t.azimuth.toFixed(0)} ` +
      `${(t.speech ?? 0) >= 0.5 ? 'TALKING ' : ''}speech ${(t.speech ?? 0).toFixed(2)}`).join('');
}

async function start() {
  const r = await fetch('/config');
  build(await r.json());
  const es = new EventSource('/events');
  es.onopen = () => { state.connected = true; };
  es.onerror = () => { state.connected = false; };
  es.onmessage = (m) => { try { on_frame(JSON.parse(m.data)); } catch (err) { state.errors.push(String(err)); } };
}
start().catch((err) => state.errors.push(String(err)));

renderer.setAnimationLoop(() => { controls.update(); renderer.render(scene, camera); });
