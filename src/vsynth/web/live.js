// vsynth live page: the speaker drawn from the AAM in the browser (a software renderer on a 2-D
// canvas that does what src/vsynth/aam/render.py's Renderer does: decode the AAM vector, build the
// shape and texture, warp the texture piecewise-affinely onto the mesh, feather the mask and blend
// over the speaker background), fed by the /v1/live WebSocket, drawn at the display's rate against
// the audio clock (Web Audio's), with latency and audio-video offset measured in the page.
"use strict";

const f32 = Math.fround;

function decode(b64, Type) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Type(bytes.buffer);
}

class FaceRenderer {
  constructor(face, backgroundImage, canvas) {
    this.f = face;
    this.ctx = canvas.getContext("2d", { willReadFrequently: true });
    canvas.width = face.width;
    canvas.height = face.height;
    this.ctx.drawImage(backgroundImage, 0, 0);
    this.background = this.ctx.getImageData(0, 0, face.width, face.height);
    this.image = this.ctx.createImageData(face.width, face.height);
    this.cm = decode(face.combined_mean, Float64Array);
    this.cmodes = decode(face.combined_modes, Float64Array);
    this.meanShape = decode(face.mean_shape, Float64Array);
    this.shapeModes = decode(face.shape_modes, Float64Array);
    this.margin = decode(face.margin, Float64Array);
    this.tris = decode(face.triangles, Int32Array);
    this.refV = decode(face.ref_vertices, Float64Array);
    this.texMean = decode(face.texture_mean, Float32Array);
    this.texModes = decode(face.texture_modes, Float32Array);
    this.rows = decode(face.pixel_rows, Int32Array);
    this.cols = decode(face.pixel_cols, Int32Array);
    this.base = decode(face.base, Float32Array);
    this.ref = new Float32Array(this.base.length);
    this.tex = new Float32Array(face.num_pixels * face.channels);
    let cx = 0, cy = 0;
    for (let i = 0; i < 34; i++) { cx += this.meanShape[2 * i]; cy += this.meanShape[2 * i + 1]; }
    this.centre = [cx / 34, cy / 34];
    const k = face.feather > 0 ? 2 * Math.round(face.feather) + 1 : 0;
    this.k = k;
    this.reach = k + Math.ceil(4 * face.feather / 2) + 2;
    // cv2.GaussianBlur's kernel for sigma = feather / 2, ksize from sigma (float images: 8 sigma + 1, odd)
    const sigma = face.feather / 2;
    const ksize = (Math.round(sigma * 8 + 1)) | 1;
    const g = new Float64Array(ksize);
    let sum = 0;
    for (let i = 0; i < ksize; i++) { const x = i - (ksize - 1) / 2; g[i] = Math.exp(-(x * x) / (2 * sigma * sigma)); sum += g[i]; }
    this.gauss = Float32Array.from(g, (v) => v / sum);
    this.drawn = 0;
  }

  // AAM vector -> (shape (34 x 2) in the image, texture (P x C) colour-corrected)
  model(c) {
    const f = this.f, ns = f.num_shape, nt = f.num_texture, n = ns + nt;
    const x = new Float64Array(n);
    for (let j = 0; j < n; j++) x[j] = this.cm[j];
    for (let i = 0; i < f.dim; i++) {
      const ci = c[i];
      if (ci === 0) continue;
      const row = i * n;
      for (let j = 0; j < n; j++) x[j] += ci * this.cmodes[row + j];
    }
    const local = new Float64Array(68);
    for (let j = 0; j < 68; j++) local[j] = this.meanShape[j];
    for (let m = 0; m < ns; m++) {
      const p = x[m] / f.shape_weight;
      const row = m * 68;
      for (let j = 0; j < 68; j++) local[j] += p * this.shapeModes[row + j];
    }
    const [a, b, tx, ty] = f.pose;
    const shape = new Float64Array(68);
    for (let i = 0; i < 34; i++) {
      const lx = local[2 * i] - this.centre[0], ly = local[2 * i + 1] - this.centre[1];
      shape[2 * i] = this.centre[0] + (1 + a) * lx - b * ly + tx;
      shape[2 * i + 1] = this.centre[1] + b * lx + (1 + a) * ly + ty;
    }
    // texture = mean + b_a @ modes (float32), then the background's gain and offset per channel
    const len = this.tex.length, tex = this.tex;
    tex.set(this.texMean);
    for (let m = 0; m < nt; m++) {
      const bm = f32(x[ns + m]);
      if (bm === 0) continue;
      const row = m * len;
      for (let j = 0; j < len; j++) tex[j] = f32(tex[j] + f32(bm * this.texModes[row + j]));
    }
    const C = f.channels;
    for (let j = 0; j < len; j++) tex[j] = f32(f32(tex[j] * f.gain[j % C]) + f.offset[j % C]);
    return shape;
  }

