// One frame of the view blend, as the desktop's online_viewer/renderer.py draws it:
// a depth-only pre-pass of the proxy mesh, the blend pass (shaders/ibr.glsl, depth test
// LEQUAL, each pixel shaded once), then the sky pass (shaders/sky.glsl) on the pixels the
// mesh left empty. One program per neighbour count (N_VIEWS = 1…8) so the loops unroll.
// With live objects (live.js), their shadow maps are drawn first; after the blend pass the
// proxy mesh is drawn again inside each object's shadow (scissored) to darken what they
// shade, then the objects themselves, before the sky.
import { colMajor, invert4 } from "./camera.js";
import { LOG_CODES } from "./depthcodes.js";
import { LivePass } from "./live.js";
import { program } from "./shaders.js";

export const MAX_VIEWS = 8;

export class Renderer {
  /** `live`: the dataset's live objects ({scene, lighting, models}, livedata.js) or null. */
  constructor(gl, manifest, mesh, opts, live = null) {
    this.gl = gl;
    this.m = manifest;
    this.opts = opts;
    this.depthProg = program(gl, "depth");
    this.progs = new Map();
    this.mesh = null;
    if (mesh) {
      this.vao = gl.createVertexArray();
      gl.bindVertexArray(this.vao);
      const vbo = gl.createBuffer();
      this.vbo = vbo;
      gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
      gl.bufferData(gl.ARRAY_BUFFER, mesh.positions, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(0);
      gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
      const ibo = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, mesh.indices, gl.STATIC_DRAW);
      gl.bindVertexArray(null);
      this.mesh = mesh;
    }
    this.emptyVao = gl.createVertexArray();
    const order = new Map(manifest.raw.points.map((p, k) => [p.index, k]));
    this.live = live ? new LivePass(gl, live, mesh ? mesh.positions : null, order, opts.liveShadowPx, opts.exactSrgb) : null;
    this.scene = { timeS: 0, variant: manifest.defaultVariant };
  }

  blendProgram(kind, n) {
    const key = `${kind}:${n}`;
    let p = this.progs.get(key);
    if (!p) {
      const defines = { N_VIEWS: n };
      if (this.opts.exactSrgb) defines.EXACT_SRGB = 1;
      if (this.opts.viewFilter === "catmull-rom") defines.CUBIC_VIEWS = 1;
      p = program(this.gl, kind, defines);
      const gl = this.gl;
      gl.useProgram(p.glo);
      const [near, far] = this.opts.depthRange;
      if (p.u.u_views) gl.uniform1i(p.u.u_views, 1);
      if (p.u.u_log_near) gl.uniform1f(p.u.u_log_near, Math.log2(near));
      if (p.u.u_log_scale) gl.uniform1f(p.u.u_log_scale, Math.log2(far / near) / LOG_CODES);
      this.progs.set(key, p);
    }
    return p;
  }

  /** Compile every program this grid can need (1…4 or 1…8 neighbours). */
  warmUp() {
    for (let n = 1; n <= (this.m.grid.is3d ? 8 : 4); n++) { this.blendProgram("ibr", n); this.blendProgram("sky", n); }
  }

  /**
   * Draw `camera` with `blend` = [[index, weight, slot], …] into the bound framebuffer of `size`;
   * `scene` = {timeS, variant}: the live objects' scene time and the probes' variant (default: the last ones).
   */
  draw(camera, blend, size, flags, scene = this.scene) {
    const gl = this.gl;
    const [w, h] = size;
    const live = this.live;
    let probe = null;
    if (live) {
      this.scene = scene;
      live.update(scene.timeS, this.mesh ? (p) => this.drawMesh(p) : null);
      probe = live.frameProbe(blend.map(([i, wt]) => [i, wt]), scene.variant);
    }
    gl.viewport(0, 0, w, h);
    gl.clearColor(0, 0, 0, 1);
    gl.clearDepth(1);
    gl.depthMask(true);
    gl.colorMask(true, true, true, true);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const n = Math.min(blend.length, MAX_VIEWS);
    if (n === 0) return;
    const clip = camera.clipFromWorld(w / h, this.opts.near, this.opts.far);
    const mvp = colMajor(clip);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    gl.disable(gl.CULL_FACE);
    if (this.mesh) {
      gl.bindVertexArray(this.vao);
      gl.depthFunc(gl.LESS);
      if (this.opts.depthPrepass) {
        gl.colorMask(false, false, false, false);
        gl.useProgram(this.depthProg.glo);
        gl.uniformMatrix4fv(this.depthProg.u.u_clip_from_world, false, mvp);
        gl.drawElements(gl.TRIANGLES, this.mesh.indices.length, gl.UNSIGNED_INT, 0);
        gl.colorMask(true, true, true, true);
        gl.depthFunc(gl.LEQUAL);
      }
      const ibr = this.blendProgram("ibr", n);
      gl.useProgram(ibr.glo);
      this.setBlend(ibr, blend, n, flags);
      gl.uniformMatrix4fv(ibr.u.u_clip_from_world, false, mvp);
      this.drawMesh(ibr);
      if (live) live.shadeReceivers(clip, mvp, camera.position, probe, this.mesh, this.vbo, size);
    }
    if (live) live.draw(mvp, probe);
    gl.depthFunc(gl.LEQUAL);
    const sky = this.blendProgram("sky", n);
    gl.useProgram(sky.glo);
    this.setBlend(sky, blend, n, flags);
    gl.uniformMatrix4fv(sky.u.u_world_from_clip, false, colMajor(invert4(clip)));
    gl.uniform3f(sky.u.u_eye, ...camera.position);
    gl.bindVertexArray(this.emptyVao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindVertexArray(null);
    gl.depthFunc(gl.LESS);
  }

  /** The proxy mesh drawn with the program in use. */
  drawMesh() {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.drawElements(gl.TRIANGLES, this.mesh.indices.length, gl.UNSIGNED_INT, 0);
  }

  setBlend(p, blend, n, flags) {
    const gl = this.gl;
    const centres = new Float32Array(3 * n);
    const weights = new Float32Array(n);
    const layers = new Float32Array(n);
    blend.slice(0, n).forEach(([index, w, slot], k) => {
      centres.set(this.m.grid.position(index), 3 * k);
      weights[k] = w;
      layers[k] = 6 * slot;
    });
    const u = p.u;
    if (u.u_centre) gl.uniform3fv(u.u_centre, centres);
    if (u.u_weight) gl.uniform1fv(u.u_weight, weights);
    if (u.u_layer) gl.uniform1fv(u.u_layer, layers);
    if (u.u_visibility) gl.uniform1i(u.u_visibility, flags.visibility ? 1 : 0);
    if (u.u_rel_tol) gl.uniform1f(u.u_rel_tol, this.opts.relTol);
    if (u.u_abs_tol) gl.uniform1f(u.u_abs_tol, this.opts.absTol);
  }
}
