"""``mrgrid bench viewer DATASET``: the paper's Table II on this machine, plus open time and memory.

Four configurations at 1280 × 720 in one run, along the same camera path (default: an
orbit over the grid at its altitude, looking ahead and down): the view blend (IBR) and
the untextured smooth-shaded mesh (simple, paper §6.2), each on the dataset's
simplified mesh and on the full mesh (``--full-mesh``; the format has no field for it).
Frames are rendered into an offscreen framebuffer and each is waited for (``finish``).
The configurations are interleaved in rounds so that a change in the machine's load
(other processes) hits all of them alike; wall-clock fps and CPU milliseconds per
frame (all threads, llvmpipe's included) are both reported, with the load average, and
the ratios ``ibr_to_simple_simplified`` (IBR + simplified / simple + simplified) and
``ibr_to_simple_full`` (IBR + simplified / simple + full, the paper's comparison). Every configuration pays the
same per-frame overheads: camera sampling, one ``render`` call, ``finish``; views that
the IBR frames upload to the GPU during the timed frames (``gpu_uploads_timed``; the
streaming, not the drawing) are counted in its time; by default the bench gives the GPU
one view slot per grid point, up to ``BENCH_MAX_SLOTS`` (``--gpu-slots`` overrides), so a
small grid uploads its views once, before the timed frames.

Also measured: ``open_s`` (dataset opened, mesh uploaded and first frame finished, in
a process that has not read the dataset before), the decode cache and
``peak_rss_mb`` after the whole run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.options import add_options_arguments, options_from_args

from .options import ViewerOptions

#: GPU view slots of the bench unless ``--gpu-slots`` is given: up to one per grid point.
BENCH_MAX_SLOTS = 32

CONFIGS = (("ibr", "simplified"), ("ibr", "full"), ("simple", "simplified"), ("simple", "full"))


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1].replace("\n", " ")
    parser.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    parser.add_argument("--full-mesh", type=Path, metavar="MESH",
                        help="the unsimplified mesh for the *_full columns (.glb = glTF Y-up; .ply/.obj = ENU)")
    parser.add_argument("--full-mesh-axes", choices=["gltf-y-up", "enu"], help="override the axes of --full-mesh")
    parser.add_argument("--path", type=Path, metavar="PATH.json", help="camera path (default: an orbit)")
    parser.add_argument("--frames", type=int, default=120, help="frames per simplified-mesh configuration")
    parser.add_argument("--full-frames", type=int, default=24, help="frames per full-mesh configuration")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds over the configurations")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--fly", action="store_true", help="instead: stream while flying in real time, on the "
                        "dataset and on a --replicate grid (online_viewer/bench_fly.py)")
    parser.add_argument("--replicate", type=int, nargs=2, default=(41, 41), metavar=("NX", "NY"),
                        help="--fly: the big replica's grid (0 0 = none)")
    parser.add_argument("--speed", type=float, default=1.4, help="--fly: m/s along the default straight path")
    parser.add_argument("--seconds", type=float, default=20.0, help="--fly: seconds of the default straight path")
    add_options_arguments(parser, ViewerOptions, "viewer options")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    options = options_from_args(ViewerOptions, args)
    if args.fly:
        from .bench_fly import bench_fly

        rep = tuple(args.replicate) if all(args.replicate) else None
        print(json.dumps(bench_fly(args.dataset, options.checked(), args.path, args.speed, args.seconds, rep), indent=2))
        return 0
    result = bench_viewer(args.dataset, options, full_mesh=args.full_mesh, full_mesh_axes=args.full_mesh_axes,
                          path=args.path, frames=args.frames, full_frames=args.full_frames, rounds=args.rounds)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
    return 0


def bench_slots(dataset) -> int:
    """GPU view slots of a bench: the viewer's default, or one per grid point up to ``BENCH_MAX_SLOTS``,
    so a small grid's views all stay resident and drawing is timed, not uploads."""
    return max(32 if dataset.grid.is_3d else 16, min(len(dataset.manifest.points), BENCH_MAX_SLOTS))


def default_path(dataset) -> Any:
    from .camera import orbit_path

    lo, hi = dataset.grid.bounds()
    centre = (lo + hi) / 2
    radius = max(0.35 * float(np.max(hi[:2] - lo[:2])), 1.0)
    return orbit_path(centre[:2], radius, float(centre[2]), seconds=12.0)


def bench_viewer(dataset_path: str | Path, options: ViewerOptions | None = None, full_mesh: Path | None = None,
                 full_mesh_axes: str | None = None, path=None, frames: int = 120, full_frames: int = 24,
                 rounds: int = 3) -> dict[str, Any]:
    """Run the benchmark (module docstring) and return the result as a JSON-ready dict."""
    from .camera import CameraPath
    from .dataset import ViewerDataset, load_mesh
    from .gl import offscreen_target
    from .headless import create_context
    from .renderer import Renderer

    options = (options or ViewerOptions()).checked()
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    ds = ViewerDataset.open(dataset_path)
    manifest_s = time.perf_counter() - t0
    if options.gpu_slots == 0:
        options = dataclasses.replace(options, gpu_slots=bench_slots(ds))
    ctx = create_context()
    renderer = Renderer(ctx, ds, options)
    target = offscreen_target(ctx, (options.width, options.height))
    cam_path = CameraPath.read(path) if path else default_path(ds)
    renderer.render(cam_path.sample(0.0), target)
    ctx.finish()
    open_s = time.perf_counter() - t0
    if full_mesh is not None:
        renderer.add_mesh("full", load_mesh(full_mesh, full_mesh_axes))
    renderer.warm_up()
    if ds.validation is not None:
        ds.validation.join()  # the background validation holds the GIL: not during the timed runs
    times = {cfg: _times(cam_path, frames if cfg[1] == "simplified" else full_frames) for cfg in CONFIGS}
    for t in times[("ibr", "simplified")]:  # decode and upload the views once, untimed
        renderer.render(cam_path.sample(float(t)), target)
    ctx.finish()
    uploads_before = renderer.slots.uploads
    runs = {cfg: [0, 0.0, 0.0] for cfg in CONFIGS if cfg[1] in renderer.meshes}
    for r in range(rounds):
        for cfg in runs:
            chunk = np.array_split(times[cfg], rounds)[r]
            n, wall, cpu = _run(ctx, renderer, target, cam_path, chunk, *cfg)
            runs[cfg][0] += n
            runs[cfg][1] += wall
            runs[cfg][2] += cpu
    result = _result(ds, renderer, options, runs, manifest_s, open_s, load_before, ctx)
    result["gpu_uploads_timed"] = renderer.slots.uploads - uploads_before
    renderer.release()
    target.release()
    ctx.release()
    return result


