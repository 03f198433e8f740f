// Reading manifest.json by the published format (docs/dataset-format.md, the JSON Schema in
// mrgrid/schema/): a second reader, independent of the Python one. Schema validation by
// Ajv (draft 2020-12), then the cheap rules the schema cannot state (1–3 of "Rules beyond
// the schema"). Every failure is a ViewerError whose message names the file and the field.
import Ajv2020 from "ajv/dist/2020.js";
import schema from "mrgrid-schema";
import { Grid } from "./grid.js";

export const READS_MAJOR = 1;
export const COLOUR_ENCODINGS = ["png-srgb8", "webp-srgb8"];
export const DEPTH_ENCODINGS = ["png16-inverse", "png16-linear", "png8-linear", "webp-log12", "webp-log16"];

export class ViewerError extends Error {}

let validator = null;
function validate(obj) {
  if (!validator) {
    const ajv = new Ajv2020({ allErrors: true, strict: false, validateFormats: false });
    validator = ajv.compile(schema);
  }
  if (validator(obj)) return [];
  return validator.errors.slice(0, 5).map((e) => `${e.instancePath || "/"}: ${e.message}`);
}

/** Fetch, check and index a manifest; `fetcher` counts requests in the app. */
export async function loadManifest(url, fetcher = fetch) {
  let res;
  try {
    res = await fetcher(url, { cache: "no-cache" });
  } catch (exc) {
    throw new ViewerError(`${url}: cannot fetch the manifest (${exc.message})`);
  }
  if (!res.ok) throw new ViewerError(`${url}: HTTP ${res.status} ${res.statusText || ""}`.trim());
  const text = await res.text();
  let obj;
  try {
    obj = JSON.parse(text);
  } catch (exc) {
    throw new ViewerError(`${url}: not valid JSON (${exc.message})`);
  }
  return parseManifest(obj, res.url || url);
}

export function parseManifest(obj, url) {
  if (!obj || typeof obj !== "object" || obj.format !== "mrgrid-dataset") {
    throw new ViewerError(`${url}: format: not an mrgrid dataset manifest (expected "format": "mrgrid-dataset")`);
  }
  const major = Number(String(obj.version ?? "").split(".")[0]);
  if (major !== READS_MAJOR) {
    throw new ViewerError(`${url}: version: unsupported format version '${obj.version}': this viewer reads ${READS_MAJOR}.x`);
  }
  const problems = validate(obj);
  if (problems.length) throw new ViewerError(`${url}: does not follow the format: ${problems.join("; ")}`);
  if (!COLOUR_ENCODINGS.includes(obj.colour.encoding)) {
    throw new ViewerError(`${url}: colour.encoding: '${obj.colour.encoding}' is not for browsers (package the dataset with webp-srgb8 or png-srgb8)`);
  }
  if (!DEPTH_ENCODINGS.includes(obj.depth.encoding)) {
    throw new ViewerError(`${url}: depth.encoding: '${obj.depth.encoding}' is not for browsers (package with webp-log16, webp-log12 or png16-inverse)`);
  }
  const grid = new Grid(obj.grid);
  const points = new Map();
  const variants = obj.views.variants.map((v) => v.name);
  for (const p of obj.points) {
    if (p.index < 0 || p.index >= grid.nPoints) throw new ViewerError(`${url}: points: index ${p.index} outside the grid`);
    if (points.has(p.index)) throw new ViewerError(`${url}: points: index ${p.index} listed twice`);
    const ijk = grid.ijk(p.index);
    if (ijk.some((v, c) => v !== p.ijk[c])) throw new ViewerError(`${url}: points[${p.index}].ijk: ${p.ijk} disagrees with the grid (${ijk})`);
    for (const v of variants) {
      const entry = p.variants[v];
      if (!entry) throw new ViewerError(`${url}: points[${p.index}].variants: no variant '${v}'`);
      if (!entry.depth && !p.depth) throw new ViewerError(`${url}: points[${p.index}].variants.${v}: no depth`);
    }
    points.set(p.index, p);
  }
  const missing = new Set(obj.missing_points ?? []);
  for (let i = 0; i < grid.nPoints; i++) {
    if (points.has(i) === missing.has(i)) {
      throw new ViewerError(`${url}: missing_points: grid point ${i} is ${points.has(i) ? "both listed and missing" : "neither listed nor missing"}`);
    }
  }
  return {
    url, raw: obj, grid, points, missing, variants, defaultVariant: obj.views.default,
    labels: Object.fromEntries(obj.views.variants.map((v) => [v.name, v.label])),
    faceSize: obj.face_size, colour: obj.colour, depth: obj.depth, mesh: obj.mesh ?? null,
    /** Absolute URL of a path in the manifest. */
    resolve: (path) => new URL(path, url).href,
    /** {colour, depth} FileRefs of point `index` in variant `v`, or null when missing. */
    files(index, v) {
      const p = points.get(index);
      if (!p || !p.variants[v]) return null;
      return { colour: p.variants[v].colour, depth: p.variants[v].depth ?? p.depth };
    },
  };
}
