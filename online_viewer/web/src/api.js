// `window.mrgrid`: what tests and `mrgrid bench web` drive (with ?auto=0 no frame loop runs
// and every frame is drawn on request). Frames drawn by `settle` wait for every neighbour,
// as the desktop's headless renderer does, so the same pose gives the same image.
import { Camera, CameraPath } from "./camera.js";
import { modelAnimation } from "./gltf.js";
import { pose } from "./pose.js";
import { placement } from "./scene.js";

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function rgbBase64(gl, w, h) {
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const rgb = new Uint8Array(w * h * 3);
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const s = 4 * ((h - 1 - y) * w + x);
      const d = 3 * (y * w + x);
      rgb[d] = px[s]; rgb[d + 1] = px[s + 1]; rgb[d + 2] = px[s + 2];
    }
  }
  let bin = "";
  for (let i = 0; i < rgb.length; i += 0x8000) bin += String.fromCharCode.apply(null, rgb.subarray(i, i + 0x8000));
  return btoa(bin);
}

function meanAbsDiff(a, b) {
  let s = 0;
  for (let i = 0; i < a.length; i++) s += Math.abs(a[i] - b[i]);
  return s / a.length;
}

export function installApi(started, net) {
  const api = {
    Camera, CameraPath, // for tests and the console
    ready: started.then((app) => {
      api.app = app;
      const m = app.viewer.m;
      const live = app.viewer.renderer.live;
      return {
        faceSize: m.faceSize, variants: m.variants, grid: m.raw.grid, points: m.points.size, slots: app.viewer.store.nSlots,
        live: live ? { objects: live.scene.objects.length, models: [...live.models.keys()], sun: live.sun !== null } : null,
      };
    }),
    setPose({ position, heading_deg: h = 0, pitch_deg: p = 0, roll_deg: r = 0, fov_y_deg: fov = 60 }) {
      api.app.setCamera(Camera.looking(position, h, p, r, fov));
    },
    setVariant(name) { api.app.viewer.setVariant(name); },
    /** The live objects' scene time, seconds (what the desktop's `Renderer.render(..., time_s=)` takes). */
    setTime(t) { api.app.viewer.liveTime = Number(t); },
    setSize(w, h) { const c = api.app.canvas; [c.width, c.height] = [w, h]; api.app.fixed = true; c.classList.add("fixed"); },
    /** Draw frames until every neighbour of the pose is resident; then one more. */
    async settle(timeoutMs = 30000) {
      const v = api.app.viewer;
      const t0 = performance.now();
      for (;;) { // only the CPU part while waiting: a frame drawn per wait would queue up on a software GPU
        const info = v.prepare(0, performance.now(), false);
        if (info.waiting === 0 && v.store.idle()) break;
        if (performance.now() - t0 > timeoutMs) throw new Error(`settle: ${info.waiting} views still loading after ${timeoutMs} ms`);
        await sleep(5);
      }
      const info = v.frame(api.app.size(), 0, performance.now(), false);
      v.gl.finish();
      return { blend: info.blend.map(([i, w]) => [i, w]), cell: info.cell };
    },
    /** The settled pose drawn again and read back in the same task (the drawing buffer is not preserved). */
    pixels() {
      const [w, h] = api.app.size();
      api.app.viewer.frame([w, h], 0, performance.now(), false);
      return rgbBase64(api.app.viewer.gl, w, h);
    },
    /** Settled frames along a camera path: the mean |Δ| between consecutive frames, and each frame's cell. */
    async pathDiffs(pathObj, fps) {
      const path = new CameraPath(pathObj);
      const [w, h] = api.app.size();
      const gl = api.app.viewer.gl;
      let prev = null;
      const diffs = [];
      const cells = [];
      for (const t of path.frameTimes(fps)) {
        api.app.setCamera(path.sample(t));
        const info = await api.settle();
        api.app.viewer.frame([w, h], 0, performance.now(), false);
        const px = new Uint8Array(w * h * 4);
        gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
        if (prev) diffs.push(meanAbsDiff(prev, px) * 4 / 3);
        cells.push(info.cell);
        prev = px;
      }
      return { diffs, cells };
    },
    /** Fly a path in real time (streaming, fade-in): frames, frames with a neighbour not resident, time per frame. */
    async fly(pathObj, { speedup = 1, maxFrames = 100000 } = {}) {
      const path = new CameraPath(pathObj);
      const v = api.app.viewer;
      const frameMs = [];
      let waiting = 0;
      const t0 = performance.now();
      let last = t0;
      for (let n = 0; n < maxFrames; n++) {
        const now = performance.now();
        const t = path.start + ((now - t0) / 1000) * speedup;
        if (t > path.start + path.duration) break;
        api.app.setCamera(path.sample(t));
        const info = v.frame(api.app.size(), (now - last) / 1000 * speedup, now);
        v.gl.readPixels(0, 0, 1, 1, v.gl.RGBA, v.gl.UNSIGNED_BYTE, new Uint8Array(4));
        waiting += info.waiting > 0 ? 1 : 0;
        frameMs.push(performance.now() - now);
        last = now;
        await sleep(0);
      }
      return { frames: frameMs.length, waitingFrames: waiting, frameMs, stats: api.stats() };
    },
    /** Milliseconds to draw `n` frames along a path (each finished), after untimed passes making every view they want resident. */
    async timeFrames(pathObj, n) {
      const path = new CameraPath(pathObj);
      const v = api.app.viewer;
      const times = Array.from({ length: n }, (_, i) => path.start + (i * path.duration) / n);
      const dt = path.duration / n;
      for (let pass = 0; pass < 2; pass++) { // the timed frames' own wishes (prefetch included) resident first
        for (const t of times) {
          api.app.setCamera(path.sample(t));
          v.prepare(dt, performance.now(), false);
          while (!v.store.idle() || v.info.waiting) { await sleep(5); v.prepare(dt, performance.now(), false); }
        }
      }
      const one = new Uint8Array(4);
      v.gl.readPixels(0, 0, 1, 1, v.gl.RGBA, v.gl.UNSIGNED_BYTE, one); // nothing queued before the clock starts
      const jobs0 = v.store.stats.requested;
      let prep = 0;
      let draw = 0;
      const each = [];
      for (const t of times) {
        api.app.setCamera(path.sample(t));
        const a = performance.now();
        const info = v.prepare(dt, a, false);
        const b = performance.now();
        v.renderer.draw(v.camera, info.blend, api.app.size(), v.flags);
        v.gl.readPixels(0, 0, 1, 1, v.gl.RGBA, v.gl.UNSIGNED_BYTE, one);
        prep += b - a;
        draw += performance.now() - b;
        each.push(performance.now() - a);
      }
      return { ms: prep + draw, prepMs: prep, drawMs: draw, frameMs: each, frames: n, fetchesTimed: v.store.stats.requested - jobs0 };
    },
    /** The WebGL2 limits the viewer designs around, and the time of one texSubImage3D of a 512² RGBA8 layer. */
    glFacts() {
      const gl = api.app.viewer.gl;
      const tex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE2);
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, tex);
      gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.RGBA8, 512, 512, 8);
      const layer = new Uint8Array(512 * 512 * 4).fill(128);
      const one = new Uint8Array(4);
      const fb = gl.createFramebuffer();
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, fb);
      const times = [];
      for (let i = 0; i < 8; i++) {
        const t0 = performance.now();
        gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, i, 512, 512, 1, gl.RGBA, gl.UNSIGNED_BYTE, layer);
        gl.framebufferTextureLayer(gl.READ_FRAMEBUFFER, gl.COLOR_ATTACHMENT0, tex, 0, i);
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, one); // the upload done
        times.push(performance.now() - t0);
      }
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
      gl.deleteFramebuffer(fb);
      gl.deleteTexture(tex);
      gl.activeTexture(gl.TEXTURE1);
      times.sort((a, b) => a - b);
      return {
        max_texture_size: gl.getParameter(gl.MAX_TEXTURE_SIZE), max_array_texture_layers: gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS),
        max_3d_texture_size: gl.getParameter(gl.MAX_3D_TEXTURE_SIZE), upload_512_layer_ms_median: times[4],
      };
    },
    /** A camera path's pose at time t (position, heading/pitch/roll degrees), to compare with Python's. */
    samplePath(pathObj, t) {
      const cam = new CameraPath(pathObj).sample(t);
      return { position: cam.position, hpr: cam.hprDeg() };
    },
    /** The live objects' posed vertices in world space at scene time t (per object, [[x, y, z], …]), to compare with Python's. */
    livePositions(t) {
      const live = api.app.viewer.renderer.live;
      return live && live.scene.objects.map((o) => {
        const [m, at] = placement(o, t);
        const model = live.models.get(o.model);
        const out = [];
        for (const p of pose(model, modelAnimation(model, o.animation), at)) {
          for (let v = 0; v < p.positions.length; v += 3) {
            const [x, y, z] = p.positions.subarray(v, v + 3);
            out.push([0, 1, 2].map((r) => m[4 * r] * x + m[4 * r + 1] * y + m[4 * r + 2] * z + m[4 * r + 3]));
          }
        }
        return out;
      });
    },
    stats() {
      const v = api.app?.viewer;
      return {
        requests: net.requests, urls: [...net.urls], store: v ? { ...v.store.stats } : null,
        resident: v ? v.store.residentKeys().length : 0, slots: v?.store.nSlots ?? 0,
        heapBytes: performance.memory?.usedJSHeapSize ?? null,
        messages: [...document.querySelectorAll("#messages div")].map((d) => d.textContent),
      };
    },
  };
  window.mrgrid = api;
}
