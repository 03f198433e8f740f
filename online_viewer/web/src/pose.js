// A glTF model posed at a time, the twin of online_viewer/live/pose.py: node animation
// sampled (LINEAR with slerp for rotations, STEP, CUBICSPLINE Hermite with the tangents
// scaled by the key interval; clamped to the keys, looping over the animation's duration),
// the hierarchy composed from the scene's roots, skins applied on the CPU (linear blend:
// Σ w_i · G(joint_i) · IBM_i, the mesh node's own transform not applied; normals by the
// blended 3 × 3), an unskinned node's normals by its inverse transpose. Matrices are
// row-major Float64Array(16), m[4 * row + col].

/** Python's float `a % b` (the result takes the divisor's sign). */
export function pyMod(a, b) {
  const r = a % b;
  return r !== 0 && (r < 0) !== (b < 0) ? r + b : r;
}

export function mul4(a, b) {
  const out = new Float64Array(16);
  for (let r = 0; r < 4; r++) {
    for (let c = 0; c < 4; c++) {
      out[4 * r + c] = a[4 * r] * b[c] + a[4 * r + 1] * b[4 + c] + a[4 * r + 2] * b[8 + c] + a[4 * r + 3] * b[12 + c];
    }
  }
  return out;
}

export const eye4 = () => Float64Array.from([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

/** T · R · S of translation t, unit quaternion r (x, y, z, w) and scale s. */
export function trsMatrix(t, q, s) {
  const n = Math.max(Math.hypot(q[0], q[1], q[2], q[3]), 1e-12);
  const [x, y, z, w] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
  const r = [
    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
  ];
  const m = eye4();
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) m[4 * i + j] = r[i][j] * s[j];
    m[4 * i + 3] = t[i];
  }
  return m;
}

function normalised(q) {
  const n = Math.max(Math.hypot(...q), 1e-12);
  return q.map((v) => v / n);
}

function slerp(a, b, u) {
  let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  if (dot < 0) { b = b.map((v) => -v); dot = -dot; }
  let q;
  if (dot > 0.9995) {
    q = a.map((v, k) => v + u * (b[k] - v));
  } else {
    const th = Math.acos(dot);
    q = a.map((v, k) => (Math.sin((1 - u) * th) * v + Math.sin(u * th) * b[k]) / Math.sin(th));
  }
  const n = Math.hypot(...q);
  return q.map((v) => v / n);
}

/** The channel's value at time `t` (clamped to its keys), as an array. */
export function sampleChannel(ch, t) {
  const { times, width: w } = ch;
  const cubic = ch.interpolation === "CUBICSPLINE";
  const at = (k, part = 1) => Array.from(ch.values.subarray((cubic ? 3 * k + part : k) * w, (cubic ? 3 * k + part : k) * w + w));
  const last = times.length - 1;
  if (t <= times[0] || times.length === 1) return at(0);
  if (t >= times[last]) return at(last);
  let k = 0;
  while (k + 1 < last && times[k + 1] <= t) k++; // the last key at or before t
  const dt = times[k + 1] - times[k];
  const u = dt > 0 ? (t - times[k]) / dt : 0;
  let out;
  if (ch.interpolation === "STEP") {
    out = at(k);
  } else if (cubic) {
    const [p0, m0, p1, m1] = [at(k), at(k, 2).map((v) => v * dt), at(k + 1), at(k + 1, 0).map((v) => v * dt)];
    const [u2, u3] = [u * u, u * u * u];
    out = p0.map((_, i) => (2 * u3 - 3 * u2 + 1) * p0[i] + (u3 - 2 * u2 + u) * m0[i] + (-2 * u3 + 3 * u2) * p1[i] + (u3 - u2) * m1[i]);
  } else if (ch.path === "rotation") {
    return slerp(at(k), at(k + 1), u);
  } else {
    const [a, b] = [at(k), at(k + 1)];
    out = a.map((v, i) => (1 - u) * v + u * b[i]);
  }
  return ch.path === "rotation" ? normalised(out) : out;
}

