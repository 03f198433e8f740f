// The live-object pass of the web viewer, the twin of online_viewer/live/render.py
// (docs/live-objects.md). Per frame, driven by renderer.js:
// 1. CPU: every object placed at the scene time (scene.js) and posed (pose.js: node
//    animation, skins); the posed vertices are uploaded.
// 2. The sun's orthographic frustum is fitted round the objects' world bounds with a
//    margin, kept until an object leaves it; when it moves, the proxy mesh is drawn into
//    the static shadow map. The objects are drawn into the live shadow map every frame.
// 3. After the view blend, live_receive.glsl draws the proxy mesh again inside a scissor
//    round each object's shadow and multiplies the frame by the shadow catcher's factor
//    where the live map shades it; then live.glsl draws the objects with depth test LESS
//    against the proxy mesh's depth.
import { frameProbe, shUniform } from "./lighting.js";
import { bounds, pose } from "./pose.js";
import { placement } from "./scene.js";
import { modelAnimation } from "./gltf.js";
import { footprints, Receivers } from "./receivers.js";
import { program } from "./shaders.js";
import { colMajor16, depthMap, dot, IDENTITY, lightBasis, lightFromWorld, screenRects } from "./shadowmap.js";

/** Metres of slack round the objects' bounds in the sun's frustum (it moves less often). */
export const FRUSTUM_MARGIN_M = 12;
/** Shadow-map and texture units (the views use unit 1). */
export const LIVE_UNIT = 3;
export const STATIC_UNIT = 4;
export const TEXTURE_UNIT = 5;

export class LivePass {
  /** `live` = {scene, lighting, models} (livedata.js); `staticPositions`: the proxy mesh's ENU vertices or null. */
  constructor(gl, live, staticPositions, order, shadowSize = 2048, exactSrgb = false) {
    this.gl = gl;
    this.scene = live.scene;
    this.lighting = live.lighting;
    this.models = live.models;
    this.sun = live.lighting?.sun ?? null;
    this.order = order; // grid index → the manifest's point order (the probes' order)
    const srgb = exactSrgb ? { EXACT_SRGB: 1 } : {};
    this.prog = program(gl, "live", { N_VIEWS: 1, ...srgb });
    this.receiveProg = program(gl, "live_receive", srgb);
    this.shadowProg = program(gl, "live_shadow");
    this.size = shadowSize;
    const prev = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    this.liveMap = depthMap(gl, shadowSize, LIVE_UNIT);
    this.staticMap = depthMap(gl, shadowSize, STATIC_UNIT);
    gl.bindFramebuffer(gl.FRAMEBUFFER, prev);
    this.static = staticPositions && staticPositions.length ? staticPositions : null;
    this.box = null;
    this.light = IDENTITY;
    this.texelM = 0.1;
    this.drawn = [];
    this.boxes = [];
    this.receivers = null;
    this.gpu = new Map();
    this.textures = new Map();
  }

  /** Pose every object at scene time `t`, render the shadow maps (`drawStatic(prog)` draws the proxy mesh). */
  update(t, drawStatic) {
    const gl = this.gl;
    this.drawn = [];
    this.boxes = []; // each drawn object's world box corners, this frame
    const lo = [Infinity, Infinity, Infinity];
    const hi = [-Infinity, -Infinity, -Infinity];
    for (const o of this.scene.objects) {
      const [world, at] = placement(o, t);
      const model = this.models.get(o.model);
      const posed = pose(model, modelAnimation(model, o.animation), at);
      this.drawn.push({ name: o.model, world, posed });
      const [blo, bhi] = bounds(posed);
      const corners = [];
      for (const x of [blo[0], bhi[0]]) for (const y of [blo[1], bhi[1]]) for (const z of [blo[2], bhi[2]]) {
        const c = [0, 1, 2].map((r) => world[4 * r] * x + world[4 * r + 1] * y + world[4 * r + 2] * z + world[4 * r + 3]);
        for (let r = 0; r < 3; r++) { lo[r] = Math.min(lo[r], c[r]); hi[r] = Math.max(hi[r], c[r]); }
        corners.push(c);
      }
      this.boxes.push(corners);
    }
    if (this.sun === null || !this.drawn.length) return;
    const prev = gl.getParameter(gl.FRAMEBUFFER_BINDING);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    gl.disable(gl.CULL_FACE);
    gl.depthFunc(gl.LESS);
    gl.depthMask(true);
    this.fitFrustum(lo, hi, drawStatic);
    this.drawShadow(this.liveMap.fbo, () => this.drawObjects(this.shadowProg));
    gl.bindFramebuffer(gl.FRAMEBUFFER, prev);
  }