  // Paints AAM vector c over the background into the canvas.
  draw(c) {
    const f = this.f, W = f.width, H = f.height, C = f.channels;
    const shape = this.model(c);
    const V = f.num_vertices;
    const verts = new Float64Array(2 * V);
    for (let v = 0; v < V; v++) {
      let vx = 0, vy = 0;
      for (let i = 0; i < 34; i++) { const w = this.margin[v * 34 + i]; vx += w * shape[2 * i]; vy += w * shape[2 * i + 1]; }
      verts[2 * v] = vx; verts[2 * v + 1] = vy;
    }
    let minx = Infinity, miny = Infinity, maxx = -Infinity, maxy = -Infinity;
    for (let v = 0; v < V; v++) {
      minx = Math.min(minx, verts[2 * v]); maxx = Math.max(maxx, verts[2 * v]);
      miny = Math.min(miny, verts[2 * v + 1]); maxy = Math.max(maxy, verts[2 * v + 1]);
    }
    const clip = (v, hi) => Math.min(Math.max(v, 0), hi);
    const x0 = clip(Math.floor(minx) - this.reach, W), y0 = clip(Math.floor(miny) - this.reach, H);
    const x1 = clip(Math.ceil(maxx) + this.reach + 1, W), y1 = clip(Math.ceil(maxy) + this.reach + 1, H);
    const out = this.image.data, bg = this.background.data;
    out.set(bg);
    if (x1 > x0 && y1 > y0) this.paintRegion(verts, x0, y0, x1 - x0, y1 - y0, out, C);
    this.ctx.putImageData(this.image, 0, 0);
    this.drawn++;
  }

