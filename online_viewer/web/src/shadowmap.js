// The sun's shadow maps of the live objects (docs/live-objects.md), the pure parts of
// online_viewer/live/render.py: the light frame and its orthographic frustum, the WebGL2
// depth textures (DEPTH_COMPONENT24, compared LEQUAL, LINEAR: a 2 × 2 PCF per tap,
// clamped to the edge), and the screen rectangles that hold each object's shadow (the
// receive pass is scissored to them; online_viewer/live/shadows.py). Matrices are
// row-major flat arrays, m[4 * row + col].

export const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const unit = (v) => { const n = Math.sqrt(dot(v, v)); return v.map((x) => x / n); };

/** Two unit vectors completing the sun direction s to a right-handed frame (u, v, −s). */
export function lightBasis(s) {
  const up = Math.abs(s[2]) < 0.99 ? [0, 0, 1] : [0, 1, 0];
  const ms = s.map((x) => -x);
  const u = unit(cross(up, ms));
  return [u, cross(ms, u)];
}

/** Row-major orthographic NDC-from-world of the sun: light x, y in [lo, hi], depth along −s in [zLo, zHi] → [−1, 1]. */
export function lightFromWorld(s, lo, hi, zLo, zHi, [u, v]) {
  const rows = [u, v, s.map((x) => -x)];
  const scale = [2 / (hi[0] - lo[0]), 2 / (hi[1] - lo[1]), 2 / (zHi - zLo)];
  const off = [-(hi[0] + lo[0]) / (hi[0] - lo[0]), -(hi[1] + lo[1]) / (hi[1] - lo[1]), -(zHi + zLo) / (zHi - zLo)];
  const m = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1];
  for (let r = 0; r < 3; r++) {
    for (let c = 0; c < 3; c++) m[4 * r + c] = scale[r] * rows[r][c];
    m[4 * r + 3] = off[r];
  }
  return m;
}

/** Column-major Float32Array of a row-major flat 4×4 (for uniformMatrix4fv). */
export function colMajor16(m) {
  const out = new Float32Array(16);
  for (let r = 0; r < 4; r++) for (let c = 0; c < 4; c++) out[4 * c + r] = m[4 * r + c];
  return out;
}

/** A depth texture (bound on `unitNo`) and its framebuffer, cleared to 1. */
export function depthMap(gl, size, unitNo) {
  const tex = gl.createTexture();
  gl.activeTexture(gl.TEXTURE0 + unitNo);
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texStorage2D(gl.TEXTURE_2D, 1, gl.DEPTH_COMPONENT24, size, size);
  for (const [p, v] of [[gl.TEXTURE_MIN_FILTER, gl.LINEAR], [gl.TEXTURE_MAG_FILTER, gl.LINEAR],
    [gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE], [gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE],
    [gl.TEXTURE_COMPARE_MODE, gl.COMPARE_REF_TO_TEXTURE], [gl.TEXTURE_COMPARE_FUNC, gl.LEQUAL]]) gl.texParameteri(gl.TEXTURE_2D, p, v);
  const fbo = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
  gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.TEXTURE_2D, tex, 0);
  gl.depthMask(true);
  gl.clearDepth(1);
  gl.clear(gl.DEPTH_BUFFER_BIT); // nothing blocks the sun until drawn (a dataset without a mesh)
  gl.activeTexture(gl.TEXTURE1);
  return { tex, fbo };
}

/**
 * Scissor rectangles [x, y, w, h] holding every object's shadow on screen: its box (world
 * corners) and the box swept along −sun to 3 m below it, projected by the row-major
 * clip_from_world; overlapping ones merged (a pixel is darkened once); none for a volume
 * behind the camera, the whole screen for one across its plane.
 */
export function screenRects(boxes, sun, clip, [w, h]) {
  const rects = [];
  for (const corners of boxes) {
    const zMin = Math.min(...corners.map((c) => c[2]));
    const swept = corners.map((c) => {
      const drop = Math.min((c[2] - zMin + 3) / Math.max(sun[2], 0.05), 500);
      return c.map((x, k) => x - drop * sun[k]);
    });
    const pts = [...corners, ...swept].map((p) => clip.map((row) => row[0] * p[0] + row[1] * p[1] + row[2] * p[2] + row[3]));
    if (pts.some((q) => q[3] <= 1e-6)) return [[0, 0, w, h]];
    const ndc = pts.map((q) => [q[0] / q[3], q[1] / q[3]]);
    const size = [w, h];
    const lo = [0, 1].map((k) => Math.min(Math.max(Math.floor((Math.min(...ndc.map((q) => q[k])) * 0.5 + 0.5) * size[k]) - 2, 0), size[k]));
    const hi = [0, 1].map((k) => Math.min(Math.max(Math.ceil((Math.max(...ndc.map((q) => q[k])) * 0.5 + 0.5) * size[k]) + 2, 0), size[k]));
    if (hi[0] > lo[0] && hi[1] > lo[1]) rects.push([...lo, ...hi]);
  }
  return merged(rects).map(([a, b, c, d]) => [a, b, c - a, d - b]);
}

/** Rectangles [x0, y0, x1, y1] with overlapping ones replaced by their bounding box until none overlap. */
function merged(rects) {
  const out = rects.map((r) => [...r]);
  for (let again = true; again;) {
    again = false;
    for (let i = 0; i < out.length && !again; i++) {
      for (let j = i + 1; j < out.length; j++) {
        const [a, b] = [out[i], out[j]];
        if (a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]) {
          out[i] = [Math.min(a[0], b[0]), Math.min(a[1], b[1]), Math.max(a[2], b[2]), Math.max(a[3], b[3])];
          out.splice(j, 1);
          again = true;
          break;
        }
      }
    }
  }
  return out;
}
