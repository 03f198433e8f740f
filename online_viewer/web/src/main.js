// The web viewer's entry: boot from the page's URL, the frame loop, camera paths and
// screenshots, and `window.mrgrid`, the API the tests and the bench drive.
//
// URL parameters: manifest (default data/manifest.json, relative to the page), w and h
// (a fixed canvas size in pixels), pos=x,y,z and hpr=h,p,r (the start pose, degrees),
// variant, path (a camera path URL to play with P), verify=1 (check SHA-256 of every
// file), slots, layers (texture layers uploaded per frame), scale (auto, or a fixed
// fraction of the window's pixels), auto=0 (no frame loop: frames only when the API asks,
// for tests), time (the live objects' scene time at the start, seconds), live=0 (no live
// objects). The live objects (live.json beside the manifest, docs/live-objects.md) load
// before the first frame.
import { installApi } from "./api.js";
import { Camera, CameraPath } from "./camera.js";
import { parseGlb } from "./glb.js";
import { loadLive } from "./livedata.js";
import { loadManifest, ViewerError } from "./manifest.js";
import { Controls, drawHud, drawMinimap, showMessage } from "./ui.js";
import { Viewer } from "./viewer.js";

const params = new URLSearchParams(location.search);
const num = (name, dflt) => (params.has(name) ? Number(params.get(name)) : dflt);
const net = { requests: 0, urls: [] };

function countingFetch(url, init) {
  net.requests++;
  net.urls.push(String(url));
  return fetch(url, init);
}

async function loadMesh(manifest) {
  if (!manifest.mesh) return null;
  const ref = manifest.mesh.file;
  const res = await countingFetch(manifest.resolve(ref.path));
  if (!res.ok) throw new ViewerError(`${ref.path}: HTTP ${res.status}`);
  const buf = await res.arrayBuffer();
  if (buf.byteLength !== ref.bytes) throw new ViewerError(`${ref.path}: ${buf.byteLength} bytes, the manifest says ${ref.bytes}`);
  try {
    return parseGlb(buf, ref.path);
  } catch (exc) {
    throw new ViewerError(exc.message);
  }
}

function makeGl(canvas) {
  const gl = canvas.getContext("webgl2", { antialias: false, depth: true, alpha: false, preserveDrawingBuffer: false });
  if (!gl) throw new ViewerError("this browser has no WebGL2");
  return gl;
}

class App {
  constructor(viewer, canvas) {
    this.viewer = viewer;
    this.canvas = canvas;
    this.fixed = params.has("w") && params.has("h");
    this.autoScale = !params.has("scale") || params.get("scale") === "auto";
    this.scale = this.autoScale ? 1 : Math.min(1, Math.max(0.1, Number(params.get("scale")) || 1));
    this.times = [];
    this.last = performance.now();
    this.path = null;
    this.playing = null;
    this.recording = null;
    this.showHud = true;
    this.controls = new Controls(canvas, viewer, {
      KeyM: () => this.toggleVariant(), KeyV: () => { viewer.flags.visibility = !viewer.flags.visibility; },
      KeyN: () => { viewer.flags.nearestOnly = !viewer.flags.nearestOnly; }, KeyH: () => this.toggleHud(),
      KeyP: () => this.togglePlay(), KeyR: () => this.toggleRecord(), F12: () => this.screenshot(),
    });
    document.getElementById("btn-variant").onclick = () => this.toggleVariant();
    document.getElementById("btn-play").onclick = () => this.togglePlay();
    document.getElementById("btn-shot").onclick = () => this.screenshot();
    document.getElementById("path-file").onchange = (e) => this.loadPathFile(e.target.files[0]);
    this.updateVariantButton();
  }

  /** Drawing-buffer size: fixed (w, h), else the window's × devicePixelRatio × the render scale. */
  size() {
    if (this.fixed) return [this.canvas.width, this.canvas.height];
    const dpr = Math.min(window.devicePixelRatio || 1, 2) * this.scale;
    const [w, h] = [Math.max(1, Math.round(this.canvas.clientWidth * dpr)), Math.max(1, Math.round(this.canvas.clientHeight * dpr))];
    if (this.canvas.width !== w || this.canvas.height !== h) [this.canvas.width, this.canvas.height] = [w, h];
    return [w, h];
  }

  tick(now) {
    const dt = Math.min((now - this.last) / 1000, 0.25);
    this.last = now;
    if (this.playing) {
      const t = this.path.start + (now - this.playing) / 1000;
      this.setCamera(this.path.sample(t));
      if (t > this.path.start + this.path.duration) this.playing = null;
    } else {
      this.controls.update(dt);
    }
    if (this.recording) this.recording.push(this.keyframe((now - this.recordT0) / 1000));
    this.viewer.frame(this.size(), dt, now);
    this.times.push(now);
    while (this.times.length > 60) this.times.shift();
    this.adaptScale(now);
    if (this.showHud && (!this.hudAt || now - this.hudAt > 100)) {
      this.hudAt = now;
      drawHud(this.viewer, this.fps(), { text: this.recording ? "  ● REC" : "", scale: this.fixed ? 1 : this.scale });
      drawMinimap(document.getElementById("minimap"), this.viewer);
    }
  }