  paintRegion(verts, x0, y0, rw, rh, out, C) {
    const f = this.f, T = f.num_triangles, tris = this.tris;
    const local = new Float64Array(verts.length);
    for (let i = 0; i < verts.length; i += 2) { local[i] = verts[i] - x0; local[i + 1] = verts[i + 1] - y0; }
    // the triangle map: the renderer's raster (vsynth.aam.warp._raster_triangles), vertices at 1/16 pixel, later triangles over earlier
    const triMap = new Int32Array(rw * rh).fill(-1);
    const table = new Float64Array((T + 1) * 6);
    table[2] = -1; table[5] = -1;
    for (let t = 0; t < T; t++) {
      const ia = tris[3 * t], ib = tris[3 * t + 1], ic = tris[3 * t + 2];
      // affine map image -> reference (as cv2.getAffineTransform, from float32 vertices)
      const sx = [f32(local[2 * ia]), f32(local[2 * ib]), f32(local[2 * ic])];
      const sy = [f32(local[2 * ia + 1]), f32(local[2 * ib + 1]), f32(local[2 * ic + 1])];
      const dx = [f32(this.refV[2 * ia]), f32(this.refV[2 * ib]), f32(this.refV[2 * ic])];
      const dy = [f32(this.refV[2 * ia + 1]), f32(this.refV[2 * ib + 1]), f32(this.refV[2 * ic + 1])];
      const e1x = sx[1] - sx[0], e1y = sy[1] - sy[0], e2x = sx[2] - sx[0], e2y = sy[2] - sy[0];
      const det = e1x * e2y - e1y * e2x;
      const row = (t + 1) * 6;
      if (Math.abs(det) >= 1e-6) {
        // solve [x y 1] M = d for the three vertices (Cramer's rule on the 3 x 3 system)
        const D = sx[0] * (sy[1] - sy[2]) - sy[0] * (sx[1] - sx[2]) + (sx[1] * sy[2] - sx[2] * sy[1]);
        const solve = (d) => [
          (d[0] * (sy[1] - sy[2]) - sy[0] * (d[1] - d[2]) + (d[1] * sy[2] - d[2] * sy[1])) / D,
          (sx[0] * (d[1] - d[2]) - d[0] * (sx[1] - sx[2]) + (sx[1] * d[2] - sx[2] * d[1])) / D,
          (sx[0] * (sy[1] * d[2] - sy[2] * d[1]) - sy[0] * (sx[1] * d[2] - sx[2] * d[1]) + d[0] * (sx[1] * sy[2] - sx[2] * sy[1])) / D,
        ];
        const mx = solve(dx), my = solve(dy);
        table[row] = mx[0]; table[row + 1] = mx[1]; table[row + 2] = mx[2];
        table[row + 3] = my[0]; table[row + 4] = my[1]; table[row + 5] = my[2];
      } else {
        table[row + 2] = -1; table[row + 5] = -1;
      }
      this.fillTriangle(triMap, rw, rh, local, ia, ib, ic, t);
    }
    // the mask: coverage eroded by a k x k box, blurred (cv2.erode, cv2.GaussianBlur with reflect-101 borders)
    const n = rw * rh;
    let mask = new Float32Array(n);
    for (let i = 0; i < n; i++) mask[i] = triMap[i] >= 0 ? 1 : 0;
    if (this.k > 0) {
      mask = this.erode(mask, rw, rh, this.k);
      mask = this.blur(mask, rw, rh);
    }
    // the texture laid out in the reference frame
    const ref = this.ref, rwRef = f.ref_width, P = f.num_pixels;
    ref.set(this.base);
    for (let p = 0; p < P; p++) {
      const o = (this.rows[p] * rwRef + this.cols[p]) * C;
      for (let ch = 0; ch < C; ch++) ref[o + ch] = this.tex[p * C + ch];
    }
    const rhRef = f.ref_height;
    const lerp = (t, a, b) => f32(t * f32(b - a) + a);  // vsynth.aam.render._lerp
    for (let y = 0; y < rh; y++) {
      for (let x = 0; x < rw; x++) {
        const m = mask[y * rw + x];
        if (m === 0) continue;
        const r6 = (triMap[y * rw + x] + 1) * 6;
        const fx = f32(table[r6] * x + table[r6 + 1] * y + table[r6 + 2]);
        const fy = f32(table[r6 + 3] * x + table[r6 + 4] * y + table[r6 + 5]);
        const fx0 = Math.floor(fx), fy0 = Math.floor(fy);
        const a = f32(fx - fx0), b = f32(fy - fy0);
        const xa = Math.min(Math.max(fx0, 0), rwRef - 1), xb = Math.min(Math.max(fx0 + 1, 0), rwRef - 1);
        const ya = Math.min(Math.max(fy0, 0), rhRef - 1), yb = Math.min(Math.max(fy0 + 1, 0), rhRef - 1);
        const keep = f32(1 - m);
        const o = ((y0 + y) * f.width + (x0 + x)) * 4;
        for (let k = 0; k < 3; k++) {  // the image's B, G, R (the model's channel order) into R, G, B
          const ch = C === 1 ? 0 : k;
          const top = lerp(a, ref[(ya * rwRef + xa) * C + ch], ref[(ya * rwRef + xb) * C + ch]);
          const bot = lerp(a, ref[(yb * rwRef + xa) * C + ch], ref[(yb * rwRef + xb) * C + ch]);
          const p = lerp(b, top, bot);
          const idx = o + (2 - k);
          const v = f32(f32(f32(out[idx] * keep) + f32(p * m)) + 0.5);
          out[idx] = Math.min(Math.max(Math.trunc(v), 0), 255);
        }
      }
    }
  }

  // vsynth.aam.warp._raster_triangles of one triangle, its vertices rounded to 1/16 pixel: the pixels
  // whose centres lie inside or on it (a pixel centre is the integer coordinate).
  fillTriangle(map, rw, rh, local, ia, ib, ic, t) {
    const q = (v) => Math.round(v * 16) / 16;
    const ax = q(local[2 * ia]), ay = q(local[2 * ia + 1]);
    const bx = q(local[2 * ib]), by = q(local[2 * ib + 1]);
    const cx = q(local[2 * ic]), cy = q(local[2 * ic + 1]);
    const area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
    if (area === 0) return;
    const s = area > 0 ? 1 : -1;
    const xmin = Math.max(0, Math.floor(Math.min(ax, bx, cx))), xmax = Math.min(rw - 1, Math.ceil(Math.max(ax, bx, cx)));
    const ymin = Math.max(0, Math.floor(Math.min(ay, by, cy))), ymax = Math.min(rh - 1, Math.ceil(Math.max(ay, by, cy)));
    const eps = 1e-9;
    for (let y = ymin; y <= ymax; y++) {
      for (let x = xmin; x <= xmax; x++) {
        const w0 = s * ((bx - ax) * (y - ay) - (by - ay) * (x - ax));
        const w1 = s * ((cx - bx) * (y - by) - (cy - by) * (x - bx));
        const w2 = s * ((ax - cx) * (y - cy) - (ay - cy) * (x - cx));
        if (w0 >= -eps && w1 >= -eps && w2 >= -eps) map[y * rw + x] = t;
      }
    }
  }

