// Streaming the views: decode in Web Workers, a bounded number of texture layers uploaded
// per frame, an LRU of GPU slots, requests cancelled once no longer wanted.
//
// A view (grid point × variant, key "index:variant") goes wanted → loading (a worker
// fetches and decodes it) → ready (its RGBA block waits in memory, at most `readyMax`
// of them) → uploading (its slot takes up to `layersPerFrame` of its 6 layers a frame)
// → resident (the blend may use it). A file that cannot be fetched or decoded makes its
// view bad: one message, never retried, and the blend renormalises it away.
// Slot k of the TEXTURE_2D_ARRAY is layers 6k…6k+5 (faces +X −X +Y −Y +Z −Z), the
// desktop's layout (online_viewer/slots.py): WebGL2 has no cube-map arrays.
export class ViewStore {
  constructor(gl, manifest, opts) {
    this.gl = gl;
    this.m = manifest;
    this.opts = opts;
    const s = manifest.faceSize;
    const maxLayers = gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS);
    const perSlot = 6 * s * s * 4;
    this.nSlots = Math.max(2, Math.min(opts.slots, Math.floor(maxLayers / 6), Math.floor(2 ** 30 / perSlot)));
    this.texture = gl.createTexture();
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.texture);
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.RGBA8, s, s, 6 * this.nSlots);
    for (const [p, v] of [[gl.TEXTURE_MIN_FILTER, gl.LINEAR], [gl.TEXTURE_MAG_FILTER, gl.LINEAR],
      [gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE], [gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE]]) gl.texParameteri(gl.TEXTURE_2D_ARRAY, p, v);
    this.views = new Map(); // key → {state, slot, rgba, layers, job, used, error}
    this.free = Array.from({ length: this.nSlots }, (_, i) => i);
    this.workers = Array.from({ length: opts.workers }, () => {
      const w = new Worker(opts.workerUrl, { type: "module" });
      w.onmessage = (ev) => this.onDecoded(ev.data);
      return w;
    });
    this.jobs = new Map(); // job id → key
    this.nextJob = 1;
    this.wish = [];
    this.frame = 0;
    this.stats = { requested: 0, decoded: 0, cancelled: 0, bad: 0, uploads: 0, layers: 0, bytes: 0, decodeMs: 0 };
    this.onBad = opts.onBad ?? (() => {});
  }

  key(index, variant) { return `${index}:${variant}`; }
  state(key) { return this.views.get(key)?.state ?? "absent"; }
  resident(key) { return this.state(key) === "resident"; }
  slot(key) { return this.views.get(key)?.slot; }
  isBad(key) { return this.state(key) === "bad"; }
  residentKeys() { return [...this.views].filter(([, v]) => v.state === "resident").map(([k]) => k); }

  /** Replace the wish list (most urgent first): start fetches, cancel the unwanted ones. */
  want(keys) {
    this.wish = [...new Set(keys)];
    const wished = new Set(this.wish);
    for (const [id, key] of this.jobs) {
      if (!wished.has(key)) {
        this.workers[id % this.workers.length].postMessage({ cancel: id });
        this.jobs.delete(id);
        this.views.delete(key);
        this.stats.cancelled++;
      }
    }
    const readyKeys = [...this.views].filter(([k, v]) => v.state === "ready" && !wished.has(k));
    for (const [k] of readyKeys.slice(0, Math.max(0, this.inMemoryCount() - this.opts.readyMax))) this.views.delete(k);
    for (const key of this.wish) {
      if (this.jobs.size >= this.opts.inFlight) break;
      if (!this.views.has(key)) this.start(key);
    }
  }

  /** Views decoded or being decoded, not yet on the GPU (what the ready queue bounds). */
  inMemoryCount() { let n = 0; for (const v of this.views.values()) n += v.state === "ready" || v.state === "loading"; return n; }

  start(key) {
    const [index, variant] = [Number(key.split(":")[0]), key.slice(key.indexOf(":") + 1)];
    const files = this.m.files(index, variant);
    if (!files) { this.markBad(key, `grid point ${index} has no view in variant '${variant}'`); return; }
    const id = this.nextJob++;
    const ref = (r) => ({ url: this.m.resolve(r.path), path: r.path, bytes: r.bytes, sha256: r.sha256 });
    this.jobs.set(id, key);
    this.views.set(key, { state: "loading", job: id });
    this.stats.requested++;
    this.workers[id % this.workers.length].postMessage({
      id, colour: ref(files.colour), depth: ref(files.depth), faceSize: this.m.faceSize,
      colourEncoding: this.m.colour.encoding, depthEncoding: this.m.depth.encoding, depthParams: this.m.depth.params,
      range: this.opts.depthRange, verify: this.opts.verify,
    });
  }

  onDecoded(msg) {
    const key = this.jobs.get(msg.id);
    if (key === undefined) return; // cancelled meanwhile
    this.jobs.delete(msg.id);
    if (msg.cancelled) { this.views.delete(key); return; }
    if (msg.error) { this.markBad(key, msg.error); return; }
    this.stats.decoded++;
    this.stats.bytes += msg.bytes;
    this.stats.decodeMs += msg.ms;
    this.views.set(key, { state: "ready", rgba: msg.rgba });
  }

  markBad(key, error) {
    this.views.set(key, { state: "bad", error });
    this.stats.bad++;
    this.onBad(key, error);
  }

  /** Upload ready views, required ones first, at most `layersPerFrame` layers; returns layers done. */
  upload(required) {
    this.frame++;
    for (const k of required) { const v = this.views.get(k); if (v) v.used = this.frame; }
    const order = [...new Set([...required, ...this.wish])];
    const rank = new Map(order.map((k, i) => [k, i]));
    let budget = this.opts.layersPerFrame;
    for (const key of order) {
      if (budget <= 0) break;
      const v = this.views.get(key);
      if (!v || (v.state !== "ready" && v.state !== "uploading")) continue;
      if (v.state === "ready") {
        const slot = this.takeSlot(rank.get(key), new Set(required));
        if (slot === null) break;
        Object.assign(v, { state: "uploading", slot, layers: 0 });
      }
      const n = Math.min(budget, 6 - v.layers);
      this.writeLayers(v, n);
      budget -= n;
      if (v.layers === 6) { v.state = "resident"; v.rgba = null; v.used = this.frame; this.stats.uploads++; }
    }
    return this.opts.layersPerFrame - budget;
  }

  writeLayers(v, n) {
    const gl = this.gl;
    const s = this.m.faceSize;
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const face = s * s * 4;
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, 6 * v.slot + v.layers, s, s, n, gl.RGBA, gl.UNSIGNED_BYTE,
      v.rgba.subarray(v.layers * face, (v.layers + n) * face));
    v.layers += n;
    this.stats.layers += n;
  }

  /** A free slot, or the least urgent resident view's (never a required one, never one more urgent than `rank`). */
  takeSlot(rank, required) {
    if (this.free.length) return this.free.shift();
    const wishRank = new Map(this.wish.map((k, i) => [k, i]));
    let victim = null;
    let worst = null;
    for (const [k, v] of this.views) {
      if (v.state !== "resident" || required.has(k)) continue;
      const r = wishRank.has(k) ? wishRank.get(k) : Infinity;
      const score = [r, -(v.used ?? 0)];
      if (worst === null || score[0] > worst[0] || (score[0] === worst[0] && score[1] > worst[1])) { worst = score; victim = k; }
    }
    if (victim === null || (worst[0] !== Infinity && worst[0] <= rank)) return null;
    const slot = this.views.get(victim).slot;
    this.views.delete(victim);
    return slot;
  }

  idle() { return this.jobs.size === 0 && !this.wish.some((k) => { const s = this.state(k); return s !== "resident" && s !== "bad"; }); }

  release() {
    for (const w of this.workers) w.terminate();
    this.gl.deleteTexture(this.texture);
  }
}