  fitFrustum(lo, hi, drawStatic) {
    const s = this.sun.direction;
    const [u, v] = lightBasis(s);
    const pts = [];
    for (const x of [lo[0], hi[0]]) for (const y of [lo[1], hi[1]]) for (const z of [lo[2], hi[2]]) pts.push([x, y, z]);
    const needLo = [Math.min(...pts.map((p) => dot(p, u))), Math.min(...pts.map((p) => dot(p, v)))];
    const needHi = [Math.max(...pts.map((p) => dot(p, u))), Math.max(...pts.map((p) => dot(p, v)))];
    const box = this.box;
    if (box && needLo.every((x, i) => x >= box[0][i]) && needHi.every((x, i) => x <= box[1][i])) return;
    let boxLo = needLo.map((x) => x - FRUSTUM_MARGIN_M);
    let boxHi = needHi.map((x) => x + FRUSTUM_MARGIN_M);
    const side = Math.max(boxHi[0] - boxLo[0], boxHi[1] - boxLo[1]);
    const centre = [0, 1].map((i) => 0.5 * (boxLo[i] + boxHi[i]));
    boxLo = centre.map((c) => c - side / 2);
    boxHi = centre.map((c) => c + side / 2);
    let dMin = Infinity;
    let dMax = -Infinity;
    const depth = (x, y, z) => { const d = -(x * s[0] + y * s[1] + z * s[2]); dMin = Math.min(dMin, d); dMax = Math.max(dMax, d); };
    const st = this.static;
    if (st) for (let i = 0; i < st.length; i += 3) depth(st[i], st[i + 1], st[i + 2]);
    for (const p of pts) depth(...p);
    this.light = lightFromWorld(s, boxLo, boxHi, dMin - 10, dMax + 10, [u, v]);
    this.box = [boxLo, boxHi];
    this.texelM = side / this.size;
    if (drawStatic) {
      this.drawShadow(this.staticMap.fbo, () => {
        this.gl.uniformMatrix4fv(this.shadowProg.u.u_world_from_model, false, colMajor16(IDENTITY));
        drawStatic(this.shadowProg);
      });
    }
  }

  drawShadow(fbo, draw) {
    const gl = this.gl;
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    gl.viewport(0, 0, this.size, this.size);
    gl.clearDepth(1);
    gl.clear(gl.DEPTH_BUFFER_BIT);
    gl.useProgram(this.shadowProg.glo);
    gl.uniformMatrix4fv(this.shadowProg.u.u_light_from_world, false, colMajor16(this.light));
    draw();
  }

  drawObjects(prog) {
    const gl = this.gl;
    for (const { name, world, posed } of this.drawn) {
      gl.uniformMatrix4fv(prog.u.u_world_from_model, false, colMajor16(world));
      for (const p of posed) {
        const gp = this.primitive(name, p.mesh, p.primitive);
        const data = new Float32Array(6 * (p.positions.length / 3));
        for (let v = 0, n = p.positions.length / 3; v < n; v++) {
          data.set(p.positions.subarray(3 * v, 3 * v + 3), 6 * v);
          data.set(p.normals.subarray(3 * v, 3 * v + 3), 6 * v + 3);
        }
        gl.bindBuffer(gl.ARRAY_BUFFER, gp.vbo);
        gl.bufferSubData(gl.ARRAY_BUFFER, 0, data);
        if (prog === this.prog) this.setMaterial(gp);
        gl.bindVertexArray(gp.vao);
        gl.drawElements(gl.TRIANGLES, gp.count, gl.UNSIGNED_INT, 0);
      }
    }
    gl.bindVertexArray(null);
  }

