// A binary glTF 2.0 (.glb) reader for the dataset's proxy mesh: triangle primitives of
// every mesh node, node transforms applied, positions converted from glTF's Y-up axes to
// site ENU: (x, y, z)_ENU = (x, −z, y)_glTF (docs/dataset-format.md, mesh.axes).
// Only what a mesh needs (no materials, no textures); anything else is refused by name.
const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT4: 16 };
const ARRAYS = { 5120: Int8Array, 5121: Uint8Array, 5122: Int16Array, 5123: Uint16Array, 5125: Uint32Array, 5126: Float32Array };

export function parseGlb(buffer, source = "mesh.glb") {
  const fail = (why) => { throw new Error(`${source}: ${why}`); };
  const { json, bin } = glbChunks(buffer, fail);
  const accessor = (n) => readAccessor(json, bin, n, fail);
  const positions = [];
  const indices = [];
  let count = 0;
  const visit = (nodeIndex, parent) => {
    const node = json.nodes[nodeIndex];
    const m = mul(parent, nodeMatrix(node));
    if (node.mesh !== undefined) {
      for (const prim of json.meshes[node.mesh].primitives) {
        if ((prim.mode ?? 4) !== 4) continue;
        const pos = accessor(prim.attributes.POSITION);
        const n = pos.length / 3;
        for (let v = 0; v < n; v++) {
          const [x, y, z] = apply(m, pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
          positions.push(x, -z, y);
        }
        const idx = prim.indices !== undefined ? accessor(prim.indices) : Array.from({ length: n }, (_, i) => i);
        for (let i = 0; i < idx.length; i++) indices.push(idx[i] + count);
        count += n;
      }
    }
    for (const c of node.children ?? []) visit(c, m);
  };
  const scene = json.scenes?.[json.scene ?? 0];
  const roots = scene ? scene.nodes : (json.nodes ?? []).map((_, i) => i);
  for (const r of roots) visit(r, IDENTITY);
  if (indices.length === 0) fail("no triangles");
  return { positions: new Float32Array(positions), indices: new Uint32Array(indices), triangles: indices.length / 3 };
}

/** The JSON and binary chunks of a GLB (`fail(why)` throws). */
export function glbChunks(buffer, fail) {
  if (buffer.byteLength < 20) fail("too short to be a binary glTF file");
  const dv = new DataView(buffer);
  if (dv.getUint32(0, true) !== 0x46546c67) fail("not a binary glTF file (no 'glTF' magic)");
  if (dv.getUint32(4, true) !== 2) fail(`glTF version ${dv.getUint32(4, true)}, expected 2`);
  let json = null;
  let bin = null;
  for (let off = 12; off + 8 <= Math.min(buffer.byteLength, dv.getUint32(8, true));) {
    const len = dv.getUint32(off, true);
    const type = dv.getUint32(off + 4, true);
    if (off + 8 + len > buffer.byteLength) fail("truncated chunk");
    if (type === 0x4e4f534a) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, off + 8, len)));
    else if (type === 0x004e4942) bin = new Uint8Array(buffer, off + 8, len);
    off += 8 + len;
  }
  if (!json) fail("no JSON chunk");
  return { json, bin };
}

function readAccessor(json, bin, n, fail) {
  const acc = json.accessors?.[n];
  if (!acc) fail(`accessor ${n} missing`);
  const Arr = ARRAYS[acc.componentType];
  const comps = COMPONENTS[acc.type];
  if (!Arr || !comps) fail(`accessor ${n}: unsupported type ${acc.type}/${acc.componentType}`);
  if (acc.bufferView === undefined) return new Arr(acc.count * comps);
  const view = json.bufferViews[acc.bufferView];
  if (!bin) fail("no binary chunk");
  const start = bin.byteOffset + (view.byteOffset ?? 0) + (acc.byteOffset ?? 0);
  const stride = view.byteStride ?? 0;
  const size = Arr.BYTES_PER_ELEMENT * comps;
  if (start - bin.byteOffset + (acc.count - 1) * (stride || size) + size > bin.byteLength) fail(`accessor ${n} runs past the buffer`);
  if (!stride || stride === size) {
    const bytes = bin.buffer.slice(start, start + acc.count * size);
    return new Arr(bytes);
  }
  const out = new Arr(acc.count * comps);
  for (let i = 0; i < acc.count; i++) {
    out.set(new Arr(bin.buffer.slice(start + i * stride, start + i * stride + size)), i * comps);
  }
  return out;
}

const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]; // column-major, as glTF

function nodeMatrix(node) {
  if (node.matrix) return node.matrix;
  const [tx, ty, tz] = node.translation ?? [0, 0, 0];
  const [x, y, z, w] = node.rotation ?? [0, 0, 0, 1];
  const [sx, sy, sz] = node.scale ?? [1, 1, 1];
  return [
    (1 - 2 * (y * y + z * z)) * sx, 2 * (x * y + z * w) * sx, 2 * (x * z - y * w) * sx, 0,
    2 * (x * y - z * w) * sy, (1 - 2 * (x * x + z * z)) * sy, 2 * (y * z + x * w) * sy, 0,
    2 * (x * z + y * w) * sz, 2 * (y * z - x * w) * sz, (1 - 2 * (x * x + y * y)) * sz, 0,
    tx, ty, tz, 1,
  ];
}

function mul(a, b) {
  const out = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) out[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return out;
}

function apply(m, x, y, z) {
  return [m[0] * x + m[4] * y + m[8] * z + m[12], m[1] * x + m[5] * y + m[9] * z + m[13], m[2] * x + m[6] * y + m[10] * z + m[14]];
}