/** Each node's local matrix at time `t` (the animation looping; null: the rest pose). */
export function localMatrices(model, animation, t) {
  const trs = model.nodes.map((n) => [n.translation, n.rotation, n.scale]);
  if (animation && animation.channels.length) {
    const dur = animation.duration;
    const tt = dur > 0 ? pyMod(t, dur) : 0;
    const slot = { translation: 0, rotation: 1, scale: 2 };
    for (const ch of animation.channels) trs[ch.node][slot[ch.path]] = sampleChannel(ch, tt);
  }
  return model.nodes.map((n, i) => n.matrix ?? trsMatrix(...trs[i]));
}

/** Each node's model-space matrix (parents first from the scene's roots). */
export function globalMatrices(model, local) {
  const out = model.nodes.map(() => eye4());
  const stack = model.roots.map((r) => [r, eye4()]);
  while (stack.length) {
    const [i, parent] = stack.pop();
    out[i] = mul4(parent, local[i]);
    for (const c of model.nodes[i].children) stack.push([c, out[i]]);
  }
  return out;
}

function drawnNodes(model) {
  const seen = [];
  const stack = [...model.roots];
  while (stack.length) {
    const i = stack.pop();
    seen.push(i);
    stack.push(...model.nodes[i].children);
  }
  return seen.sort((a, b) => a - b).filter((i) => model.nodes[i].mesh !== null);
}

/** Inverse transpose of the 3×3 of m (9 numbers, row-major); m itself when singular. */
function normalMatrix(m) {
  const [a, b, c, d, e, f, g, h, i] = m;
  const cof = [e * i - f * h, f * g - d * i, d * h - e * g, c * h - b * i, a * i - c * g, b * g - a * h,
    b * f - c * e, c * d - a * f, a * e - b * d];
  const det = a * cof[0] + b * cof[1] + c * cof[2];
  return Math.abs(det) > 1e-12 ? cof.map((v) => v / det) : m;
}

const top3 = (m) => [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];

/** Every drawn primitive's vertices in the model's space at time `t`: [{mesh, primitive, positions, normals}]. */
export function pose(model, animation, t) {
  const g = globalMatrices(model, localMatrices(model, animation, t));
  const posed = [];
  for (const i of drawnNodes(model)) {
    const node = model.nodes[i];
    const joints = node.skin === null ? null
      : model.skins[node.skin].joints.map((j, k) => mul4(g[j], model.skins[node.skin].inverseBind[k]));
    model.meshes[node.mesh].forEach((prim, k) => {
      const n = prim.positions.length / 3;
      const positions = new Float32Array(3 * n);
      const normals = new Float32Array(3 * n);
      const skinned = joints !== null && prim.joints !== null && prim.weights !== null;
      let m = g[i];
      let nm = normalMatrix(top3(m));
      for (let v = 0; v < n; v++) {
        if (skinned) {
          m = new Float64Array(12);
          for (let q = 0; q < 4; q++) {
            const w = prim.weights[4 * v + q];
            const jm = joints[Math.min(Math.max(prim.joints[4 * v + q], 0), joints.length - 1)];
            for (let e = 0; e < 12; e++) m[e] += w * jm[e];
          }
          nm = top3(m); // the blended 3 × 3 (rotations: their own inverse transpose)
        }
        const [x, y, z] = [prim.positions[3 * v], prim.positions[3 * v + 1], prim.positions[3 * v + 2]];
        const [nx, ny, nz] = [prim.normals[3 * v], prim.normals[3 * v + 1], prim.normals[3 * v + 2]];
        const p = [0, 1, 2].map((r) => m[4 * r] * x + m[4 * r + 1] * y + m[4 * r + 2] * z + m[4 * r + 3]);
        const o = [0, 1, 2].map((r) => nm[3 * r] * nx + nm[3 * r + 1] * ny + nm[3 * r + 2] * nz);
        const len = Math.max(Math.hypot(o[0], o[1], o[2]), 1e-12);
        positions.set(p, 3 * v);
        normals.set(o.map((c) => c / len), 3 * v);
      }
      posed.push({ mesh: node.mesh, primitive: k, positions, normals });
    });
  }
  return posed;
}

/** The model-space bounds [min, max] of posed primitives. */
export function bounds(posed) {
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (const p of posed) {
    for (let v = 0; v < p.positions.length; v += 3) {
      for (let c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], p.positions[v + c]); hi[c] = Math.max(hi[c], p.positions[v + c]); }
    }
  }
  return lo[0] === Infinity ? [[0, 0, 0], [0, 0, 0]] : [lo, hi];
}
