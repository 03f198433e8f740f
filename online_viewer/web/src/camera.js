// The camera and camera paths of the desktop viewer (online_viewer/camera.py), in the same
// conventions: GL camera frame (looks along −Z, +Y up), compass heading (0 = north = +Y,
// 90° = east = +X), pitch (up positive), roll; paths in the `mrgrid-camera-path` 1.0 JSON
// format, positions a cubic Hermite spline with Catmull-Rom tangents, orientations slerped.
const rad = (d) => (d * Math.PI) / 180;
const deg = (r) => (r * 180) / Math.PI;
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

/** 3×3 world_from_cam (rows of a row-major matrix) whose columns are right, up, backward. */
export function worldFromCamHpr(h, p, r = 0) {
  const [ch, sh, cp, sp] = [Math.cos(h), Math.sin(h), Math.cos(p), Math.sin(p)];
  const forward = [sh * cp, ch * cp, sp];
  let right = [ch, -sh, 0];
  let up = cross(right, forward);
  if (r) {
    const [cr, sr] = [Math.cos(r), Math.sin(r)];
    [right, up] = [right.map((x, i) => cr * x + sr * up[i]), right.map((x, i) => -sr * x + cr * up[i])];
  }
  const back = forward.map((x) => -x);
  return [0, 1, 2].map((i) => [right[i], up[i], back[i]]);
}

export function hprFromWorldFromCam(m) {
  const forward = [-m[0][2], -m[1][2], -m[2][2]];
  const pitch = Math.asin(Math.min(1, Math.max(-1, forward[2])));
  const heading = Math.atan2(forward[0], forward[1]);
  const level = worldFromCamHpr(heading, pitch);
  const col = (a, j) => [a[0][j], a[1][j], a[2][j]];
  const roll = Math.atan2(dot(col(m, 0), col(level, 1)), dot(col(m, 0), col(level, 0)));
  return [heading, pitch, roll];
}

export function quatFromMatrix(m) {
  const tr = m[0][0] + m[1][1] + m[2][2];
  let q;
  if (tr > 0) {
    const s = 2 * Math.sqrt(tr + 1);
    q = [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s];
  } else {
    const i = [m[0][0], m[1][1], m[2][2]].reduce((best, v, k, a) => (v > a[best] ? k : best), 0);
    const j = (i + 1) % 3;
    const k = (i + 2) % 3;
    const s = 2 * Math.sqrt(Math.max(1 + m[i][i] - m[j][j] - m[k][k], 1e-300));
    q = [0, 0, 0, 0];
    q[0] = (m[k][j] - m[j][k]) / s;
    q[1 + i] = 0.25 * s;
    q[1 + j] = (m[j][i] + m[i][j]) / s;
    q[1 + k] = (m[k][i] + m[i][k]) / s;
  }
  const n = Math.hypot(...q);
  q = q.map((x) => x / n);
  return q[0] >= 0 ? q : q.map((x) => -x);
}

export function matrixFromQuat(q) {
  const n = Math.hypot(...q);
  const [w, x, y, z] = q.map((v) => v / n);
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
  ];
}

export function slerp(q0, q1, u) {
  let d = q0.reduce((s, v, i) => s + v * q1[i], 0);
  if (d < 0) { q1 = q1.map((v) => -v); d = -d; }
  if (d > 0.9995) {
    const q = q0.map((v, i) => v + u * (q1[i] - v));
    const n = Math.hypot(...q);
    return q.map((v) => v / n);
  }
  const th = Math.acos(Math.min(d, 1));
  const [a, b] = [Math.sin((1 - u) * th), Math.sin(u * th)];
  return q0.map((v, i) => (a * v + b * q1[i]) / Math.sin(th));
}

export class Camera {
  constructor(position = [0, 0, 0], worldFromCam = worldFromCamHpr(0, 0), fovYDeg = 60) {
    this.position = [...position];
    this.worldFromCam = worldFromCam;
    this.fovYDeg = fovYDeg;
  }

  static looking(position, headingDeg = 0, pitchDeg = 0, rollDeg = 0, fovYDeg = 60) {
    return new Camera(position, worldFromCamHpr(rad(headingDeg), rad(pitchDeg), rad(rollDeg)), fovYDeg);
  }

  hprDeg() { return hprFromWorldFromCam(this.worldFromCam).map(deg); }

  /** Row-major 4×4 clip_from_world = projection(aspect, near, far) · cam_from_world. */
  clipFromWorld(aspect, near, far) {
    const r = this.worldFromCam;
    const view = [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]];
    for (let i = 0; i < 3; i++) {
      for (let j = 0; j < 3; j++) view[i][j] = r[j][i];
      view[i][3] = -(r[0][i] * this.position[0] + r[1][i] * this.position[1] + r[2][i] * this.position[2]);
    }
    const f = 1 / Math.tan(rad(this.fovYDeg) / 2);
    const proj = [[f / aspect, 0, 0, 0], [0, f, 0, 0],
      [0, 0, (far + near) / (near - far), (2 * far * near) / (near - far)], [0, 0, -1, 0]];
    return proj.map((row) => [0, 1, 2, 3].map((j) => row.reduce((s, v, k) => s + v * view[k][j], 0)));
  }
}