def _times(cam_path, n: int) -> np.ndarray:
    t0, t1 = cam_path.keyframes[0].t, cam_path.keyframes[-1].t
    return np.linspace(t0, t1, max(n, 1), endpoint=False)


def _run(ctx, renderer, target, cam_path, ts, mode: str, mesh: str) -> tuple[int, float, float]:
    w0, c0 = time.perf_counter(), time.process_time()
    dt = float(ts[1] - ts[0]) if len(ts) > 1 else None
    for t in ts:
        renderer.render(cam_path.sample(float(t)), target, mode=mode, mesh=mesh, dt=dt)
        ctx.finish()
    return len(ts), time.perf_counter() - w0, time.process_time() - c0


def _result(ds, renderer, options, runs, manifest_s, open_s, load_before, ctx) -> dict[str, Any]:
    out: dict[str, Any] = {}
    cpu_ms: dict[str, float] = {}
    for (mode, mesh), (n, wall, cpu) in runs.items():
        out[f"{mode}_{mesh}_fps"] = round(n / wall, 2) if n else None
        cpu_ms[f"{mode}_{mesh}"] = round(1000 * cpu / n, 2) if n else None
    for mode, mesh in CONFIGS:
        out.setdefault(f"{mode}_{mesh}_fps", None)

    def ratio(a: str, b: str) -> float | None:
        return round(out[a] / out[b], 3) if out[a] and out[b] else None

    stats = renderer.cache.stats
    out.update({
        # Table II's comparisons, both of IBR on the simplified mesh (the viewer's mode):
        # to simple rendering of the same mesh (target >= 0.5) and of the full mesh.
        "ibr_to_simple_simplified": ratio("ibr_simplified_fps", "simple_simplified_fps"),
        "ibr_to_simple_full": ratio("ibr_simplified_fps", "simple_full_fps"),
        "cpu_ms_per_frame": cpu_ms,
        # If the machine were idle: every thread's CPU time spread over the cores (llvmpipe
        # rasterises on one thread per core); an estimate, not a measurement.
        "idle_estimate_fps": {k: round(1000 * (os.cpu_count() or 1) / v, 1) if v else None
                              for k, v in cpu_ms.items()},
        "width": options.width, "height": options.height,
        "frames": {f"{m}_{k}": n for (m, k), (n, _, _) in runs.items()},
        "triangles": {name: m.mesh.triangles for name, m in renderer.meshes.items()},
        "grid_counts": [*ds.grid.counts, len(ds.grid.levels)], "points": len(ds.manifest.points),
        "face_size": ds.face_size, "neighbours": ds.grid.n_neighbours,
        "manifest_s": round(manifest_s, 3), "open_s": round(open_s, 3),
        "views_decoded": stats.decoded, "decode_ms_mean": round(1000 * stats.decode_s / max(stats.decoded, 1), 1),
        "cache_peak_mb": round(stats.peak_bytes / 2**20, 1), "gpu_slots": renderer.slots.n_slots,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "load_average_before_after": [round(load_before[0], 2), round(os.getloadavg()[0], 2)],
        "cpu_count": os.cpu_count(), "renderer": ctx.info.get("GL_RENDERER", "?"),
    })
    return out


def format_table(r: dict[str, Any]) -> str:
    """The result as a short text table (Table II layout)."""
    def f(v):
        return "—" if v is None else f"{v:.1f}"

    tri = r["triangles"]
    lines = [
        f"Table II on {r['renderer']} ({r['cpu_count']} CPUs, load {r['load_average_before_after']}), "
        f"{r['width']}×{r['height']}",
        f"{'':8s} {'simplified':>12s} {'full':>12s}",
        f"{'IBR':8s} {f(r['ibr_simplified_fps']):>12s} {f(r['ibr_full_fps']):>12s}",
        f"{'simple':8s} {f(r['simple_simplified_fps']):>12s} {f(r['simple_full_fps']):>12s}",
        f"triangles: simplified {tri.get('simplified', '—')}, full {tri.get('full', '—')}; "
        f"CPU ms/frame {r['cpu_ms_per_frame']}; idle-machine estimate (fps) {r['idle_estimate_fps']}",
        f"IBR+simplified / simple+simplified = {r['ibr_to_simple_simplified']}; "
        f"/ simple+full = {r['ibr_to_simple_full']}",
        f"grid {r['grid_counts']} ({r['points']} points, {r['face_size']}² faces): open {r['open_s']} s "
        f"(manifest {r['manifest_s']} s); peak RSS {r['peak_rss_mb']} MB",
    ]
    return "\n".join(lines)
