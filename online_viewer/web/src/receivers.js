// The proxy triangles that can receive a live object's shadow, the twin of
// online_viewer/live/receivers.py: a receiver point lies in an object's shadow only where
// its light-space position falls inside the object's light-space footprint, so per frame
// the proxy triangles whose light-space bounding box meets a footprint are selected (their
// boxes recomputed only when the sun's frustum moves) and only they are drawn by the
// receive pass (live_receive.glsl), with the proxy's smooth vertex normals.
import { vertexNormals } from "./gltf.js";

/** Light-space uv rectangles [u0, v0, u1, v1] of objects' world box corners, widened by `margin`. */
export function footprints(boxes, light, margin) {
  return boxes.map((corners) => {
    const uv = corners.map((c) => [0, 1].map((r) => (light[4 * r] * c[0] + light[4 * r + 1] * c[1] + light[4 * r + 2] * c[2] + light[4 * r + 3]) * 0.5 + 0.5));
    return [Math.min(...uv.map((p) => p[0])) - margin, Math.min(...uv.map((p) => p[1])) - margin,
      Math.max(...uv.map((p) => p[0])) + margin, Math.max(...uv.map((p) => p[1])) + margin];
  });
}

export class Receivers {
  /** `mesh` = {positions, indices} of the proxy, `vbo` its uploaded positions. */
  constructor(gl, mesh, vbo) {
    this.gl = gl;
    this.positions = mesh.positions;
    this.faces = mesh.indices;
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, vertexNormals(mesh.positions, mesh.indices, [0, 0, 1]), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 0, 0);
    this.ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.ibo);
    gl.bindVertexArray(null);
    this.count = 0;
    this.light = null;
    this.bbox = null;
  }

  /** Keep the triangles whose light-space box meets one of `rects`; their number. */
  select(light, rects) {
    const f = this.faces;
    const n = f.length / 3;
    if (light !== this.light) {
      const p = this.positions;
      const b = new Float64Array(4 * n).fill(Infinity);
      for (let t = 0; t < n; t++) {
        b[4 * t + 2] = b[4 * t + 3] = -Infinity;
        for (let k = 0; k < 3; k++) {
          const v = 3 * f[3 * t + k];
          for (let r = 0; r < 2; r++) {
            const uv = (light[4 * r] * p[v] + light[4 * r + 1] * p[v + 1] + light[4 * r + 2] * p[v + 2] + light[4 * r + 3]) * 0.5 + 0.5;
            b[4 * t + r] = Math.min(b[4 * t + r], uv);
            b[4 * t + 2 + r] = Math.max(b[4 * t + 2 + r], uv);
          }
        }
      }
      this.bbox = b;
      this.light = light;
    }
    const b = this.bbox;
    const hit = [];
    for (let t = 0; t < n; t++) {
      if (rects.some((r) => b[4 * t] <= r[2] && b[4 * t + 2] >= r[0] && b[4 * t + 1] <= r[3] && b[4 * t + 3] >= r[1])) hit.push(t);
    }
    const data = new Uint32Array(3 * hit.length);
    hit.forEach((t, i) => data.set(f.subarray(3 * t, 3 * t + 3), 3 * i));
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    if (data.length) gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, data, gl.DYNAMIC_DRAW);
    gl.bindVertexArray(null);
    this.count = hit.length;
    return this.count;
  }

  /** Draw the selected triangles with the program in use. */
  draw() {
    if (!this.count) return;
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.drawElements(gl.TRIANGLES, 3 * this.count, gl.UNSIGNED_INT, 0);
    gl.bindVertexArray(null);
  }
}