/** Column-major Float32Array of a row-major 4×4 (what uniformMatrix4fv takes untransposed). */
export function colMajor(m) {
  const out = new Float32Array(16);
  for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) out[j * 4 + i] = m[i][j];
  return out;
}

export function invert4(m) {
  // Gauss-Jordan on a copy (4×4, row-major), partial pivoting.
  const a = m.map((row, i) => [...row, ...[0, 1, 2, 3].map((j) => (i === j ? 1 : 0))]);
  for (let c = 0; c < 4; c++) {
    let p = c;
    for (let r = c + 1; r < 4; r++) if (Math.abs(a[r][c]) > Math.abs(a[p][c])) p = r;
    [a[c], a[p]] = [a[p], a[c]];
    const d = a[c][c];
    for (let j = 0; j < 8; j++) a[c][j] /= d;
    for (let r = 0; r < 4; r++) {
      if (r === c) continue;
      const f = a[r][c];
      for (let j = 0; j < 8; j++) a[r][j] -= f * a[c][j];
    }
  }
  return a.map((row) => row.slice(4));
}

export const PATH_FORMAT = "mrgrid-camera-path";

/** A camera path parsed from its JSON (throws an Error naming the field). */
export class CameraPath {
  constructor(obj, source = "camera path") {
    if (!obj || obj.format !== PATH_FORMAT) throw new Error(`${source}: not a camera path (expected "format": "${PATH_FORMAT}")`);
    if (String(obj.version ?? "").split(".")[0] !== "1") throw new Error(`${source}: unsupported camera path version ${obj.version}`);
    const ks = obj.keyframes;
    if (!Array.isArray(ks) || ks.length === 0) throw new Error(`${source}: keyframes: a camera path needs at least one keyframe`);
    this.keys = ks.map((k, n) => {
      const pos = (k.position || []).map(Number);
      if (pos.length !== 3 || !pos.every(Number.isFinite) || !Number.isFinite(Number(k.t))) {
        throw new Error(`${source}: keyframes[${n}]: needs t and a position of 3 finite numbers`);
      }
      const m = worldFromCamHpr(rad(+(k.heading_deg ?? 0)), rad(+(k.pitch_deg ?? 0)), rad(+(k.roll_deg ?? 0)));
      return { t: Number(k.t), position: pos, quat: quatFromMatrix(m) };
    });
    for (let i = 1; i < this.keys.length; i++) {
      if (this.keys[i].t <= this.keys[i - 1].t) throw new Error(`${source}: keyframes: times must increase strictly`);
    }
    this.fovYDeg = Number(obj.fov_y_deg ?? 60);
    this.fps = Number(obj.fps ?? 30);
  }

  get start() { return this.keys[0].t; }
  get duration() { return this.keys[this.keys.length - 1].t - this.keys[0].t; }

  frameTimes(fps = this.fps) {
    const n = Math.floor(this.duration * fps + 1e-9) + 1;
    return Array.from({ length: n }, (_, i) => this.start + i / fps);
  }

  tangent(i) {
    const ks = this.keys;
    const lo = Math.max(i - 1, 0);
    const hi = Math.min(i + 1, ks.length - 1);
    return ks[hi].position.map((v, c) => (v - ks[lo].position[c]) / (ks[hi].t - ks[lo].t));
  }

  sample(t) {
    const ks = this.keys;
    const cam = (p, q) => new Camera(p, matrixFromQuat(q), this.fovYDeg);
    if (ks.length === 1 || t <= ks[0].t) return cam(ks[0].position, ks[0].quat);
    if (t >= ks[ks.length - 1].t) return cam(ks[ks.length - 1].position, ks[ks.length - 1].quat);
    let i = 0;
    while (i + 1 < ks.length && ks[i + 1].t <= t) i++;
    const h = ks[i + 1].t - ks[i].t;
    const u = (t - ks[i].t) / h;
    const [m0, m1] = [this.tangent(i), this.tangent(i + 1)];
    const h00 = 2 * u ** 3 - 3 * u ** 2 + 1;
    const h10 = u ** 3 - 2 * u ** 2 + u;
    const h01 = -2 * u ** 3 + 3 * u ** 2;
    const h11 = u ** 3 - u ** 2;
    const pos = [0, 1, 2].map((c) => h00 * ks[i].position[c] + h10 * h * m0[c] + h01 * ks[i + 1].position[c] + h11 * h * m1[c]);
    return cam(pos, slerp(ks[i].quat, ks[i + 1].quat, u));
  }
}