  erode(mask, w, h, k) {
    const r = (k - 1) / 2, tmp = new Float32Array(w * h), out = new Float32Array(w * h);
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        let m = 1;
        for (let d = -r; d <= r; d++) { const xx = x + d; if (xx >= 0 && xx < w) m = Math.min(m, mask[y * w + xx]); }
        tmp[y * w + x] = m;
      }
    }
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        let m = 1;
        for (let d = -r; d <= r; d++) { const yy = y + d; if (yy >= 0 && yy < h) m = Math.min(m, tmp[yy * w + x]); }
        out[y * w + x] = m;
      }
    }
    return out;
  }

  blur(mask, w, h) {
    const g = this.gauss, r = (g.length - 1) / 2;
    const reflect = (i, n) => {  // BORDER_REFLECT_101
      if (n === 1) return 0;
      while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
      return i;
    };
    const tmp = new Float32Array(w * h), out = new Float32Array(w * h);
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        let s = 0;
        for (let d = -r; d <= r; d++) s += g[d + r] * mask[y * w + reflect(x + d, w)];
        tmp[y * w + x] = s;
      }
    }
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        let s = 0;
        for (let d = -r; d <= r; d++) s += g[d + r] * tmp[reflect(y + d, h) * w + x];
        out[y * w + x] = s;
      }
    }
    return out;
  }
}

// ---- the page -----------------------------------------------------------------------------------

const page = {
  renderer: null, face: null, frames: [], rate: 100, ws: null, audio: null, t0: null, sentAt: null,
  latency: null, offsets: [], drawTimes: [], ended: false, total: null, playing: false, rafs: 0, stale: 0,
  startedDraw: null, error: null, wavBuffer: null,
};
window.vsynthLive = page;

function stats() {
  const el = document.getElementById("stats");
  const offs = page.offsets;
  const abs = offs.map(Math.abs).sort((a, b) => a - b);
  const pct = (q) => (abs.length ? abs[Math.min(abs.length - 1, Math.floor(q * abs.length))] : NaN);
  const span = page.drawTimes.length > 1 ? (page.drawTimes[page.drawTimes.length - 1] - page.drawTimes[0]) / 1000 : NaN;
  const fps = span > 0 ? (page.drawTimes.length - 1) / span : NaN;
  page.summary = {
    latency_ms: page.latency, frames: page.frames.length, drawn: page.renderer ? page.renderer.drawn : 0,
    fps: fps, offset_ms_p50: 1000 * pct(0.5), offset_ms_p95: 1000 * pct(0.95), offset_ms_max: 1000 * pct(1.0),
    stale_draws: page.stale, ended: page.ended, error: page.error,
  };
  el.textContent = `first frame after ${page.latency === null ? "-" : page.latency.toFixed(0)} ms` +
    ` · frames received ${page.frames.length}` + ` · drawn at ${isNaN(fps) ? "-" : fps.toFixed(0)} frames/s` +
    `\naudio-mouth offset: median ${(1000 * pct(0.5)).toFixed(1)} ms, 95% ${(1000 * pct(0.95)).toFixed(1)} ms,` +
    ` max ${(1000 * pct(1.0)).toFixed(1)} ms` + (page.error ? `\nerror: ${page.error}` : "");
}

// The frame for the audio clock's time; offset = the drawn frame's time - the audio's.
function tick() {
  if (!page.playing) return;
  requestAnimationFrame(tick);
  page.rafs++;
  if (page.t0 === null) return;
  const ctx = page.audio;
  let now = ctx.currentTime;
  if (ctx.getOutputTimestamp) {  // the time the listener hears now, where the browser says it
    const ts = ctx.getOutputTimestamp();
    if (ts.contextTime !== undefined && ts.performanceTime !== undefined && ts.contextTime > 0) {
      now = ts.contextTime + (performance.now() - ts.performanceTime) / 1000;
    }
  }
  const t = now - page.t0;
  if (t < 0) return;
  const want = Math.floor(t * page.rate);
  const total = page.total !== null ? page.total : Infinity;
  if (want >= total) { finishPlay(); return; }
  const have = page.frames.length;
  const k = Math.min(want, have - 1);
  if (k < 0) return;
  if (k < want) page.stale++;
  page.renderer.draw(page.frames[k]);
  page.drawTimes.push(performance.now());
  page.offsets.push((k + 0.5) / page.rate - t);
  if (page.drawTimes.length % 15 === 0) stats();
}

function finishPlay() {
  page.playing = false;
  document.getElementById("play").disabled = false;
  document.getElementById("stop").disabled = true;
  stats();
  page.done = true;
}

