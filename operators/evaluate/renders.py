"""The online viewer's images of the evaluation views (EGL; no bpy).

``render_views`` opens a dataset once and draws every view with the viewer's own
``Renderer`` — the same code the window and ``mrgrid render`` run — for each named
configuration: the full method (the viewer's defaults) and the baselines that are
viewer settings (``nearest``: the nearest grid point's view alone; ``no_visibility``:
Eq. 6 without the per-pixel visibility test; the ablation ``bilinear_views``: the views
read bilinearly instead of Catmull-Rom). Every frame waits for its views, so the
images do not depend on timing. Output: 8-bit sRGB (H, W, 3), row 0 = top.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from online_viewer.camera import Camera
from online_viewer.options import ViewerOptions

from .viewpoints import View

#: Viewer settings of the method and of the baselines that are viewer settings.
CONFIGS: dict[str, dict] = {
    "method": {},
    "nearest": {"nearest_only": True},
    "no_visibility": {"visibility": False},
    "bilinear_views": {"view_filter": "bilinear"},
}


def camera_of(view: View, fov_y_deg: float) -> Camera:
    return Camera(np.asarray(view.position, float), view.world_from_cam(), fov_y_deg)


def viewer_options(width: int, height: int, fov_y_deg: float, **settings) -> ViewerOptions:
    """The viewer's options for an evaluation render; no live objects (the truth has none) unless asked."""
    return dataclasses.replace(ViewerOptions(), width=width, height=height, fov_y_deg=fov_y_deg,
                               **{"live": False, **settings})


def render_views(ctx, dataset: Path, views: list[View], width: int, height: int, fov_y_deg: float,
                 configs: list[str], view_filter: str | None = None) -> dict[str, dict[str, np.ndarray]]:
    """``{config: {view name: sRGB8 image}}`` of ``dataset`` seen from every view; ``view_filter``
    (None: the viewer's default) for every config that does not set its own."""
    base = {} if view_filter is None else {"view_filter": view_filter}
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.renderer import Renderer

    ds = ViewerDataset.open(dataset, validate="sync")
    target = offscreen_target(ctx, (width, height))
    out: dict[str, dict[str, np.ndarray]] = {}
    try:
        for name in configs:
            renderer = Renderer(ctx, ds, viewer_options(width, height, fov_y_deg, **{**base, **CONFIGS[name]}))
            try:
                imgs = {}
                for view in views:
                    renderer.render(camera_of(view, fov_y_deg), target)
                    ctx.finish()
                    imgs[view.name] = read_rgb(target)
                out[name] = imgs
            finally:
                renderer.release()
    finally:
        target.release()
    return out