  /**
   * scale=auto (default): keep the frame time near 33 ms on a slow GPU (or a software one)
   * by drawing fewer pixels (down to 0.35 of the window's), stretched by CSS; back up
   * when there is headroom. A number fixes the scale.
   */
  adaptScale(now) {
    if (!this.autoScale || this.times.length < 8 || now - (this.scaledAt ?? 0) < 500) return;
    const ms = 1000 / this.fps();
    if (ms < 45 && (ms > 22 || this.scale >= 1)) return;
    // the frame time goes with the pixels, i.e. with the scale squared
    const next = Math.min(1, Math.max(0.35, this.scale * Math.sqrt(33 / ms)));
    if (Math.abs(next - this.scale) > 0.02) { this.scale = next; this.scaledAt = now; this.times.length = 0; }
  }

  fps() {
    const t = this.times;
    return t.length > 1 ? (1000 * (t.length - 1)) / (t[t.length - 1] - t[0]) : 0;
  }

  setCamera(cam) {
    Object.assign(this.viewer.camera, { position: cam.position, worldFromCam: cam.worldFromCam, fovYDeg: cam.fovYDeg });
    this.controls.syncFromCamera();
  }

  toggleVariant() { this.viewer.nextVariant(); this.updateVariantButton(); }
  updateVariantButton() {
    document.getElementById("btn-variant").textContent = this.viewer.m.labels[this.viewer.variant] ?? this.viewer.variant;
  }
  toggleHud() {
    this.showHud = !this.showHud;
    for (const id of ["hud", "minimap", "buttons", "help"]) document.getElementById(id).classList.toggle("hidden", !this.showHud);
  }

  togglePlay() {
    if (this.playing) { this.playing = null; return; }
    if (!this.path) { showMessage("no camera path: give ?path=URL or load one with “path…”", "info"); return; }
    this.playing = performance.now();
  }

  async loadPathFile(file) {
    try {
      this.path = new CameraPath(JSON.parse(await file.text()), file.name);
      showMessage(`camera path ${file.name}: ${this.path.keys.length} keyframes, ${this.path.duration.toFixed(1)} s (P plays)`, "info");
    } catch (exc) {
      showMessage(exc.message);
    }
  }

  keyframe(t) {
    const [h, p, r] = this.viewer.camera.hprDeg();
    return { t, position: [...this.viewer.camera.position], heading_deg: h, pitch_deg: p, roll_deg: r };
  }

  toggleRecord() {
    if (!this.recording) { this.recording = []; this.recordT0 = performance.now(); return; }
    const keys = this.recording.filter((k, i, a) => i === 0 || k.t > a[i - 1].t + 0.2);
    this.recording = null;
    const obj = { format: "mrgrid-camera-path", version: "1.0", fov_y_deg: this.viewer.camera.fovYDeg, fps: 30, keyframes: keys };
    this.path = new CameraPath(obj);
    download(new Blob([JSON.stringify(obj, null, 1)], { type: "application/json" }), `path_${stamp()}.json`);
  }

  screenshot() { // at full resolution, drawn and captured in one task: the drawing buffer is not preserved
    const scale = this.scale;
    this.scale = 1;
    this.viewer.frame(this.size(), 0, performance.now());
    this.scale = scale;
    this.canvas.toBlob((b) => download(b, `mrgrid_${stamp()}.png`), "image/png");
  }
}

function stamp() { return new Date().toISOString().replace(/[:.]/g, "-"); }
function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

function viewerOptions() {
  return {
    workerUrl: new URL("decode-worker.js", import.meta.url), verify: params.get("verify") === "1",
    slots: num("slots", 0), layersPerFrame: num("layers", 6),
    ...(params.has("filter") ? { viewFilter: params.get("filter") } : {}), onBad: (key, error) => showMessage(`${error} — blending the other views without it`),
  };
}

async function boot() {
  const canvas = document.getElementById("view");
  if (params.has("w") && params.has("h")) {
    [canvas.width, canvas.height] = [num("w", 640), num("h", 360)];
    canvas.classList.add("fixed");
  }
  const gl = makeGl(canvas);
  const manifestUrl = new URL(params.get("manifest") ?? "data/manifest.json", location.href).href;
  const manifest = await loadManifest(manifestUrl, countingFetch);
  const [mesh, live] = await Promise.all([loadMesh(manifest), params.get("live") === "0" ? null : loadLive(manifest, countingFetch)]);
  const viewer = new Viewer(gl, manifest, mesh, viewerOptions(), live);
  viewer.liveTime = num("time", 0);
  if (params.has("variant")) viewer.setVariant(params.get("variant"));
  if (params.has("pos")) viewer.camera.position = params.get("pos").split(",").map(Number);
  if (params.has("hpr")) {
    const [h, p, r] = params.get("hpr").split(",").map(Number);
    viewer.camera = Camera.looking(viewer.camera.position, h, p, r || 0);
  }
  viewer.renderer.warmUp();
  const app = new App(viewer, canvas);
  if (params.has("path")) {
    const res = await countingFetch(new URL(params.get("path"), location.href));
    app.path = new CameraPath(await res.json(), params.get("path"));
  }
  if (params.get("auto") !== "0") {
    const loop = (now) => {
      try { app.tick(now); } catch (exc) { showMessage(`frame failed: ${exc.message}`); }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }
  return app;
}


const started = boot().catch((exc) => {
  showMessage(exc instanceof ViewerError ? exc.message : `cannot start: ${exc.message}`);
  throw exc;
});
installApi(started, net);
