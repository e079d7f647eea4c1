// wormenv viewer: worms as tubes in three.js, a time slider and a T_c(t) strip.
// Everything it needs is inside the page: the data as gzip + base64 blocks that the browser's
// own fetch(data:) and DecompressionStream decode, three.js through the import map.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const t0 = performance.now();
const meta = JSON.parse(document.getElementById('meta').textContent);
const N = meta.n_worms, NV = meta.n_vertices, F = meta.n_frames;
const S = meta.radial_segments;            // vertices around a tube
const RINGS = NV + 2;                      // one collapsed ring beyond each end: the caps
const PER_FRAME = N * NV * 3;

function fromBase64(text) {
  if (Uint8Array.fromBase64) return Uint8Array.fromBase64(text);
  const bin = atob(text), out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

async function decodeBlock(id) {   // base64 -> gzip -> bytes, all inside this page's process
  const text = document.getElementById(id).textContent.trim();
  if (!text) return null;
  const stream = new Blob([fromBase64(text)]).stream().pipeThrough(new DecompressionStream('gzip'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function showError(message) {
  const div = document.createElement('div');
  div.id = 'error';
  div.textContent = 'wormenv viewer: ' + message;
  document.getElementById('app').prepend(div);
}

// --- positions: uint16 on a grid, differenced along time, zigzag-coded, bytes split in two
// planes (low bytes, then high bytes: mostly zeros) before gzip ---------------------------
function decodePositions(bytes) {
  const M = F * PER_FRAME, q = new Uint16Array(M);
  for (let k = 0; k < M; k++) {
    const v = bytes[k] | (bytes[M + k] << 8);
    const d = (v >>> 1) ^ -(v & 1);                       // zigzag back to a signed step
    q[k] = (k < PER_FRAME ? 0 : q[k - PER_FRAME]) + d;    // a Uint16Array wraps exactly
  }
  return q;
}

function framePositions(q, f, out) {
  const lo = meta.quant.lo, step = meta.quant.step, a = f * PER_FRAME;
  for (let k = 0; k < PER_FRAME; k += 3) {
    out[k] = lo[0] + step[0] * q[a + k];
    out[k + 1] = lo[1] + step[1] * q[a + k + 1];
    out[k + 2] = lo[2] + step[2] * q[a + k + 2];
  }
  return out;
}

// --- tubes: one merged mesh, rings moved along a projected (parallel-transport-like) frame --
class Tubes {
  constructor(worms, radius, material) {
    this.worms = worms;
    this.radius = radius;
    const nv = worms.length * RINGS * S;
    this.position = new Float32Array(nv * 3);
    this.normal = new Float32Array(nv * 3);
    this.colour = new Float32Array(nv * 3);
    this.albedo = new Float32Array(nv * 3);
    this.lit = material.type === 'MeshBasicMaterial' && material.vertexColors;
    const index = new Uint32Array(worms.length * (RINGS - 1) * S * 6);
    let m = 0;
    for (let w = 0; w < worms.length; w++) {
      const base = w * RINGS * S;
      for (let k = 0; k < RINGS - 1; k++) {
        for (let j = 0; j < S; j++) {
          const a = base + k * S + j, b = base + k * S + (j + 1) % S;
          const c = a + S, d = b + S;
          index[m++] = a; index[m++] = b; index[m++] = c;
          index[m++] = b; index[m++] = d; index[m++] = c;
        }
      }
    }
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(this.position, 3).setUsage(THREE.DynamicDrawUsage));
    g.setAttribute('color', new THREE.BufferAttribute(this.colour, 3).setUsage(THREE.DynamicDrawUsage));
    g.setIndex(new THREE.BufferAttribute(index, 1));
    this.geometry = g;
    this.mesh = new THREE.Mesh(g, material);
    this.mesh.frustumCulled = false;
    this.cos = new Float32Array(S); this.sin = new Float32Array(S);
    for (let j = 0; j < S; j++) { this.cos[j] = Math.cos(2 * Math.PI * j / S); this.sin[j] = Math.sin(2 * Math.PI * j / S); }
    this.tangent = new Float32Array(NV * 3);
  }

  update(x) {
    const P = this.position, Nn = this.normal, T = this.tangent, r = this.radius;
    for (let wi = 0; wi < this.worms.length; wi++) {
      const src = this.worms[wi] * NV * 3;
      for (let k = 0; k < NV; k++) {           // tangents: central differences
        const a = src + 3 * Math.max(k - 1, 0), b = src + 3 * Math.min(k + 1, NV - 1);
        let tx = x[b] - x[a], ty = x[b + 1] - x[a + 1], tz = x[b + 2] - x[a + 2];
        const l = Math.hypot(tx, ty, tz) || 1;
        T[3 * k] = tx / l; T[3 * k + 1] = ty / l; T[3 * k + 2] = tz / l;
      }
      // first normal: perpendicular to the first tangent, away from its largest component
      let nx = 0, ny = 0, nz = 1;
      if (Math.abs(T[2]) > 0.9) { nx = 1; nz = 0; }
      let out = wi * RINGS * S * 3;
      for (let ring = 0; ring < RINGS; ring++) {
        const k = Math.min(Math.max(ring - 1, 0), NV - 1);
        const tx = T[3 * k], ty = T[3 * k + 1], tz = T[3 * k + 2];
        const d = nx * tx + ny * ty + nz * tz;   // project the last normal: no twist build-up
        nx -= d * tx; ny -= d * ty; nz -= d * tz;
        const l = Math.hypot(nx, ny, nz) || 1;
        nx /= l; ny /= l; nz /= l;
        const bx = ty * nz - tz * ny, by = tz * nx - tx * nz, bz = tx * ny - ty * nx;
        const p = src + 3 * k;
        const cap = ring === 0 ? -1 : ring === RINGS - 1 ? 1 : 0;
        const cx = x[p] + cap * 0.8 * r * tx, cy = x[p + 1] + cap * 0.8 * r * ty, cz = x[p + 2] + cap * 0.8 * r * tz;
        const rr = cap ? 0 : r;
        for (let j = 0; j < S; j++) {
          const ux = this.cos[j] * nx + this.sin[j] * bx;
          const uy = this.cos[j] * ny + this.sin[j] * by;
          const uz = this.cos[j] * nz + this.sin[j] * bz;
          P[out] = cx + rr * ux; P[out + 1] = cy + rr * uy; P[out + 2] = cz + rr * uz;
          if (cap) { Nn[out] = cap * tx; Nn[out + 1] = cap * ty; Nn[out + 2] = cap * tz; }
          else { Nn[out] = ux; Nn[out + 1] = uy; Nn[out + 2] = uz; }
          out += 3;
        }
      }
    }
    this.geometry.attributes.position.needsUpdate = true;
    if (this.lit) this.light();
  }

  // Lighting baked into the vertex colours (Gouraud): a sky light and a sun fixed in the
  // world. It leaves the fragment shader nothing to do, which is what software GL needs.
  light() {
    const A = this.albedo, Nn = this.normal, C = this.colour;
    const lx = -0.30, ly = -0.45, lz = 0.84;
    for (let v = 0; v < C.length; v += 3) {
      const nz = Nn[v + 2];
      const shade = 0.42 + 0.16 * nz + 0.62 * Math.max(0, Nn[v] * lx + Nn[v + 1] * ly + nz * lz);
      C[v] = A[v] * shade; C[v + 1] = A[v + 1] * shade; C[v + 2] = A[v + 2] * shade;
    }
    this.geometry.attributes.color.needsUpdate = true;
  }

  // colourOf(worm, vertex) -> [r, g, b] for each ring (caps take their end vertex's colour)
  paint(colourOf) {
    const C = this.lit ? this.albedo : this.colour;
    let out = 0;
    for (let wi = 0; wi < this.worms.length; wi++) {
      for (let ring = 0; ring < RINGS; ring++) {
        const k = Math.min(Math.max(ring - 1, 0), NV - 1);
        const c = colourOf(this.worms[wi], k);
        for (let j = 0; j < S; j++) { C[out++] = c[0]; C[out++] = c[1]; C[out++] = c[2]; }
      }
    }
    if (this.lit) this.light(); else this.geometry.attributes.color.needsUpdate = true;
  }
}

// --- colours -------------------------------------------------------------------------------
const DEGREE_COLOURS = [[0.80, 0.82, 0.86], [0.99, 0.76, 0.22], [0.95, 0.47, 0.10],
                        [0.80, 0.16, 0.20], [0.45, 0.05, 0.38]];
const KNOT_COLOURS = [[0.78, 0.80, 0.84], [0.85, 0.10, 0.45]];
const HEAD = 0.45;
const toLinear = (c) => { const k = new THREE.Color().setRGB(c[0], c[1], c[2], THREE.SRGBColorSpace); return [k.r, k.g, k.b]; };
const PALETTE = meta.colours.map(toLinear);
const DEGREE_LINEAR = DEGREE_COLOURS.map(toLinear), KNOT_LINEAR = KNOT_COLOURS.map(toLinear);   // heads darker, so that the direction of crawling reads at a glance

function makeColourer(mode, degree, knot, f) {
  const a = f * N * NV;
  return (w, k) => {
    let c;
    if (mode === 'degree' && degree) c = DEGREE_LINEAR[Math.min(degree[a + w * NV + k], 4)];
    else if (mode === 'knot' && knot) c = KNOT_LINEAR[knot[a + w * NV + k] ? 1 : 0];
    else c = PALETTE[w % PALETTE.length];
    return k === NV - 1 ? [c[0] * HEAD, c[1] * HEAD, c[2] * HEAD] : c;
  };
}

function drawLegend(mode) {
  const el = document.getElementById('legend');
  const agents = meta.agents.length ? `<div><span style="color:#e6c800">&#9711;</span> agent worm${meta.agents.length > 1 ? 's' : ''} ${meta.agents.join(', ')}</div>` : '';
  const chip = (c, label) => `<span style="display:inline-block;width:12px;height:12px;margin:0 3px 0 8px;vertical-align:-2px;background:rgb(${c.map(v => Math.round(255 * v)).join(',')})"></span>${label}`;
  let body = '';
  if (mode === 'degree') body = 'contact degree' + DEGREE_COLOURS.map((c, i) => chip(c, i === 4 ? '4+' : String(i))).join('');
  else if (mode === 'knot') body = meta.has_knot ? 'knotted' + chip(KNOT_COLOURS[0], 'no') + chip(KNOT_COLOURS[1], 'yes') : 'no knot data in this file';
  else body = `${N} worms, dark end = head`;
  el.innerHTML = `<div>${body}</div>${agents}`;
}

// --- T_c(t) strip --------------------------------------------------------------------------
class Strip {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.cursor = document.getElementById('cursor');
    this.pad = { l: 44, r: 12, t: 8, b: 20 };
    this.resize();
  }
  resize() {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    this.canvas.width = Math.round(w * dpr); this.canvas.height = Math.round(h * dpr);
    this.ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.w = w; this.h = h;
    const tc = meta.tc.value;
    this.top = Math.max(2.5, ...tc) * 1.08;
    this.drawn = false;
  }
  x(t) { const t0 = meta.times[0], t1 = meta.times[F - 1] || 1; return this.pad.l + (this.w - this.pad.l - this.pad.r) * (t1 > t0 ? (t - t0) / (t1 - t0) : 0); }
  y(v) { return this.h - this.pad.b - (this.h - this.pad.t - this.pad.b) * v / this.top; }
  timeAt(px) { const t0 = meta.times[0], t1 = meta.times[F - 1]; return t0 + (t1 - t0) * (px - this.pad.l) / (this.w - this.pad.l - this.pad.r); }
  drawStatic() {
    const c = this.ctx;
    c.clearRect(0, 0, this.w, this.h);
    c.strokeStyle = '#999'; c.lineWidth = 1; c.setLineDash([4, 3]);
    c.beginPath(); c.moveTo(this.pad.l, this.y(2)); c.lineTo(this.w - this.pad.r, this.y(2)); c.stroke();
    c.setLineDash([]);
    c.fillStyle = '#555'; c.font = '11px system-ui, sans-serif';
    c.fillText('T_c(t)', 6, this.h - this.pad.b); c.fillText('T* = 2', 6, this.y(2) + 4);
    c.fillText(this.top.toFixed(1), 6, this.pad.t + 8);
    c.fillText(`${meta.times[0].toPrecision(3)} s`, this.pad.l, this.h - 5);
    const end = `${meta.times[F - 1].toPrecision(3)} s`;
    c.fillText(end, this.w - this.pad.r - c.measureText(end).width, this.h - 5);
    c.strokeStyle = '#6a3d9a'; c.lineWidth = 1.5; c.beginPath();
    meta.tc.frame.forEach((f, i) => { const px = this.x(meta.times[f]), py = this.y(meta.tc.value[i]); i ? c.lineTo(px, py) : c.moveTo(px, py); });
    c.stroke();
    this.drawn = true;
  }
  draw(f) {   // the curve is drawn once; the cursor is a positioned element, cheap to move
    if (!this.drawn) this.drawStatic();
    this.cursor.style.transform = `translateX(${this.x(meta.times[f]).toFixed(1)}px)`;
  }
}

function tcAt(f) {   // T_c at frame f: the stored value at or before it
  const fr = meta.tc.frame;
  let lo = 0, hi = fr.length - 1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (fr[mid] <= f) lo = mid; else hi = mid - 1; }
  return meta.tc.value[lo];
}

// --- the app -------------------------------------------------------------------------------
async function main() {
  const timings = { script: t0 };
  const [qBytes, degree, knot] = await Promise.all(['positions', 'degree', 'knot'].map(decodeBlock));
  timings.unzipped = performance.now();
  const q = decodePositions(qBytes);
  timings.decoded = performance.now();
  const x = new Float32Array(PER_FRAME);

  const host = document.getElementById('scene');
  const query = new URLSearchParams(window.location.search);
  meta.adaptive = query.get('adaptive') !== '0';
  const antialias = query.has('aa') ? query.get('aa') === '1' : meta.antialias;
  const renderer = new THREE.WebGLRenderer({ antialias, powerPreference: 'high-performance' });
  let pixelRatio = Math.min(window.devicePixelRatio || 1, 2) * Number(query.get('scale') || 1);
  renderer.setPixelRatio(pixelRatio);
  renderer.setClearColor(0xf4f4f2);
  host.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(40, 1, 0.1, 10000);
  camera.up.set(0, 0, 1);
  const R = meta.view_radius;
  camera.position.set(meta.centre[0], meta.centre[1] - 1.75 * R, meta.centre[2] + 2.1 * R);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(meta.centre[0], meta.centre[1], meta.centre[2]);
  controls.update();

  if (meta.dish_radius) {
    const floor = new THREE.Mesh(new THREE.CircleGeometry(meta.dish_radius, 96),
                                 new THREE.MeshBasicMaterial({ color: 0xe2dfd6 }));
    scene.add(floor);
    const ring = new THREE.EllipseCurve(0, 0, meta.dish_radius, meta.dish_radius).getPoints(128);
    scene.add(new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(ring.map(p => new THREE.Vector3(p.x, p.y, 0.01))),
                                 new THREE.LineBasicMaterial({ color: 0x888880 })));
  }
  const allWorms = Array.from({ length: N }, (_, i) => i);
  const tubes = new Tubes(allWorms, meta.radius, new THREE.MeshBasicMaterial({ vertexColors: true }));
  scene.add(tubes.mesh);
  let halo = null;
  if (meta.agents.length) {   // a translucent sleeve around the agent's worm(s)
    halo = new Tubes(meta.agents, meta.radius * 1.7, new THREE.MeshBasicMaterial(
      { color: 0xffe600, side: THREE.BackSide, transparent: true, opacity: 0.6, depthWrite: false }));
    scene.add(halo.mesh);
  }

  const slider = document.getElementById('slider');
  const label = document.getElementById('frame-label');
  const hud = document.getElementById('hud');
  const playButton = document.getElementById('play');
  const speedSelect = document.getElementById('speed');
  const colourSelect = document.getElementById('colour');
  const knotOption = colourSelect.querySelector('option[value=knot]');
  if (!knot) { knotOption.disabled = true; knotOption.textContent = 'knotted portion (none: write with --knots)'; }
  if (!degree) colourSelect.querySelector('option[value=degree]').disabled = true;
  slider.max = String(F - 1);
  const strip = new Strip(document.getElementById('strip'));

  const state = { frame: -1, mode: 'worm', playing: false, speed: 1, renders: 0, dirty: true,
                  paintedFor: null, acc: 0, last: null, renderTimes: [], adaptedAt: 0,
                  updateMs: 0, updates: 0, drawMs: 0 };

  function resize() {
    const w = host.clientWidth, h = host.clientHeight;
    renderer.setSize(w, h);
    camera.aspect = w / h; camera.updateProjectionMatrix();
    strip.resize(); strip.draw(Math.max(state.frame, 0));
    state.dirty = true;
  }

  function setFrame(f) {
    f = Math.min(Math.max(Math.round(f), 0), F - 1);
    if (f === state.frame) return;
    const started = performance.now();
    state.frame = f;
    framePositions(q, f, x);
    tubes.update(x);
    if (halo) halo.update(x);
    const key = state.mode === 'worm' ? 'worm' : state.mode + f;
    if (key !== state.paintedFor) { tubes.paint(makeColourer(state.mode, degree, knot, f)); state.paintedFor = key; }
    slider.value = String(f);
    label.textContent = `frame ${f + 1} / ${F}`;
    hud.textContent = `t = ${meta.times[f].toFixed(3)} s · T_c = ${tcAt(f).toFixed(2)} · frame ${f + 1} / ${F}`;
    strip.draw(f);
    state.dirty = true;
    state.updateMs += performance.now() - started; state.updates++;
  }

  function setColour(mode) {
    if (mode === 'knot' && !knot) mode = 'worm';
    if (mode === 'degree' && !degree) mode = 'worm';
    state.mode = mode; colourSelect.value = mode; state.paintedFor = null;
    const f = state.frame; state.frame = -1; setFrame(f);
    drawLegend(mode);
  }

  // Dynamic resolution: while playing, draw fewer pixels when frames come slower than AIM per
  // second (software GL is fill-bound); a paused view is drawn at full resolution again. AIM sits
  // above the 30 fps we promise because frame times scatter: aiming at 30 settles just under it.
  const fullRatio = pixelRatio, minRatio = 0.3 * fullRatio, AIM = 36, RELAX = 55;
  function adapt() {
    const t = state.renderTimes, n = t.length;
    if (n < 5 || t[n - 5] < state.adaptedAt) return;   // judge 4 frames drawn at this size
    const interval = (t[n - 1] - t[n - 5]) / 4;
    let next = pixelRatio;
    if (interval > 1000 / AIM && pixelRatio > minRatio) next = Math.max(minRatio, pixelRatio * Math.max(0.5, Math.sqrt(AIM * interval / 1000) ** -1));
    else if (interval < 1000 / RELAX && pixelRatio < fullRatio) next = Math.min(fullRatio, pixelRatio * 1.1);
    if (next !== pixelRatio) { pixelRatio = next; renderer.setPixelRatio(pixelRatio); renderer.setSize(host.clientWidth, host.clientHeight); state.adaptedAt = t[n - 1]; }
  }
  function sharpen() {
    if (pixelRatio !== fullRatio) { pixelRatio = fullRatio; renderer.setPixelRatio(pixelRatio); renderer.setSize(host.clientWidth, host.clientHeight); }
    state.dirty = true;
  }

  function play() { state.playing = true; state.last = null; playButton.innerHTML = '&#10073;&#10073; pause'; }
  function pause() { state.playing = false; sharpen(); playButton.innerHTML = '&#9654; play'; }
  playButton.addEventListener('click', () => (state.playing ? pause() : (state.frame >= F - 1 && setFrame(0), play())));
  slider.addEventListener('input', () => setFrame(Number(slider.value)));
  speedSelect.addEventListener('change', () => { state.speed = Number(speedSelect.value); });
  colourSelect.addEventListener('change', () => setColour(colourSelect.value));
  strip.canvas.addEventListener('click', (e) => {
    const t = strip.timeAt(e.offsetX);
    let f = 0; while (f < F - 1 && meta.times[f + 1] <= t) f++;
    setFrame(f);
  });
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'SELECT') return;
    if (e.target.tagName === 'INPUT' && e.code !== 'Space') return;   // the slider steps itself
    if (e.code === 'Space') { e.preventDefault(); state.playing ? pause() : play(); }
    if (e.code === 'ArrowRight') setFrame(state.frame + 1);
    if (e.code === 'ArrowLeft') setFrame(state.frame - 1);
  });
  controls.addEventListener('change', () => { state.dirty = true; });
  window.addEventListener('resize', resize);

  function tick(now) {
    if (state.playing) {
      if (state.last !== null) state.acc += (now - state.last) / 1000 * meta.fps * state.speed;
      state.last = now;
      const step = Math.floor(state.acc);
      if (step > 0) {
        state.acc -= step;
        if (state.frame + step >= F) { setFrame(F - 1); pause(); } else setFrame(state.frame + step);
      }
    }
    if (state.dirty) {
      const started = performance.now();
      renderer.render(scene, camera);
      state.drawMs += performance.now() - started;
      state.renders++; state.dirty = false;
      state.renderTimes.push(now);
      if (state.renderTimes.length > 600) state.renderTimes.shift();
      if (state.playing && meta.adaptive) adapt();
    }
    requestAnimationFrame(tick);
  }

  resize();
  setColour(meta.initial_colour || 'worm');
  setFrame(0);
  renderer.render(scene, camera); state.renders++; state.dirty = false;
  timings.first_frame = performance.now();
  requestAnimationFrame(tick);

  const gl = renderer.getContext();
  window.wormviewer = {
    ready: true,
    loadMs: performance.now(),            // since navigation start: parse, decode, first frame
    timings,                              // ms since navigation start, by stage
    nFrames: F, nWorms: N,
    get frame() { return state.frame; },
    get playing() { return state.playing; },
    get renders() { return state.renders; },
    get colour() { return state.mode; },
    get pixelRatio() { return pixelRatio; },
    setFrame(f) { setFrame(f); renderer.render(scene, camera); state.renders++; state.dirty = false; return state.frame; },
    play, pause, setColour,
    // the decoded positions of frame f, (N * n * 3) mm, as the tubes are built from them
    positions(f) { return Array.from(framePositions(q, f, new Float32Array(PER_FRAME))); },
    agents: meta.agents,
    setSpeed(s) { state.speed = s; speedSelect.value = String(s); },
    // [r, g, b, a] of the scene at CSS pixels [[x, y], ...] from the top left
    pixels(points) {
      renderer.render(scene, camera);     // read in the same task as the draw: no preserved buffer
      const dpr = renderer.getPixelRatio(), out = new Uint8Array(4);
      return points.map(([px, py]) => {
        gl.readPixels(Math.round(px * dpr), Math.round(gl.drawingBufferHeight - 1 - py * dpr), 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, out);
        return Array.from(out);
      });
    },
    pixel(px, py) { return this.pixels([[px, py]])[0]; },
    // play for ms milliseconds and count the distinct frames shown
    async measureFps(ms, speed = 8) {
      setFrame(0); this.setSpeed(speed); const startRenders = state.renders, startFrame = state.frame;
      state.updateMs = 0; state.updates = 0; state.drawMs = 0;
      const start = performance.now(); play();
      await new Promise(res => setTimeout(res, ms));
      const seconds = (performance.now() - start) / 1000, renders = state.renders - startRenders;
      const ratio = pixelRatio;
      pause();
      return { fps: renders / seconds, frames_advanced: state.frame - startFrame, seconds,
               pixel_ratio: ratio, full_pixel_ratio: fullRatio,
               update_ms: state.updateMs / Math.max(state.updates, 1),   // new frame: tubes, colours, strip, text
               draw_ms: state.drawMs / Math.max(renders, 1),            // renderer.render (GL calls issued)
               width_px: Math.round(host.clientWidth * ratio), height_px: Math.round(host.clientHeight * ratio) };
    },
  };
  document.title = meta.title;
}

main().catch((err) => { showError(err && err.stack ? err.stack : String(err)); throw err; });
