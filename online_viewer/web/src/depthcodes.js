// Depth codes → the viewer's 8-bit log depth, the texel alpha both viewers sample
// (online_viewer/decode.py encode_log_depth): code = rint(253·log2(d/near)/log2(far/near))
// over the viewer's depth range, 254 = beyond far, 255 = sky. Computed in float32 steps as
// numpy does, through one table per encoding (65536, 4096 or 256 entries).
export const LOG_CODES = 253;
export const FAR_CODE = 254;
export const SKY_CODE = 255;
const f = Math.fround;

export function logCode(d, near, far) {
  if (!Number.isFinite(d)) return SKY_CODE;
  d = f(d);
  if (d > far) return FAR_CODE;
  const scale = f(LOG_CODES / Math.log2(far / near));
  const u = f(f(Math.log2(f(f(Math.max(d, f(near))) / f(near)))) * scale);
  return Math.min(Math.max(rintEven(u), 0), LOG_CODES);
}

function rintEven(x) {
  const r = Math.round(x);
  return Math.abs(x % 1) === 0.5 && r % 2 !== 0 ? r - 1 : r;
}

/** Decoded metres (float32, sky = +Infinity) of stored code `c` of a dataset encoding. */
export function depthOfCode(encoding, params, c) {
  switch (encoding) {
    case "png16-inverse":
      return c === 0 ? Infinity : f((65535 * params.near_m) / c);
    case "png16-linear":
      return c >= 65535 ? Infinity : f(params.near_m + (Math.min(c, 65534) * (params.far_m - params.near_m)) / 65534);
    case "png8-linear":
      return c >= 255 ? Infinity : f(params.near_m + (Math.min(c, 254) * (params.far_m - params.near_m)) / 254);
    case "webp-log12":
      return c >= 4095 ? Infinity : f(params.near_m * (params.far_m / params.near_m) ** (c / 4094));
    case "webp-log16":
      return c >= 65535 ? Infinity : f(params.near_m * (params.far_m / params.near_m) ** (c / 65534));
    default:
      throw new Error(`depth encoding '${encoding}' is not for browsers`);
  }
}

export const MAX_CODE = { "png16-inverse": 65535, "png16-linear": 65535, "png8-linear": 255, "webp-log12": 4095, "webp-log16": 65535 };

const tables = new Map();
export function logTable(encoding, params, range) {
  const key = JSON.stringify([encoding, params, range]);
  let t = tables.get(key);
  if (!t) {
    const n = MAX_CODE[encoding] + 1;
    t = new Uint8Array(n);
    for (let c = 0; c < n; c++) t[c] = logCode(depthOfCode(encoding, params, c), range[0], range[1]);
    tables.set(key, t);
  }
  return t;
}
