"""``mrgrid bench viewer DATASET --fly``: streaming while flying, on the dataset and on a big replica of it.

The viewer as a visitor uses it: a cold renderer (nothing decoded, default GPU slots and
cache) with ``wait_for_views`` off opens at the path's start (until the first frame has
all its views and the prefetch is done: ``first_views_s``), then flies the path in real time (each frame samples the
path at the wall-clock time, draws, and is finished), so decoding runs on the background
threads while frames are drawn and a neighbour that is late is faded in
(``online_viewer.residency``). Reported per dataset: median fps, 99th-percentile frame time
and its ratio to the median, frames drawn with a wanted view not yet resident, views
decoded, and the process's peak RSS. ``--replicate NX NY`` (default 41 41) also flies an
NX × NY grid over the same box whose points hard-link the dataset's files
(``online_viewer.replicate``), so the same path crosses many more grid points: the
streaming cost of a big grid, next to the small one's, in one run. The default path flies
a straight line through the grid's middle at ``--speed`` m/s (walking speed 1.4 by
default) for ``--seconds``, looking ahead and down.
"""

from __future__ import annotations

import dataclasses
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def line_path(dataset, speed_m_s: float, seconds: float):
    """A straight flight through the middle of the grid's box, centred, at ``speed_m_s``."""
    from .camera import CameraPath, Keyframe

    lo, hi = dataset.grid.bounds()
    centre = (lo + hi) / 2
    direction = np.array([hi[0] - lo[0], 0.35 * (hi[1] - lo[1]) + 1e-9, 0.0])
    direction /= np.linalg.norm(direction)
    half = direction * speed_m_s * seconds / 2
    heading = float(np.degrees(np.arctan2(direction[0], direction[1])))
    a, b = centre - half, centre + half
    return CameraPath((Keyframe(0.0, tuple(a), heading, -25.0), Keyframe(seconds, tuple(b), heading, -25.0)))


def fly(dataset_path: str | Path, cam_path, options) -> dict[str, Any]:
    """Fly ``cam_path`` in real time on a cold renderer that never waits (module docstring)."""
    from .dataset import ViewerDataset
    from .gl import offscreen_target
    from .headless import create_context
    from .renderer import Renderer

    ds = ViewerDataset.open(dataset_path)
    ctx = create_context()
    renderer = Renderer(ctx, ds, dataclasses.replace(options, wait_for_views=False))
    target = offscreen_target(ctx, (options.width, options.height))
    renderer.warm_up()
    start = cam_path.sample(cam_path.keyframes[0].t)
    t_open = time.perf_counter()
    while renderer.render(start, target).waiting or not renderer.cache.idle():  # opened, first views shown
        ctx.finish()
        if time.perf_counter() - t_open > 120:
            raise RuntimeError("the first views did not arrive within 120 s")
        time.sleep(0.01)
    open_s = time.perf_counter() - t_open
    frame_ms, waiting, last = [], 0, None
    t0 = time.perf_counter()
    try:
        while (t := time.perf_counter() - t0) <= cam_path.duration:
            f0 = time.perf_counter()
            info = renderer.render(cam_path.sample(cam_path.keyframes[0].t + t), target,
                                   dt=None if last is None else f0 - last)
            ctx.finish()
            last = time.perf_counter()
            frame_ms.append(1000 * (last - f0))
            waiting += info.waiting > 0
        stats = renderer.cache.stats
        ms = np.array(frame_ms)
        return {"grid_counts": list(ds.grid.counts), "points": len(ds.manifest.points), "frames": len(ms),
                "first_views_s": round(open_s, 2),
                "median_fps": round(1000 / float(np.median(ms)), 2), "median_frame_ms": round(float(np.median(ms)), 2),
                "p99_frame_ms": round(float(np.percentile(ms, 99)), 2),
                "p99_to_median": round(float(np.percentile(ms, 99) / np.median(ms)), 2),
                "frames_with_a_view_loading": int(waiting), "share_with_a_view_loading": round(waiting / len(ms), 4),
                "views_decoded": stats.decoded, "decode_ms_mean": round(1000 * stats.decode_s / max(stats.decoded, 1), 1),
                "gpu_slots": renderer.slots.n_slots,
                "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    finally:
        renderer.release()
        target.release()
        ctx.release()


def bench_fly(dataset: str | Path, options, path: Path | None = None, speed_m_s: float = 1.4,
              seconds: float = 20.0, replicate: tuple[int, int] | None = (41, 41)) -> dict[str, Any]:
    """Run the streaming bench (module docstring); a JSON-ready dict."""
    from .camera import CameraPath
    from .dataset import ViewerDataset
    from .replicate import replicate_dataset

    ds = ViewerDataset.open(dataset)
    cam_path = CameraPath.read(path) if path else line_path(ds, speed_m_s, seconds)
    out: dict[str, Any] = {"path_seconds": cam_path.duration, "speed_m_s": None if path else speed_m_s,
                           "width": options.width, "height": options.height, "dataset": fly(dataset, cam_path, options)}
    if replicate:
        with tempfile.TemporaryDirectory(prefix="mrgrid-replica-") as tmp:
            big = replicate_dataset(dataset, Path(tmp) / "big", tuple(replicate))
            out["replica"] = fly(big.parent, cam_path, options)
        out["median_fps_replica_to_dataset"] = round(out["replica"]["median_fps"] / out["dataset"]["median_fps"], 3)
    return out
