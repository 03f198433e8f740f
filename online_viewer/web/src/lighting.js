// lighting.json (format mrgrid-lighting version 1; docs/live-objects.md) and the diffuse
// irradiance of its probes: the twin of mrgrid/dataset/lighting.py and mrgrid/irradiance.py.
// A probe is 9 real SH coefficients × RGB (order Y00, Y1−1, Y10, Y11, Y2−2, Y2−1, Y20, Y21,
// Y22), row-major in a Float64Array(27); E(n) = Σ Â_l L_lm Y_lm(n) (Ramamoorthi & Hanrahan).

export const FORMAT = "mrgrid-lighting";
export const VERSION = 1;
/** The cosine lobe's band factors Â_l, one per coefficient. */
export const COSINE_LOBE = [Math.PI, ...Array(3).fill((2 * Math.PI) / 3), ...Array(5).fill(Math.PI / 4)];

function sun(d, src) {
  if (d === null || d === undefined) return null;
  const ok3 = (v) => Array.isArray(v) && v.length === 3 && v.every((x) => typeof x === "number");
  if (!ok3(d.direction) || !ok3(d.irradiance_rgb)) throw new Error(`${src}: sun: expected direction [3] and irradiance_rgb [3]`);
  const norm = Math.sqrt(d.direction.reduce((a, v) => a + v * v, 0));
  if (!(Number.isFinite(norm) && norm > 0 && d.irradiance_rgb.every((v) => Number.isFinite(v) && v >= 0))) {
    throw new Error(`${src}: sun: direction must be a non-zero vector and irradiance_rgb ≥ 0`);
  }
  return { direction: d.direction.map((v) => v / norm), irradianceRgb: [...d.irradiance_rgb], source: String(d.source ?? "") };
}

/** {sun | null, probes: variant → [Float64Array(27) | null per manifest point]} of the parsed JSON `d`. */
export function parseLighting(d, src) {
  if (!d || typeof d !== "object" || d.format !== FORMAT || d.version !== VERSION) {
    throw new Error(`${src}: not a lighting file: expected format '${FORMAT}' version ${VERSION}`);
  }
  const probes = new Map();
  for (const [variant, rows] of Object.entries(d.variants ?? {})) {
    if (!Array.isArray(rows)) throw new Error(`${src}: variants.${variant}: expected a list`);
    probes.set(variant, rows.map((r) => {
      if (r === null) return null;
      if (!Array.isArray(r) || r.length !== 27 || !r.every((x) => typeof x === "number")) {
        throw new Error(`${src}: variants.${variant}: each probe must be 27 numbers or null`);
      }
      return Float64Array.from(r);
    }));
  }
  return { sun: sun(d.sun, src), probes };
}

/** The probe of manifest point number `order` in `variant`, or null. */
export function probe(lighting, variant, order) {
  const rows = lighting.probes.get(variant);
  return rows && order >= 0 && order < rows.length ? rows[order] : null;
}

/**
 * The (9 × 3) probe of a frame: its neighbours' probes with its blend weights ([[index, w], …]),
 * renormalised over those with a probe; `order` maps a grid index to the manifest's point order.
 * Without lighting, a uniform white sky of radiance 0.5.
 */
export function frameProbe(lighting, order, blend, variant) {
  const out = new Float64Array(27);
  if (!lighting) {
    out.fill(0.5 / 0.282095, 0, 3);
    return out;
  }
  const got = blend.map(([i, w]) => [probe(lighting, variant, order.get(i) ?? -1), w]).filter(([c]) => c !== null);
  const total = got.reduce((s, [, w]) => s + w, 0);
  if (!(total > 0)) return out;
  for (const [c, w] of got) for (let k = 0; k < 27; k++) out[k] += (w / total) * c[k];
  return out;
}

/** The SH basis at unit direction n, in the coefficients' order. */
export function sh9Basis([x, y, z]) {
  return [0.282095, 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y, 1.092548 * y * z,
    0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)];
}

/** Irradiance E(n) (RGB) of probe `sh` for unit normal n. */
export function irradiance(sh, n) {
  const b = sh9Basis(n);
  return [0, 1, 2].map((c) => b.reduce((s, y, k) => s + y * sh[3 * k + c] * COSINE_LOBE[k], 0));
}

/** The u_sh uniform of live_light.glsl: the probe × the cosine lobe per band (Float32Array(27)). */
export function shUniform(sh) {
  return Float32Array.from(sh, (v, i) => v * COSINE_LOBE[Math.floor(i / 3)]);
}
