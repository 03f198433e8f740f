// Input and overlays: WASD + mouse/touch look, HUD, mini-map, messages (the desktop
// viewer's keys, online_viewer/window.py).
import { worldFromCamHpr } from "./camera.js";

const rad = (d) => (d * Math.PI) / 180;

export function showMessage(text, kind = "error") {
  const box = document.getElementById("messages");
  if ([...box.children].some((d) => d.textContent === text)) return;
  const div = document.createElement("div");
  div.className = kind;
  div.textContent = text;
  box.appendChild(div);
  while (box.children.length > 6) box.removeChild(box.firstChild);
  if (kind !== "error") setTimeout(() => div.remove(), 4000);
}

export class Controls {
  constructor(canvas, viewer, actions) {
    this.viewer = viewer;
    this.held = new Set();
    const g = viewer.m.grid;
    this.speed = Math.max(Math.min(...g.spacing), 1);
    const [h, p] = viewer.camera.hprDeg();
    [this.heading, this.pitch] = [h, p];
    this.drag = null;
    this.touches = new Map();
    window.addEventListener("keydown", (e) => {
      if (e.target instanceof HTMLInputElement) return;
      this.held.add(e.code);
      const act = actions[e.code];
      if (act && !e.repeat) { act(); e.preventDefault(); }
      if (e.code === "Equal") this.speed *= 1.5;
      if (e.code === "Minus") this.speed /= 1.5;
    });
    window.addEventListener("keyup", (e) => this.held.delete(e.code));
    window.addEventListener("blur", () => this.held.clear());
    canvas.addEventListener("pointerdown", (e) => {
      try { canvas.setPointerCapture(e.pointerId); } catch { /* a pointer the browser does not track */ }
      this.touches.set(e.pointerId, [e.clientX, e.clientY]);
      canvas.focus();
    });
    canvas.addEventListener("pointermove", (e) => this.pointerMove(e));
    const up = (e) => this.touches.delete(e.pointerId);
    canvas.addEventListener("pointerup", up);
    canvas.addEventListener("pointercancel", up);
  }

  pointerMove(e) {
    const last = this.touches.get(e.pointerId);
    if (!last) return;
    const [dx, dy] = [e.clientX - last[0], e.clientY - last[1]];
    this.touches.set(e.pointerId, [e.clientX, e.clientY]);
    if (this.touches.size >= 2) { // two fingers: move (drag up = forward), sideways = strafe
      this.pan = [(this.pan?.[0] ?? 0) - dy, (this.pan?.[1] ?? 0) + dx];
      return;
    }
    this.heading -= dx * 0.2;
    this.pitch = Math.min(88.8, Math.max(-88.8, this.pitch + dy * 0.2));
  }

  /** Move the camera by the held keys over `dt` seconds; returns true when it moved. */
  update(dt) {
    const k = (c) => (this.held.has(c) ? 1 : 0);
    const turn = (1.2 * 180 / Math.PI) * dt; // 1.2 rad/s, as the desktop
    this.heading += turn * (k("ArrowRight") - k("ArrowLeft"));
    this.pitch = Math.min(88.8, Math.max(-88.8, this.pitch + turn * (k("ArrowUp") - k("ArrowDown"))));
    const h = rad(this.heading);
    const fwd = [Math.sin(h), Math.cos(h), 0];
    const right = [Math.cos(h), -Math.sin(h), 0];
    const fast = this.held.has("ShiftLeft") || this.held.has("ShiftRight") ? 4 : 1;
    const pan = this.pan ?? [0, 0];
    this.pan = null;
    const f = k("KeyW") - k("KeyS") + pan[0] * 0.02 / Math.max(dt, 1e-3) / this.speed;
    const r = k("KeyD") - k("KeyA") + pan[1] * 0.02 / Math.max(dt, 1e-3) / this.speed;
    const u = k("KeyE") - k("KeyQ");
    const cam = this.viewer.camera;
    const step = this.speed * fast * dt;
    const p = cam.position.map((v, c) => v + (fwd[c] * f + right[c] * r + (c === 2 ? u : 0)) * step);
    cam.position = this.limit(p);
    cam.worldFromCam = worldFromCamHpr(h, rad(this.pitch));
    return f !== 0 || r !== 0 || u !== 0;
  }

  /** Inside the grid's box, horizontally half a spacing beyond it (the desktop's rule: a 2D grid's plane). */
  limit(p) {
    const g = this.viewer.m.grid;
    const [lo, hi] = g.bounds();
    const m = [g.spacing[0] / 2, g.spacing[1] / 2, 0];
    const out = p.map((v, c) => Math.min(Math.max(v, lo[c] - m[c]), hi[c] + m[c]));
    return out;
  }

  syncFromCamera() { [this.heading, this.pitch] = this.viewer.camera.hprDeg(); }
}

export function drawHud(viewer, fps, extra) {
  const p = viewer.camera.position;
  const [h, pt] = viewer.camera.hprDeg();
  const info = viewer.info;
  const st = viewer.store.stats;
  const blend = info.blend.map(([i, w]) => `${i}:${w.toFixed(2)}`).join(" ");
  document.getElementById("hud").textContent =
    `pos ${p.map((v) => v.toFixed(1)).join(" ")} m  heading ${h.toFixed(0)}  pitch ${pt.toFixed(0)}\n` +
    `cell ${info.cell.join(",")}  blend ${blend || "—"}${info.waiting ? `  (${info.waiting} loading)` : ""}\n` +
    `${viewer.m.labels[viewer.variant] ?? viewer.variant}  visibility ${viewer.flags.visibility ? "on" : "off"}${viewer.flags.nearestOnly ? "  nearest only" : ""}\n` +
    `${fps.toFixed(1)} fps${extra.scale < 1 ? ` (render scale ${Math.round(100 * extra.scale)} %)` : ""}  resident ${viewer.store.residentKeys().length}/${viewer.store.nSlots}  ` +
    `fetched ${(st.bytes / 2 ** 20).toFixed(1)} MiB${extra.text}`;
}

export function drawMinimap(canvas, viewer) {
  const ctx = canvas.getContext("2d");
  const g = viewer.m.grid;
  const [lo, hi] = g.bounds();
  const pad = 16;
  const span = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1);
  const sc = (canvas.width - 2 * pad) / span;
  const xy = (x, y) => [pad + (x - lo[0]) * sc, canvas.height - pad - (y - lo[1]) * sc];
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const k0 = g.cell(viewer.camera.position).base[2];
  for (let j = 0; j < g.ny; j++) {
    for (let i = 0; i < g.nx; i++) {
      const idx = g.index(i, j, k0);
      const st = viewer.m.points.has(idx) ? viewer.store.state(viewer.key(idx)) : "missing";
      ctx.fillStyle = { resident: "#6c6", uploading: "#cc6", ready: "#cc6", loading: "#69c", bad: "#e55", missing: "#e55" }[st] ?? "#777";
      const [x, y] = xy(...g.position(idx));
      ctx.fillRect(x - 2, y - 2, 4, 4);
    }
  }
  const p = viewer.camera.position;
  const [cx, cy] = xy(p[0], p[1]);
  const h = rad(viewer.camera.hprDeg()[0]);
  ctx.strokeStyle = "#fff";
  ctx.beginPath();
  ctx.arc(cx, cy, 4, 0, 2 * Math.PI);
  ctx.moveTo(cx, cy);
  ctx.lineTo(cx + 14 * Math.sin(h), cy - 14 * Math.cos(h));
  ctx.stroke();
}