  primitive(name, mesh, k) {
    const key = `${name}\u0000${mesh}\u0000${k}`;
    let gp = this.gpu.get(key);
    if (gp) return gp;
    const gl = this.gl;
    const model = this.models.get(name);
    const prim = model.meshes[mesh][k];
    const n = prim.positions.length / 3;
    const mat = prim.material !== null ? model.materials[prim.material] : null;
    gp = { vao: gl.createVertexArray(), vbo: gl.createBuffer(), count: prim.indices.length };
    gl.bindVertexArray(gp.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gp.vbo);
    gl.bufferData(gl.ARRAY_BUFFER, 24 * n, gl.DYNAMIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 24, 0);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 24, 12);
    const uvo = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, uvo);
    gl.bufferData(gl.ARRAY_BUFFER, prim.uvs ?? new Float32Array(2 * n), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(2);
    gl.vertexAttribPointer(2, 2, gl.FLOAT, false, 0, 0);
    const ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, prim.indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    gp.colour = mat ? mat.baseColour : [0.8, 0.8, 0.8, 1];
    gp.texture = mat?.image ? this.texture(name, prim.material, mat.image) : null;
    this.gpu.set(key, gp);
    return gp;
  }

  texture(name, index, image) {
    const key = `${name}\u0000${index}`;
    if (!this.textures.has(key)) {
      const gl = this.gl;
      const tex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE0 + TEXTURE_UNIT);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
      gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
      gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, image); // row 0 = the image's top = v 0 (glTF)
      gl.generateMipmap(gl.TEXTURE_2D);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.activeTexture(gl.TEXTURE1);
      this.textures.set(key, tex);
    }
    return this.textures.get(key);
  }

  setMaterial(gp) {
    const gl = this.gl;
    const u = this.prog.u;
    gl.uniform4fv(u.u_base_colour, gp.colour);
    gl.uniform1i(u.u_has_texture, gp.texture ? 1 : 0);
    if (gp.texture) {
      gl.activeTexture(gl.TEXTURE0 + TEXTURE_UNIT);
      gl.bindTexture(gl.TEXTURE_2D, gp.texture);
      gl.activeTexture(gl.TEXTURE1);
    }
  }

  /** The lighting uniforms of live_light.glsl on `prog` (in use), for the frame's probe `sh`. */
  lightUniforms(prog, sh) {
    const gl = this.gl;
    const u = prog.u;
    const sun = this.sun;
    if (u.u_sh) gl.uniform3fv(u.u_sh, shUniform(sh));
    if (u.u_sun_rgb) gl.uniform3fv(u.u_sun_rgb, sun ? sun.irradianceRgb : [0, 0, 0]);
    if (u.u_sun_dir) gl.uniform3fv(u.u_sun_dir, sun ? sun.direction : [0, 0, 1]);
    for (const [name, unitNo] of [["u_live_depth", LIVE_UNIT], ["u_static_depth", STATIC_UNIT], ["u_texture", TEXTURE_UNIT], ["u_views", 1]]) {
      if (u[name]) gl.uniform1i(u[name], unitNo);
    }
    if (u.u_shadow_texel_m) gl.uniform1f(u.u_shadow_texel_m, this.texelM);
    if (u.u_light_from_world) gl.uniformMatrix4fv(u.u_light_from_world, false, colMajor16(this.light));
    gl.activeTexture(gl.TEXTURE0 + LIVE_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.liveMap.tex);
    gl.activeTexture(gl.TEXTURE0 + STATIC_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.staticMap.tex);
    gl.activeTexture(gl.TEXTURE1);
  }

  /**
   * Darken the bound frame where live objects shade the proxy `mesh` (positions uploaded in `vbo`;
   * `clip`: the row-major clip_from_world, `mvp` its column-major Float32Array; `size` in pixels).
   */
  shadeReceivers(clip, mvp, eye, sh, mesh, vbo, size) {
    if (this.sun === null || !this.drawn.length || !mesh) return;
    this.receivers ??= new Receivers(this.gl, mesh, vbo);
    if (!this.receivers.select(this.light, footprints(this.boxes, this.light, 2 / this.size))) return;
    const gl = this.gl;
    const prog = this.receiveProg;
    gl.useProgram(prog.glo);
    this.lightUniforms(prog, sh);
    gl.uniformMatrix4fv(prog.u.u_clip_from_world, false, mvp);
    gl.uniform3fv(prog.u.u_eye, eye);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.DST_COLOR, gl.ZERO);
    gl.depthFunc(gl.LEQUAL);
    gl.enable(gl.SCISSOR_TEST);
    for (const [x, y, w, h] of screenRects(this.boxes, this.sun.direction, clip, size)) {
      gl.scissor(x, y, w, h);
      this.receivers.draw();
    }
    gl.disable(gl.SCISSOR_TEST);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.disable(gl.BLEND);
  }

  /** The frame's (9 × 3) irradiance probe: its neighbours' probes with its blend weights. */
  frameProbe(blend, variant) { return frameProbe(this.lighting, this.order, blend, variant); }

  /** Draw the posed objects into the bound target (depth test LESS against what is there). */
  draw(clipFromWorld, sh) {
    const gl = this.gl;
    gl.useProgram(this.prog.glo);
    this.lightUniforms(this.prog, sh);
    gl.uniformMatrix4fv(this.prog.u.u_clip_from_world, false, clipFromWorld);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    this.drawObjects(this.prog);
  }
}