function wsUrl() {
  const u = new URL("v1/live", window.location.href);
  u.protocol = u.protocol === "https:" ? "wss:" : "ws:";
  const key = new URLSearchParams(window.location.search).get("key");
  if (key) u.searchParams.set("key", key);
  return u.toString();
}

async function play(textOverride) {
  const text = textOverride !== undefined ? textOverride : document.getElementById("text").value;
  Object.assign(page, { frames: [], offsets: [], drawTimes: [], ended: false, total: null, t0: null, latency: null,
    stale: 0, done: false, error: null });
  page.audio = page.audio || new AudioContext();
  await page.audio.resume();
  document.getElementById("play").disabled = true;
  document.getElementById("stop").disabled = false;
  let first;
  const wav = document.getElementById("wav").files[0];
  let source = null;
  if (wav) {  // a recording: aligned to its transcript by POST /v1/animate, its phones then streamed
    const bytes = await wav.arrayBuffer();
    const key = new URLSearchParams(window.location.search).get("key");
    const keyArg = key ? `&key=${encodeURIComponent(key)}` : "";
    const res = await fetch(`v1/animate?format=json&transcript=${encodeURIComponent(text)}${keyArg}`, {
      method: "POST", headers: { "Content-Type": "audio/wav" }, body: bytes });
    const js = await res.json();
    if (!res.ok) { page.error = js.error; finishPlay(); return; }
    const buf = await page.audio.decodeAudioData(bytes.slice(0));
    source = page.audio.createBufferSource();
    source.buffer = buf;
    source.connect(page.audio.destination);
    const rows = (xs) => xs.map((s) => [s.start, s.end, s.symbol]);
    first = { type: "phones", phones: rows(js.phones), words: rows(js.words).filter((w) => w[2] !== "sil" && w[2] !== "sp"),
      final: true, pace: true };
  } else {
    first = { type: "text", text: text, pace: true };
  }
  const ws = new WebSocket(wsUrl());
  page.ws = ws;
  ws.onopen = () => { page.sentAt = performance.now(); ws.send(JSON.stringify(first)); };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "ready") { page.rate = msg.rate; return; }
    if (msg.type === "frames") {
      if (page.latency === null) {
        page.latency = performance.now() - page.sentAt;
        // the audio clock: the utterance starts a little ahead, so the frames in flight arrive in time
        page.t0 = page.audio.currentTime + 0.15;
        if (source) source.start(page.t0);
        page.startedDraw = performance.now();
      }
      for (const f of msg.aam) page.frames.push(Float64Array.from(f));
    } else if (msg.type === "end") {
      page.total = msg.frames;
      page.ended = true;
      ws.close(1000);
    } else if (msg.type === "error") {
      page.error = msg.error;
    }
  };
  ws.onclose = (ev) => { if (!page.ended && !page.error && ev.code !== 1000) page.error = `closed ${ev.code} ${ev.reason}`; if (!page.ended) finishPlay(); };
  page.playing = true;
  requestAnimationFrame(tick);
}

function stop() {
  if (page.ws) page.ws.close(1000, "stopped");
  finishPlay();
}

async function load() {
  const res = await fetch("v1/face" + window.location.search);
  if (!res.ok) { document.getElementById("about").textContent = (await res.json()).error; return; }
  const face = await res.json();
  const img = new Image();
  img.src = "v1/face/background.png" + window.location.search;
  await img.decode();
  page.face = face;
  page.rate = face.rate;
  page.renderer = new FaceRenderer(face, img, document.getElementById("face"));
  page.renderer.draw(new Float64Array(face.dim));
  page.renderer.drawn = 0;
  document.getElementById("about").textContent = `Speaker ${face.speaker}: the AAM drawn in this page at the ` +
    `display's rate from the stream of /v1/live (${face.dim} parameters a frame at ${face.rate} fps). Type a sentence ` +
    "and press Play (typed text plays silent: vsynth has no voice yet); with a recording chosen, the text is its " +
    "transcript: its phones are aligned and streamed and the recording plays.";
  document.getElementById("play").disabled = false;
  document.getElementById("play").onclick = () => play();
  document.getElementById("stop").onclick = stop;
  page.ready = true;
}

// for tests: draw one AAM vector and return the canvas as a PNG data URL
window.vsynthDraw = (c) => { page.renderer.draw(Float64Array.from(c)); return document.getElementById("face").toDataURL("image/png"); };
window.vsynthPlay = (text) => play(text);
load().catch((e) => { page.error = String(e); document.getElementById("about").textContent = `error: ${e}`; });
