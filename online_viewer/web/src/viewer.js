// The web viewer's frame logic: which neighbours to blend (resident ones only: a view not
// yet on the GPU is renormalised away and faded in once it arrives, so no frame waits and
// none is blank once any view is resident), what to prefetch (the cells along the motion,
// then the ring around the cell, those ahead first; nothing beyond the blend's own corners while the camera
// rests), and the draw.
import { Camera } from "./camera.js";
import { Renderer } from "./renderer.js";
import { ViewStore } from "./stream.js";

export const DEFAULTS = {
  near: 0.5, far: 20000, relTol: 0.04, absTol: 0.25, depthRange: [1, 4096], depthPrepass: true, exactSrgb: false,
  viewFilter: "catmull-rom",
  slots: 0, workers: 2, inFlight: 4, readyMax: 8, layersPerFrame: 6, lookaheadS: 1.5, fadeMs: 200, verify: false,
  liveShadowPx: 2048,
};

export class Viewer {
  /** `live`: the dataset's live objects (livedata.js) or null. */
  constructor(gl, manifest, mesh, opts, live = null) {
    this.gl = gl;
    this.m = manifest;
    this.opts = { ...DEFAULTS, ...opts };
    if (!this.opts.slots) this.opts.slots = manifest.grid.is3d ? 32 : 16;
    this.renderer = new Renderer(gl, manifest, mesh, this.opts, live);
    /** Scene time of the live objects, seconds: the sum of the frames' dt unless set. */
    this.liveTime = 0;
    this.store = new ViewStore(gl, manifest, this.opts);
    this.variant = manifest.defaultVariant;
    this.flags = { visibility: true, nearestOnly: false };
    const [lo, hi] = manifest.grid.bounds();
    this.camera = Camera.looking([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]], 0, -15);
    this.velocity = [0, 0, 0];
    this.lastPos = null;
    this.since = new Map(); // key → time it became resident (fade-in)
    this.info = { blend: [], cell: [0, 0, 0], waiting: 0 };
  }

  key(i) { return this.store.key(i, this.variant); }
  usable(i) { return this.m.points.has(i) && !this.store.isBad(this.key(i)); }

  /** Wanted views, most urgent first (see the module comment). */
  wishList(p, moving) {
    const g = this.m.grid;
    const keys = [];
    const corners = (q) => {
      const c = g.cell(q);
      return c.indices.map((i, n) => [i, c.weights[n]]).filter(([, w]) => w > 0).sort((a, b) => b[1] - a[1]).map(([i]) => i);
    };
    keys.push(...corners(p));
    if (moving) {
      for (let s = 1; s <= 6; s++) {
        const t = (this.opts.lookaheadS * s) / 6;
        keys.push(...corners(p.map((v, c) => v + this.velocity[c] * t)));
      }
      keys.push(...this.ring(p));
    }
    return [...new Set(keys)].filter((i) => this.usable(i)).map((i) => this.key(i));
  }

  ring(p) {
    const g = this.m.grid;
    const c = g.cell(p);
    const [i0, j0, k0] = c.base;
    const q = g.clamp(p);
    const speed = Math.hypot(...this.velocity);
    const out = [];
    for (const k of new Set(g.is3d ? [k0, Math.min(k0 + 1, g.nz - 1)] : [0])) {
      for (let j = Math.max(j0 - 1, 0); j < Math.min(j0 + 3, g.ny); j++) {
        for (let i = Math.max(i0 - 1, 0); i < Math.min(i0 + 3, g.nx); i++) {
          const idx = g.index(i, j, k);
          const d = g.position(idx).map((v, c) => v - q[c]);
          const dist = Math.hypot(...d);
          const ahead = speed > 0 && dist > 0 ? (d[0] * this.velocity[0] + d[1] * this.velocity[1] + d[2] * this.velocity[2]) / (dist * speed) : 0;
          out.push([dist * (1 - 0.5 * ahead), idx]); // nearest first, those the camera heads for before those behind
        }
      }
    }
    return out.sort((a, b) => a[0] - b[0]).map(([, i]) => i);
  }

  /** CPU part of a frame: motion, wishes, uploads, and the blend of resident views. */
  prepare(dt, now, fade = true) {
    const p = this.camera.position;
    if (this.lastPos && dt > 0) {
      this.velocity = this.velocity.map((v, c) => 0.7 * v + (0.3 * (p[c] - this.lastPos[c])) / dt);
    }
    this.lastPos = [...p];
    const moving = Math.hypot(...this.velocity) > 0.05;
    const cell = this.m.grid.cell(p);
    // The views the desktop would blend here (bad or missing corners renormalised away,
    // else the nearest usable point): required, fetched first.
    const required = this.m.grid.blend(p, (i) => this.usable(i), this.m.points.keys()).map(([i]) => this.key(i));
    const wish = [...required, ...this.wishList(p, moving)];
    this.store.want(wish);
    this.store.upload(required);
    for (const k of this.store.residentKeys()) if (!this.since.has(k)) this.since.set(k, now);
    for (const k of this.since.keys()) if (!this.store.resident(k)) this.since.delete(k);
    const resident = (i) => this.usable(i) && this.store.resident(this.key(i));
    const candidates = this.store.residentKeys().filter((k) => k.endsWith(`:${this.variant}`)).map((k) => Number(k.split(":")[0]));
    let blend = this.m.grid.blend(p, resident, candidates);
    const standsIn = blend.length === 1 && !required.includes(this.key(blend[0][0]));
    if (this.flags.nearestOnly && blend.length) blend = [[blend[0][0], 1]];
    blend = this.fade(blend, now, fade);
    if (standsIn) this.standin = blend[0][0];
    else blend = this.fadeOutStandin(blend, now, fade);
    this.info = { blend, cell: cell.base, waiting: required.filter((k) => !this.store.resident(k)).length, required };
    return this.info;
  }

  fade(blend, now, on) {
    const f = blend.map(([i, w]) => {
      if (!on) return [i, w];
      const age = now - (this.since.get(this.key(i)) ?? now);
      return [i, w * (this.opts.fadeMs > 0 ? Math.min(1, Math.max(age / this.opts.fadeMs, 0.001)) : 1)];
    });
    const total = f.reduce((s, [, w]) => s + w, 0);
    return f.map(([i, w]) => [i, w / total, this.store.slot(this.key(i))]);
  }

  /** While the wanted views fade in, the view that stood in for them fades out: no pop. */
  fadeOutStandin(blend, now, on) {
    const k = this.standin;
    if (k === undefined || !on || blend.length >= 8 || blend.some(([i]) => i === k) || !this.store.resident(this.key(k))) {
      this.standin = undefined;
      return blend;
    }
    const progress = Math.max(...blend.map(([i]) => Math.min(1, (now - (this.since.get(this.key(i)) ?? now)) / this.opts.fadeMs)));
    if (!(progress < 1)) { this.standin = undefined; return blend; }
    const out = blend.map(([i, w, slot]) => [i, w * progress, slot]);
    out.push([k, 1 - progress, this.store.slot(this.key(k))]);
    return out;
  }

  frame(size, dt, now, fade = true) {
    const info = this.prepare(dt, now, fade);
    this.liveTime += dt || 0;
    this.renderer.draw(this.camera, info.blend, size, this.flags, { timeS: this.liveTime, variant: this.variant });
    return info;
  }

  setVariant(name) {
    if (!this.m.variants.includes(name)) throw new Error(`variant '${name}' not in this dataset (${this.m.variants.join(", ")})`);
    this.variant = name;
  }

  nextVariant() {
    const v = this.m.variants;
    this.setVariant(v[(v.indexOf(this.variant) + 1) % v.length]);
    return this.variant;
  }

  release() { this.store.release(); }
}
