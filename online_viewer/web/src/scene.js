// The live scene file (live.json, format mrgrid-live version 1; docs/live-objects.md), the
// twin of online_viewer/live/scene.py: `parseScene` checks it and names what is wrong;
// `placement(object, t)` gives an object's world_from_model (row-major Float64Array(16))
// and animation clock at scene time t: T(position) · Rz(heading) · S(scale) · GLTF_TO_ENU.
import { mul4, pyMod } from "./pose.js";

export const FORMAT = "mrgrid-live";
export const VERSION = 1;
const LOOPS = ["cycle", "pingpong", "once"];
/** glTF (x, y, z) → ENU (x, −z, y). */
export const GLTF_TO_ENU4 = Float64Array.from([1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1]);

const has = (d, k) => Object.prototype.hasOwnProperty.call(d, k);
const isObject = (v) => v !== null && typeof v === "object" && !Array.isArray(v);

function num(src, where, v, lo = null) {
  if (typeof v !== "number" || !Number.isFinite(v)) throw new Error(`${src}: ${where}: ${JSON.stringify(v)} is not a finite number`);
  if (lo !== null && v <= lo) throw new Error(`${src}: ${where}: ${v} must be > ${lo}`);
  return v;
}

function points(src, where, v, least) {
  if (!Array.isArray(v) || v.length < least || v.some((p) => !Array.isArray(p) || p.length !== 3)) {
    throw new Error(least > 1 ? `${src}: ${where}: expected a list of [east, north, up] (${least}+ points)`
      : `${src}: ${where}: expected [east, north, up]`);
  }
  return v.map((p) => p.map((x) => num(src, where, x)));
}

function object(src, i, d, models) {
  const where = `objects[${i}]`;
  if (!isObject(d)) throw new Error(`${src}: ${where}: expected an object`);
  if (typeof d.model !== "string" || !has(models, d.model)) {
    throw new Error(`${src}: ${where}.model: ${JSON.stringify(d.model)} is not one of the scene's models (${Object.keys(models).join(", ")})`);
  }
  const o = {
    name: String(d.name || `object${i}`), model: d.model, points: [[0, 0, 0]], headingDeg: 0, speed: 1, loop: "cycle", startS: 0,
    animation: d.animation ?? null, animationSpeed: num(src, `${where}.animation_speed`, d.animation_speed ?? 1),
    scale: num(src, `${where}.scale`, d.scale ?? 1, 0),
  };
  if (has(d, "path")) {
    const p = d.path;
    if (!isObject(p)) throw new Error(`${src}: ${where}.path: expected an object`);
    o.points = points(src, `${where}.path.points`, p.points, 2);
    o.speed = num(src, `${where}.path.speed_m_s`, p.speed_m_s ?? 1, 0);
    o.startS = num(src, `${where}.path.start_s`, p.start_s ?? 0);
    o.loop = p.loop ?? "cycle";
    if (!LOOPS.includes(o.loop)) throw new Error(`${src}: ${where}.path.loop: ${JSON.stringify(o.loop)} is not one of ${LOOPS.join(", ")}`);
  } else if (has(d, "position")) {
    o.points = points(src, `${where}.position`, [d.position], 1);
    o.headingDeg = num(src, `${where}.heading_deg`, d.heading_deg ?? 0);
  } else {
    throw new Error(`${src}: ${where}: needs a 'position' or a 'path'`);
  }
  return o;
}

/** The live scene of the parsed JSON `d` of `source` ({models: name → path, objects}); errors name the file and field. */
export function parseScene(d, source) {
  if (!isObject(d) || d.format !== FORMAT) throw new Error(`${source}: not a live scene: expected "format": "${FORMAT}"`);
  if (d.version !== VERSION) throw new Error(`${source}: live scene version ${JSON.stringify(d.version)}; this viewer reads version ${VERSION}`);
  const models = d.models;
  if (!isObject(models) || !Object.values(models).every((v) => typeof v === "string")) {
    throw new Error(`${source}: models: expected an object of name → model path`);
  }
  const objects = d.objects ?? [];
  if (!Array.isArray(objects)) throw new Error(`${source}: objects: expected a list`);
  return { source, models: { ...models }, objects: objects.map((o, i) => object(source, i, o, models)) };
}

const sub = (a, b) => a.map((v, i) => v - b[i]);

/** ENU position and heading (degrees) of object `o` at scene time `t`. */
export function positionHeading(o, t) {
  const pts = o.points;
  if (pts.length === 1) return [[...pts[0]], o.headingDeg];
  const line = o.loop === "cycle" && pts.length > 2 ? [...pts, pts[0]] : pts;
  const seg = line.slice(1).map((p, k) => Math.sqrt(sub(p, line[k]).reduce((a, v) => a + v * v, 0)));
  const total = seg.reduce((a, b) => a + b, 0);
  let s = Math.max(0, t - o.startS) * o.speed;
  let backwards = false;
  if (o.loop === "once" || total <= 0) {
    s = Math.min(s, total);
  } else if (o.loop === "cycle") {
    s = pyMod(s, total);
  } else {
    s = pyMod(s, 2 * total);
    backwards = s > total;
    if (backwards) s = 2 * total - s;
  }
  let k = 0;
  for (let acc = 0; k < seg.length; k++) { acc += seg[k]; if (acc > s) break; } // searchsorted(cumsum, s, "right")
  k = Math.min(k, seg.length - 1);
  const s0 = seg.slice(0, k).reduce((a, b) => a + b, 0);
  const u = seg[k] > 0 ? (s - s0) / seg[k] : 0;
  const step = sub(line[k + 1], line[k]);
  const d = backwards ? step.map((v) => -v) : step;
  return [line[k].map((v, i) => v + u * step[i]), pyMod(Math.atan2(d[0], -d[1]) * (180 / Math.PI), 360)];
}

/** [world_from_model, animation time] of object `o` at scene time `t`. */
export function placement(o, t) {
  const [pos, heading] = positionHeading(o, t);
  const h = heading * (Math.PI / 180);
  const [c, s] = [Math.cos(h), Math.sin(h)];
  const m = Float64Array.from([o.scale * c, -o.scale * s, 0, pos[0], o.scale * s, o.scale * c, 0, pos[1], 0, 0, o.scale, pos[2], 0, 0, 0, 1]);
  return [mul4(m, GLTF_TO_ENU4), Math.max(0, t) * o.animationSpeed];
}
