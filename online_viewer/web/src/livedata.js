// The dataset's live objects (docs/live-objects.md), fetched relative to the manifest:
// live.json (none: no live objects), lighting.json (none: a white ambient term, no
// shadows) and the scene's models. A broken file is a console warning and the viewer goes
// on without live objects (a broken lighting.json: without lighting), as if it were absent.
import { loadModel, modelAnimation } from "./gltf.js";
import { parseLighting } from "./lighting.js";
import { parseScene } from "./scene.js";

async function fetchJson(manifest, name, fetcher) {
  let res;
  try {
    res = await fetcher(manifest.resolve(name), { cache: "no-cache" });
  } catch (exc) {
    throw new Error(`${name}: cannot fetch (${exc.message})`);
  }
  if (res.status === 404) return null;
  if (!res.ok) throw new Error(`${name}: HTTP ${res.status}`);
  try {
    return await res.json();
  } catch (exc) {
    throw new Error(`${name}: not valid JSON (${exc.message})`);
  }
}

async function readLighting(manifest, fetcher) {
  try {
    const d = await fetchJson(manifest, "lighting.json", fetcher);
    if (d !== null) return parseLighting(d, "lighting.json");
    console.warn("live objects: the dataset has no lighting.json; ambient light only, no shadows");
  } catch (exc) {
    console.warn(`live objects: ${exc.message}; ambient light only, no shadows`);
  }
  return null;
}

/** {scene, lighting, models: Map name → model} of the dataset of `manifest`, or null (no or a broken live scene). */
export async function loadLive(manifest, fetcher = fetch) {
  try {
    const d = await fetchJson(manifest, "live.json", fetcher);
    if (d === null) return null;
    const scene = parseScene(d, "live.json");
    const lighting = await readLighting(manifest, fetcher);
    const names = Object.keys(scene.models);
    const loaded = await Promise.all(names.map((n) => loadModel(manifest.resolve(scene.models[n]), scene.models[n], fetcher)));
    const models = new Map(names.map((n, i) => [n, loaded[i]]));
    for (const o of scene.objects) modelAnimation(models.get(o.model), o.animation); // an unknown animation fails here
    return { scene, lighting, models };
  } catch (exc) {
    console.warn(`live objects: ${exc.message}; drawing none`);
    return null;
  }
}
