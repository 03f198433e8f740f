"""One resampling session: a project's captures and mesh on the GPU, rendering grid points.

``Resampler(project, options)`` (the step's ``ResampleOptions``, unchanged) resolves the captures, loads the mesh, creates the GL
context and renderer; ``render(point)`` selects the k cameras nearest to the point,
renders its six faces and measures them (``PointStats``). The step (``operators/resample``)
writes what it renders; the evaluation renders the same way with other options (k = 1
for the nearest-capture baseline) without writing anything.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.conventions import cube_dirs
from mrgrid.meshes import real_mesh_path
from mrgrid.project import Project
from operators.resample import gl
from operators.resample.captures import (
    CaptureSet,
    load_capture,
    load_width,
    resolve_captures,
)
from operators.resample.geometry import load_mesh, select_cameras
from operators.resample.options import ResampleOptions
from operators.resample.renderer import Camera, FaceSet, VdtmRenderer


@dataclass
class PointStats:
    """What one grid point's view looks like (for the report and the warnings)."""

    seconds: float
    cameras: list[str]
    sky_fraction: float
    """Share of texels whose ray misses the mesh (the sky fallback)."""
    uncovered_below_horizon: float
    """Share of the texels looking more than ``ResampleOptions.uncovered_margin_deg`` below the horizon that miss the mesh."""
    unseen_fraction: float
    """Share of mesh texels no selected camera sees (blended without the visibility test)."""
    sky_unseen_fraction: float
    """Share of sky texels no selected camera shows as sky (blended from every camera's image there)."""
    back_facing_fraction: float
    """Share of mesh texels whose first surface faces away from the grid point."""
    rejected_fraction: float
    """Mean over mesh texels of the blend weight the robust vote left out (transient objects; 0 with it off)."""
    nearest_surface_m: float | None
    """Smallest distance to the mesh over the view, metres (None: no mesh seen)."""
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["seconds"] = round(self.seconds, 3)
        return d


@dataclass
class PointView:
    """A rendered grid point."""

    point: np.ndarray
    faces: FaceSet
    stats: PointStats


class Resampler:
    """The GPU session of one project (module docstring); use as a context manager."""

    def __init__(self, project: Project, options: ResampleOptions, captures: CaptureSet | None = None,
                 mesh_path: Path | None = None, mesh: Any = None):
        self.project, self.options = project, options
        self.captures = captures or resolve_captures(project, options.source)
        self.mesh_path = mesh_path or real_mesh_path(project)
        t0 = time.monotonic()
        if mesh is not None:  # already read and checked (the step's load_inputs)
            vertices, faces = np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)
        else:
            vertices, faces = load_mesh(self.mesh_path)
        self.mesh_seconds = time.monotonic() - t0
        self.n_triangles = len(faces)
        native_w = self.captures.size[0]
        self.supersample = options.supersample_for(min(native_w, options.capture_max_width or native_w))
        max_w = options.capture_max_width or 4 * options.face_size * self.supersample
        width = load_width(native_w, max_w)
        self.image_size = (width, width // 2)
        n_caps = len(self.captures.captures)
        self.k = min(options.k_best, n_caps)
        cache = options.cache_cameras or 2 * options.k_best
        self.ctx = gl.create_context()
        layers = int(self.ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 256))
        cache = max(self.k, min(cache, n_caps, layers // 6))
        try:
            self.renderer = VdtmRenderer(self.ctx, vertices, faces, options, max_cameras=self.k,
                                         cache_cameras=cache, image_size=self.image_size,
                                         supersample=self.supersample)
        except Exception:
            self.ctx.release()
            raise
        self.cameras = [Camera(c.name, c.centre, c.world_from_pano, self._loader(c)) for c in self.captures.captures]
        self._below = cube_dirs(options.face_size)[..., 2] < -math.sin(math.radians(options.uncovered_margin_deg))

    def _loader(self, ref):
        return lambda: load_capture(ref, self.captures, self.image_size[0])

    @property
    def gl_renderer(self) -> str:
        return gl.renderer_name(self.ctx)

    def render(self, point: np.ndarray) -> PointView:
        """Render the real view at ``point`` (ENU metres) from its k best cameras."""
        t0 = time.monotonic()
        point = np.asarray(point, float).reshape(3)
        chosen = select_cameras(self.captures.centres, point, self.k)
        faces = self.renderer.render_point(point, [self.cameras[i] for i in chosen])
        stats = self._stats(faces, [self.cameras[i].key for i in chosen], time.monotonic() - t0)
        return PointView(point, faces, stats)

    def _stats(self, faces: FaceSet, names: list[str], seconds: float) -> PointStats:
        sky = ~np.isfinite(faces.depth)
        mesh = ~sky
        n_mesh = int(mesh.sum())
        frac = (lambda a: float(a[mesh].mean()) if n_mesh else 0.0)  # noqa: E731
        st = PointStats(
            seconds=seconds, cameras=[str(n) for n in names], sky_fraction=float(sky.mean()),
            uncovered_below_horizon=float(sky[self._below].mean()) if self._below.any() else 0.0,
            unseen_fraction=frac(faces.unseen),
            sky_unseen_fraction=float(faces.unseen[sky].mean()) if sky.any() else 0.0,
            back_facing_fraction=frac(faces.back_facing),
            rejected_fraction=frac(faces.rejected),
            nearest_surface_m=float(faces.depth[mesh].min()) if n_mesh else None,
        )
        st.warnings = point_warnings(st, self.options)
        return st

    def close(self) -> None:
        self.renderer.release()
        self.ctx.release()

    def __enter__(self) -> Resampler:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def point_warnings(st: PointStats, limits: ResampleOptions) -> list[str]:
    """The warnings a point's statistics call for."""
    out = []
    if st.back_facing_fraction > limits.inside_back_facing:
        out.append(f"inside geometry? {100 * st.back_facing_fraction:.0f} % of the mesh seen is back faces")
    elif st.nearest_surface_m is not None and st.nearest_surface_m < limits.inside_distance_m:
        out.append(f"inside geometry? the mesh is {st.nearest_surface_m:.2f} m away")
    if st.uncovered_below_horizon > limits.uncovered_warn:
        out.append(f"the mesh does not cover {100 * st.uncovered_below_horizon:.1f} % of the view more than "
                   f"{limits.uncovered_margin_deg:g}° below the horizon: sky fallback (captures by direction) used there")
    if st.sky_unseen_fraction > limits.uncovered_warn:
        out.append(f"{100 * st.sky_unseen_fraction:.1f} % of the sky is shown by no capture (hidden by the vehicle?): "
                   "filled from every capture's pixels there; resample completed captures (mrgrid complete-sky)")
    if st.sky_fraction >= 1.0:
        out.append("no mesh in view at all: the whole view is the sky fallback")
    return out
