// Reading glTF 2.0 models (GLB, or glTF with data-URI or relative buffers) for the live
// objects: the twin of online_viewer/live/gltf.py. It keeps what the viewers draw
// (docs/live-objects.md, "What the viewers support"): triangle primitives, the node
// hierarchy, node animations (translation, rotation, scale), skins, the base colour factor
// and texture (embedded images only). Sparse accessors and non-triangle primitives are
// errors naming the file; morph targets load with a warning and are ignored.
import { glbChunks } from "./glb.js";

const ARRAYS = { 5120: Int8Array, 5121: Uint8Array, 5122: Int16Array, 5123: Uint16Array, 5125: Uint32Array, 5126: Float32Array };
const INT_MAX = { 5120: 127, 5121: 255, 5122: 32767, 5123: 65535, 5125: 4294967295 };
const WIDTH = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT2: 4, MAT3: 9, MAT4: 16 };
const TRIANGLES = 4;
const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];

/** Fetch and read the model at `url` (`source` names it in errors); resolves to a model. */
export async function loadModel(url, source, fetcher = fetch) {
  const get = async (u, what) => {
    let res;
    try {
      res = await fetcher(u);
    } catch (exc) {
      throw new Error(`${what}: cannot fetch (${exc.message})`);
    }
    if (!res.ok) throw new Error(`${what}: HTTP ${res.status}`);
    return res.arrayBuffer();
  };
  const buf = await get(url, source);
  const fail = (why) => { throw new Error(`${source}: ${why}`); };
  let json;
  let buffers;
  const head = new Uint8Array(buf, 0, Math.min(4, buf.byteLength));
  if (String.fromCharCode(...head) === "glTF") {
    const chunks = glbChunks(buf, fail);
    json = chunks.json;
    buffers = await Promise.all((json.buffers ?? []).map((b, i) => (b.uri === undefined
      ? (i === 0 && chunks.bin ? chunks.bin : fail(`buffer ${i} has no data`)) : uriBytes(b.uri, url, get))));
  } else {
    try {
      json = JSON.parse(new TextDecoder().decode(buf));
    } catch (exc) {
      fail(`not a readable glTF 2.0 file: ${exc.message}`);
    }
    buffers = await Promise.all((json.buffers ?? []).map((b, i) => (b.uri === undefined
      ? fail(`buffer ${i} has no uri`) : uriBytes(b.uri, url, get))));
  }
  if (!String(json.asset?.version ?? "").startsWith("2")) fail(`not a glTF 2.0 file (asset.version ${json.asset?.version})`);
  return readModel(json, buffers, source);
}

