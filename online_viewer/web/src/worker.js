// Decode worker: fetches one view's colour and depth files, checks their sizes (and
// SHA-256 when asked), decodes them off the main thread and returns the (6·S) × S RGBA8
// block the GPU slot takes as is: RGB = the sRGB codes, A = the 8-bit log depth. The
// alpha is written here into a typed array and uploaded as bytes, never through an image
// decoder or a canvas, so no browser premultiplies or converts it. 16-bit PNG depth is
// decoded by fast-png (browsers decode 16-bit PNGs to 8 bits); WebP and 8-bit PNG colour
// and webp-log12 / webp-log16 depth by the browser (createImageBitmap, no colour-space conversion).
import { decode as decodePng } from "fast-png";
import { logTable } from "./depthcodes.js";

const jobs = new Map();

self.onmessage = async (ev) => {
  const msg = ev.data;
  if (msg.cancel !== undefined) {
    jobs.get(msg.cancel)?.abort();
    return;
  }
  const ctl = new AbortController();
  jobs.set(msg.id, ctl);
  try {
    const t0 = performance.now();
    const [colour, depth] = await Promise.all([fetchFile(msg.colour, ctl, msg.verify), fetchFile(msg.depth, ctl, msg.verify)]);
    const s = msg.faceSize;
    const rgba = await decodeColour(colour, msg.colour, s, msg.colourEncoding);
    const codes = await decodeDepthCodes(depth, msg.depth, s, msg.depthEncoding);
    const lut = logTable(msg.depthEncoding, msg.depthParams, msg.range);
    for (let i = 0, n = s * s * 6; i < n; i++) rgba[4 * i + 3] = lut[codes[i]];
    self.postMessage({ id: msg.id, rgba, bytes: colour.byteLength + depth.byteLength, ms: performance.now() - t0 },
      [rgba.buffer]);
  } catch (exc) {
    if (ctl.signal.aborted) self.postMessage({ id: msg.id, cancelled: true });
    else self.postMessage({ id: msg.id, error: exc.message });
  } finally {
    jobs.delete(msg.id);
  }
};

async function fetchFile(ref, ctl, verify) {
  let res;
  try {
    res = await fetch(ref.url, { signal: ctl.signal });
  } catch (exc) {
    if (ctl.signal.aborted) throw exc;
    throw new Error(`${ref.path}: cannot fetch (${exc.message})`);
  }
  if (!res.ok) throw new Error(`${ref.path}: HTTP ${res.status}`);
  const buf = await res.arrayBuffer();
  if (buf.byteLength !== ref.bytes) throw new Error(`${ref.path}: ${buf.byteLength} bytes, the manifest says ${ref.bytes}`);
  if (verify) {
    const hex = [...new Uint8Array(await crypto.subtle.digest("SHA-256", buf))].map((b) => b.toString(16).padStart(2, "0")).join("");
    if (hex !== ref.sha256) throw new Error(`${ref.path}: SHA-256 differs from the manifest's`);
  }
  return buf;
}

async function imagePixels(buf, ref, s, type) {
  let bmp;
  try {
    bmp = await createImageBitmap(new Blob([buf], { type }), { colorSpaceConversion: "none", premultiplyAlpha: "none" });
  } catch (exc) {
    throw new Error(`${ref.path}: cannot decode the image (${exc.message || exc.name})`);
  }
  if (bmp.width !== s || bmp.height !== 6 * s) {
    throw new Error(`${ref.path}: image is ${bmp.width}×${bmp.height}, expected ${s}×${6 * s}`);
  }
  const canvas = new OffscreenCanvas(s, 6 * s);
  const ctx = canvas.getContext("2d", { willReadFrequently: true, colorSpace: "srgb" });
  ctx.drawImage(bmp, 0, 0);
  bmp.close();
  return new Uint8Array(ctx.getImageData(0, 0, s, 6 * s).data.buffer);
}

async function decodeColour(buf, ref, s, encoding) {
  return imagePixels(buf, ref, s, encoding === "webp-srgb8" ? "image/webp" : "image/png");
}

async function decodeDepthCodes(buf, ref, s, encoding) {
  if (encoding === "webp-log12" || encoding === "webp-log16") {
    const px = await imagePixels(buf, ref, s, "image/webp");
    const codes = new Uint16Array(s * s * 6);
    const gMax = encoding === "webp-log12" ? 15 : 255;
    for (let i = 0; i < codes.length; i++) {
      const g = px[4 * i + 1];
      if (g > gMax || px[4 * i + 2] !== 0) throw new Error(`${ref.path}: not a ${encoding} depth image (texel ${i} has G ${g}, B ${px[4 * i + 2]})`);
      codes[i] = px[4 * i] + 256 * g;
    }
    return codes;
  }
  let png;
  try {
    png = decodePng(new Uint8Array(buf));
  } catch (exc) {
    throw new Error(`${ref.path}: cannot decode PNG (${exc.message})`);
  }
  const want = encoding === "png8-linear" ? 8 : 16;
  if (png.width !== s || png.height !== 6 * s) throw new Error(`${ref.path}: image is ${png.width}×${png.height}, expected ${s}×${6 * s}`);
  if (png.channels !== 1 || png.depth !== want) {
    throw new Error(`${ref.path}: expected a ${want}-bit grey PNG, got ${png.depth}-bit with ${png.channels} channels`);
  }
  return png.data;
}
