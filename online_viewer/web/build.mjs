// Bundles the web viewer into dist/: the app (mrgrid-viewer.js), its decode worker
// (decode-worker.js), index.html and style.css. The desktop viewer's GLSL
// (online_viewer/shaders/*.glsl) and the dataset's JSON Schema (mrgrid/schema/) are
// imported as text/JSON, so both viewers run the same shader code and read the format
// by the same schema.  `node build.mjs [--dev]` (npm run build).
import { build } from "esbuild";
import { copyFileSync, mkdirSync, readdirSync, rmSync, renameSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const dev = process.argv.includes("--dev");
const schemaDir = join(here, "..", "..", "mrgrid", "schema");
const schema = readdirSync(schemaDir).filter((f) => f.endsWith(".schema.json")).sort();
if (schema.length !== 1) throw new Error(`expected one schema in ${schemaDir}, found ${schema}`);

const tmp = join(here, "dist.tmp");
rmSync(tmp, { recursive: true, force: true });
mkdirSync(tmp, { recursive: true });
const common = {
  bundle: true, format: "esm", target: ["chrome110", "firefox115", "safari16"],
  minify: !dev, sourcemap: dev ? "inline" : false, legalComments: "eof",
  loader: { ".glsl": "text" }, alias: { "mrgrid-schema": join(schemaDir, schema[0]) },
  logLevel: "warning",
};
await build({ ...common, entryPoints: { "mrgrid-viewer": join(here, "src", "main.js") }, outdir: tmp });
await build({ ...common, entryPoints: { "decode-worker": join(here, "src", "worker.js") }, outdir: tmp });
for (const f of ["index.html", "style.css"]) copyFileSync(join(here, f), join(tmp, f));
const dist = join(here, "dist");
rmSync(dist, { recursive: true, force: true });
renameSync(tmp, dist);
console.log(`web viewer built → ${dist}`);