async function uriBytes(uri, base, get) {
  if (uri.startsWith("data:")) {
    const comma = uri.indexOf(",");
    const bin = atob(uri.slice(comma + 1));
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  return new Uint8Array(await get(new URL(uri, base).href, uri));
}

async function readModel(json, buffers, source) {
  const r = new Reader(json, buffers, source);
  const nodes = (json.nodes ?? []).map((n, i) => node(n, i));
  const scene = json.scenes?.length ? json.scenes[json.scene ?? 0] : null;
  const children = new Set(nodes.flatMap((n) => n.children));
  const roots = scene ? [...(scene.nodes ?? [])] : nodes.map((_, i) => i).filter((i) => !children.has(i));
  const animations = new Map();
  (json.animations ?? []).forEach((a, i) => animations.set(a.name || `animation${i}`, r.animation(a, i)));
  return {
    source, nodes, roots, animations,
    meshes: (json.meshes ?? []).map((m) => r.mesh(m)),
    materials: await Promise.all((json.materials ?? []).map((m) => r.material(m))),
    skins: (json.skins ?? []).map((s) => r.skin(s)),
  };
}

/** The model's animation `name` (null → none); an unknown name is an error naming the file. */
export function modelAnimation(model, name) {
  if (name === null || name === undefined) return null;
  if (!model.animations.has(name)) {
    throw new Error(`${model.source}: no animation '${name}' (it has: ${[...model.animations.keys()].join(", ") || "none"})`);
  }
  return model.animations.get(name);
}

function node(n, i) {
  let matrix = null;
  if (n.matrix && n.matrix.some((v, k) => v !== IDENTITY[k])) {
    matrix = new Float64Array(16);
    for (let r = 0; r < 4; r++) for (let c = 0; c < 4; c++) matrix[4 * r + c] = n.matrix[4 * c + r]; // column-major on disk
  }
  return {
    name: n.name || `node${i}`, children: [...(n.children ?? [])], translation: [...(n.translation ?? [0, 0, 0])],
    rotation: [...(n.rotation ?? [0, 0, 0, 1])], scale: [...(n.scale ?? [1, 1, 1])], matrix,
    mesh: n.mesh ?? null, skin: n.skin ?? null,
  };
}

class Reader {
  constructor(json, buffers, source) {
    this.json = json;
    this.buffers = buffers;
    this.source = source;
  }

  fail(why) { throw new Error(`${this.source}: ${why}`); }

  /** Accessor `index` as rows: { data (typed array, row-major), count, width }; normalised ints as floats. */
  accessor(index) {
    const acc = this.json.accessors?.[index];
    if (!acc) this.fail(`accessor ${index} missing`);
    if (acc.sparse) this.fail(`accessor ${index} is sparse, which the viewers do not read`);
    const Arr = ARRAYS[acc.componentType];
    const width = WIDTH[acc.type];
    if (!Arr || !width) this.fail(`accessor ${index}: unsupported type ${acc.type}/${acc.componentType}`);
    let out = new Arr(acc.count * width);
    if (acc.bufferView !== undefined) {
      const view = this.json.bufferViews[acc.bufferView];
      const bin = this.buffers[view.buffer];
      const size = Arr.BYTES_PER_ELEMENT * width;
      const start = (view.byteOffset ?? 0) + (acc.byteOffset ?? 0);
      const stride = view.byteStride || size;
      if (!bin || start + stride * (acc.count - 1) + size > bin.byteLength) this.fail(`accessor ${index} runs past the end of its buffer`);
      const bytes = new Uint8Array(out.buffer);
      for (let i = 0; i < acc.count; i++) bytes.set(bin.subarray(start + i * stride, start + i * stride + size), i * size);
    }
    if (acc.normalized && INT_MAX[acc.componentType]) {
      const m = INT_MAX[acc.componentType];
      out = Float32Array.from(out, (v) => Math.max(Math.fround(v / m), -1));
    }
    return { data: out, count: acc.count, width };
  }

  floats(index, Arr = Float32Array) { return Arr.from(this.accessor(index).data); }

  mesh(mesh) {
    return mesh.primitives.map((p) => {
      if ((p.mode ?? TRIANGLES) !== TRIANGLES) this.fail(`mesh '${mesh.name}' has a primitive of mode ${p.mode}; only triangles are drawn`);
      if (p.targets?.length) console.warn(`${this.source}: mesh '${mesh.name}' has morph targets; they are ignored`);
      return this.primitive(p);
    });
  }

  primitive(p) {
    const a = p.attributes ?? {};
    if (a.POSITION === undefined) this.fail("a primitive has no POSITION");
    const positions = this.floats(a.POSITION);
    const n = positions.length / 3;
    const indices = p.indices !== undefined ? Uint32Array.from(this.accessor(p.indices).data) : Uint32Array.from({ length: n }, (_, i) => i);
    const normals = a.NORMAL !== undefined ? this.floats(a.NORMAL) : vertexNormals(positions, indices);
    const uvs = a.TEXCOORD_0 !== undefined ? this.floats(a.TEXCOORD_0) : null;
    let joints = null;
    let weights = null;
    if (a.JOINTS_0 !== undefined && a.WEIGHTS_0 !== undefined) {
      joints = Int32Array.from(this.accessor(a.JOINTS_0).data);
      weights = this.floats(a.WEIGHTS_0);
      for (let v = 0; v < weights.length; v += 4) { // rows summing to 1, in float32 as numpy
        const s = Math.max(Math.fround(Math.fround(Math.fround(weights[v] + weights[v + 1]) + weights[v + 2]) + weights[v + 3]), 1e-12);
        for (let k = 0; k < 4; k++) weights[v + k] = Math.fround(weights[v + k] / s);
      }
    }
    return { positions, normals, indices, uvs, joints, weights, material: p.material ?? null };
  }

  async material(m) {
    const pbr = m.pbrMetallicRoughness;
    if (!pbr) return { baseColour: [1, 1, 1, 1], image: null };
    const tex = pbr.baseColorTexture;
    return { baseColour: [...(pbr.baseColorFactor ?? [1, 1, 1, 1])], image: tex ? await this.image(this.json.textures[tex.index].source) : null };
  }

  async image(index) {
    if (index === undefined || index === null) return null;
    const img = this.json.images[index];
    if (img.bufferView === undefined) this.fail(`image ${index} is not embedded (convert the model to GLB)`);
    const view = this.json.bufferViews[img.bufferView];
    const bytes = this.buffers[view.buffer].subarray(view.byteOffset ?? 0, (view.byteOffset ?? 0) + view.byteLength);
    try {
      return await createImageBitmap(new Blob([bytes], { type: img.mimeType ?? "image/png" }),
        { colorSpaceConversion: "none", premultiplyAlpha: "none" });
    } catch (exc) {
      return this.fail(`image ${index}: cannot decode (${exc.message})`);
    }
  }

  skin(s) {
    const n = s.joints.length;
    const inverseBind = [];
    const ibm = s.inverseBindMatrices !== undefined ? this.floats(s.inverseBindMatrices, Float64Array) : null;
    for (let k = 0; k < n; k++) {
      const m = new Float64Array(16);
      for (let r = 0; r < 4; r++) for (let c = 0; c < 4; c++) m[4 * r + c] = ibm ? ibm[16 * k + 4 * c + r] : (r === c ? 1 : 0);
      inverseBind.push(m);
    }
    return { joints: [...s.joints], inverseBind };
  }

  animation(anim, i) {
    const channels = [];
    for (const ch of anim.channels ?? []) {
      const path = ch.target?.path;
      if (ch.target?.node === undefined || !["translation", "rotation", "scale"].includes(path)) continue;
      const smp = anim.samplers[ch.sampler];
      const times = this.floats(smp.input, Float64Array);
      const out = this.accessor(smp.output);
      const interpolation = smp.interpolation ?? "LINEAR";
      const width = interpolation === "CUBICSPLINE" ? (out.data.length / times.length) / 3 : out.width;
      channels.push({ node: ch.target.node, path, times, values: Float64Array.from(out.data), width, interpolation });
    }
    const duration = Math.max(0, ...channels.filter((c) => c.times.length).map((c) => c.times[c.times.length - 1]));
    return { name: anim.name || `animation${i}`, channels, duration };
  }
}

/**
 * Area-weighted unit vertex normals (in float64, as the desktop's), for a primitive without
 * NORMAL; a vertex of no area gets `none` (the proxy mesh's MeshData.vertex_normals: +Z).
 */
export function vertexNormals(pos, idx, none = [0, 0, 0]) {
  const acc = new Float64Array(pos.length);
  for (let f = 0; f < idx.length; f += 3) {
    const [a, b, c] = [idx[f], idx[f + 1], idx[f + 2]].map((v) => 3 * v);
    const e1 = [0, 1, 2].map((k) => pos[b + k] - pos[a + k]);
    const e2 = [0, 1, 2].map((k) => pos[c + k] - pos[a + k]);
    const n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    for (const v of [a, b, c]) for (let k = 0; k < 3; k++) acc[v + k] += n[k];
  }
  const out = new Float32Array(pos.length);
  for (let v = 0; v < pos.length; v += 3) {
    const len = Math.sqrt(acc[v] * acc[v] + acc[v + 1] * acc[v + 1] + acc[v + 2] * acc[v + 2]);
    for (let k = 0; k < 3; k++) out[v + k] = len > 0 ? acc[v + k] / Math.max(len, 1e-12) : none[k];
  }
  return out;
}
