"""``mrgrid bench web DATASET``: the browser viewer's frame rate and traffic, next to the desktop viewer's.

In one run, along the same camera path (default: the desktop bench's orbit over the grid):
frames per second of the web viewer in headless Chromium and of the desktop viewer (EGL),
at 1280 × 720 and 640 × 360 (each frame finished before the next: ``readPixels`` of one
pixel in the browser, ``finish`` on the desktop; views made resident in an untimed pass
first, so drawing is timed, not streaming); then a cold page flies the path in real
time as a visitor would (streaming, prefetch, fade-in) and the bytes of point files it
fetched are divided by the metres flown (``bytes_per_100m``), with the frames that had
a neighbour not yet resident; the WebGL2 limits the viewer designs around and the time of
one 512² layer upload; and the bundle's size (raw and gzip). Without a GPU both
browsers and EGL render on the CPU (SwiftShader, llvmpipe): the numbers say so in
``renderer``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

SIZES = ((1280, 720), (640, 360))


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1].replace("\n", " ")
    parser.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    parser.add_argument("--path", type=Path, metavar="PATH.json", help="camera path (default: an orbit)")
    parser.add_argument("--frames", type=int, default=60, help="timed frames per viewer and size")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    result = bench_web(args.dataset, args.path, args.frames)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


def path_length_m(cam_path, samples: int = 2000) -> float:
    ts = np.linspace(cam_path.keyframes[0].t, cam_path.keyframes[-1].t, samples)
    pos = np.array([cam_path.sample(float(t)).position for t in ts])
    return float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())


def bundle_bytes() -> dict[str, int]:
    from .web_assets import web_dist

    files = [f for f in web_dist().rglob("*") if f.is_file()]
    return {"bytes": sum(f.stat().st_size for f in files),
            "gzip_bytes": sum(len(gzip.compress(f.read_bytes(), 9)) for f in files)}


def desktop_fps(ds, cam_path, size: tuple[int, int], frames: int) -> tuple[float, str]:
    """(fps, GL renderer) of the desktop viewer on the opened dataset ``ds`` along ``cam_path``."""
    from .bench import _run, _times, bench_slots
    from .gl import offscreen_target
    from .headless import create_context
    from .options import ViewerOptions
    from .renderer import Renderer

    ctx = create_context()
    renderer = Renderer(ctx, ds, ViewerOptions(width=size[0], height=size[1], gpu_slots=bench_slots(ds)))
    target = offscreen_target(ctx, size)
    try:
        ts = _times(cam_path, frames)
        for t in ts:  # views resident, untimed
            renderer.render(cam_path.sample(float(t)), target)
            renderer.cache.wait_idle()
        n, wall, _ = _run(ctx, renderer, target, cam_path, ts, "ibr", "simplified")
        return n / wall, str(ctx.info.get("GL_RENDERER", ""))
    finally:
        renderer.release()
        target.release()
        ctx.release()


def bench_web(dataset: str | Path, path: Path | None = None, frames: int = 60) -> dict[str, Any]:
    """Run the benchmark (module docstring); a JSON-ready dict."""
    from .bench import bench_slots, default_path
    from .camera import CameraPath
    from .dataset import ViewerDataset
    from .web_assets import build_web
    from .web_browser import web_session

    build_web()
    ds = ViewerDataset.open(dataset)
    cam_path = CameraPath.read(path) if path else default_path(ds)
    slots = bench_slots(ds)
    out: dict[str, Any] = {"dataset": str(dataset), "points": len(ds.manifest.points), "face_size": ds.face_size,
                           "frames": frames, "path_seconds": cam_path.duration, "path_m": path_length_m(cam_path),
                           "web": {}, "desktop": {}, "bundle": bundle_bytes()}
    with web_session(dataset) as s:
        for w, h in SIZES:
            s.open(w, h, slots=slots)
            r = s.eval("([p, n]) => window.mrgrid.timeFrames(p, n)", [cam_path.to_dict(), frames])
            out["web"][f"{w}x{h}"] = {"fps": 1000.0 * r["frames"] / r["ms"]}
        out["gl"] = s.eval("window.mrgrid.glFacts()")
        out["renderer"] = {"web": s.eval("""() => { const gl = window.mrgrid.app.viewer.gl;
            const e = gl.getExtension('WEBGL_debug_renderer_info');
            return e ? gl.getParameter(e.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER); }""")}
        s.open(640, 360)
        t0 = time.perf_counter()
        fly = s.eval("p => window.mrgrid.fly(p)", cam_path.to_dict())
        store = fly["stats"]["store"]
        out["fly"] = {"seconds": time.perf_counter() - t0, "frames": fly["frames"],
                      "frames_with_a_neighbour_loading": fly["waitingFrames"],
                      "median_frame_ms": float(np.median(fly["frameMs"])) if fly["frameMs"] else None,
                      "views_fetched": store["decoded"], "requests_cancelled": store["cancelled"],
                      "point_bytes": store["bytes"],
                      "bytes_per_100m": 100.0 * store["bytes"] / max(out["path_m"], 1e-9),
                      "js_heap_bytes": fly["stats"]["heapBytes"]}
    for w, h in SIZES:
        fps, out["renderer"]["desktop"] = desktop_fps(ds, cam_path, (w, h), frames)
        out["desktop"][f"{w}x{h}"] = {"fps": fps}
    return out


def format_table(r: dict[str, Any]) -> str:
    lines = [f"web bench: {r['dataset']} ({r['points']} points, {r['face_size']}² faces), {r['frames']} frames per size",
             f"{'size':>10} {'web fps':>9} {'desktop fps':>12}"]
    for size in r["web"]:
        lines.append(f"{size:>10} {r['web'][size]['fps']:9.1f} {r['desktop'][size]['fps']:12.1f}")
    f = r["fly"]
    lines.append(f"fly-through {r['path_m']:.0f} m: {f['point_bytes'] / 1e6:.2f} MB of point files "
                 f"({f['bytes_per_100m'] / 1e6:.3f} MB per 100 m), {f['frames']} frames, "
                 f"{f['frames_with_a_neighbour_loading']} with a neighbour loading")
    lines.append("WebGL2: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r["gl"].items()))
    lines.append(f"bundle {r['bundle']['bytes'] / 1e3:.0f} kB ({r['bundle']['gzip_bytes'] / 1e3:.0f} kB gzip); "
                 f"renderers: web {r['renderer']['web']}, desktop {r['renderer']['desktop']}")
    return "\n".join(lines)
