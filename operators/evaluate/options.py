"""The options of ``mrgrid evaluate`` (one dataclass; the CLI flags come from the docstrings)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from mrgrid.errors import InputError
from online_viewer.options import VIEW_FILTERS, ViewerOptions

#: The paper's grid sizes of the naturalness study (§7.3, Fig. 18), metres.
PAPER_SPACINGS_M = (10.0, 20.0, 40.0, 60.0, 80.0, 100.0)
DIRECTIONS = ("downward", "horizontal")
BASELINES = ("nearest", "no_visibility", "textured_mesh")
#: What ``baselines`` may also name: ablations of the method, not run unless asked.
ABLATIONS = ("bilinear_views",)


@dataclass(frozen=True, kw_only=True)
class EvaluateOptions:
    """What ``mrgrid evaluate PROJECT`` measures, and how (docs/evaluate.md)."""

    viewpoints: int = 6
    """Evaluation viewpoints M, drawn uniformly inside the project's grid (fixed seed)."""
    seed: int = 0
    """Seed of the viewpoints' positions and headings: the same seed gives the same viewpoints."""
    spacings_m: tuple[float, ...] = PAPER_SPACINGS_M
    """Grid spacings of the grid-size study, metres (the paper's 10 … 100 m; the demo flies at its 50 m altitude)."""
    directions: tuple[str, ...] = DIRECTIONS
    """View directions per viewpoint: downward and/or horizontal (paper Figs. 16–17)."""
    downward_pitch_deg: float = -50.0
    """Pitch of the downward views, degrees (negative = below the horizon)."""
    horizontal_pitch_deg: float = -10.0
    """Pitch of the horizontal views, degrees (slightly down, so the site fills the lower half)."""
    heading_jitter_deg: float = 30.0
    """Views look towards the virtual model's centre, turned by a uniform random angle up to this, degrees."""
    width: int = 320
    """Width of the compared images, pixels."""
    height: int = 180
    """Height of the compared images, pixels."""
    fov_y_deg: float = 60.0
    """Vertical field of view of the compared images, degrees (the viewer's default)."""
    reference_samples: int = 64
    """Cycles samples per pixel of the reference renders (denoised)."""
    face_size: int | None = None
    """Cube face size of the study's views, texels; None = the project's resample face size."""
    bake_samples: int | None = None
    """Cycles samples of the study's bakes; None = the project's bake samples."""
    baselines: tuple[str, ...] = BASELINES
    """Baselines to compare at the project's own spacing: nearest, no_visibility, textured_mesh; and, when
    named, the ablation bilinear_views (the method with its views read bilinearly, not Catmull-Rom)."""
    texture_size: int = 1024
    """Texture atlas size of the textured-mesh baseline, texels."""
    view_filter: str = ViewerOptions().view_filter
    """How the viewer reads its views in every render of the method (grid study, baselines, budget rows):
    catmull-rom or bilinear (the viewer's option of that name)."""
    viewer_fps: bool = True
    """Measure the viewer's frame rates (Table II) on the project's dataset for the report."""
    fps_frames: int = 24
    """Frames per configuration of that measurement (the bench's full run uses 120)."""
    budget: bool = False
    """Also measure the error budget: one row per pipeline stage substituted by the truth (docs/evaluate.md)."""
    budget_spacings_m: tuple[float, ...] = ()
    """Grid spacings of the error budget, metres; empty = the project's spacing and 20 m."""
    budget_samples: int | None = None
    """Cycles samples of the budget's truth cube maps; None = reference_samples."""
    ghosts: bool = False
    """Also measure the ghosts of a demo site's transient vehicles (demo-site --transient-vehicles): resample's real
    views at the grid points with robust blending off and on, against Cycles real views of the truth (docs/evaluate.md)."""
    ghost_tolerance: float = 0.35
    """The robust blending's tolerance in the ghost study (ResampleOptions.robust_tolerance)."""
    live: bool = False
    """Also measure the dataset's live objects (live.json) against Cycles renders of the same models at the
    same pose in the truth scene, next to a flat (unlit) rendering of them (docs/live-objects.md)."""
    live_views: int = 4
    """Live objects measured by ``live`` (one of each model first)."""
    live_time_s: float = 3.0
    """Scene time of the live-object study, seconds."""
    live_distance: float = 5.0
    """Camera distance of the live-object study, in object sizes (its bounding box diagonal)."""
    out: Path | None = None
    """Folder of the evaluation; None = PROJECT/evaluation."""
    force: bool = False
    """Render the references again even when valid ones are cached."""

    def validate(self) -> None:
        """Raise InputError naming the first option whose value is out of range."""
        pitch_ok = lambda v: -89.0 <= v <= 89.0  # noqa: E731
        checks = [
            ("viewpoints", self.viewpoints >= 1, "at least one viewpoint is needed"),
            ("spacings_m", bool(self.spacings_m) and all(math.isfinite(s) and s > 0 for s in self.spacings_m),
             "spacings must be finite and > 0"),
            ("directions", bool(self.directions) and all(d in DIRECTIONS for d in self.directions),
             f"expected some of {', '.join(DIRECTIONS)}"),
            ("view_filter", self.view_filter in VIEW_FILTERS, f"expected one of {', '.join(VIEW_FILTERS)}"),
            ("baselines", all(b in BASELINES + ABLATIONS for b in self.baselines),
             f"expected some of {', '.join(BASELINES + ABLATIONS)}"),
            ("downward_pitch_deg", pitch_ok(self.downward_pitch_deg), "pitch must lie in [-89, 89] degrees"),
            ("horizontal_pitch_deg", pitch_ok(self.horizontal_pitch_deg), "pitch must lie in [-89, 89] degrees"),
            ("width", self.width >= 16 and self.height >= 16, "images must be at least 16 × 16"),
            ("fov_y_deg", 5.0 <= self.fov_y_deg <= 150.0, "expected 5 … 150 degrees"),
            ("reference_samples", self.reference_samples >= 1, "at least 1 sample"),
            ("face_size", self.face_size is None or self.face_size >= 8, "at least 8 texels"),
            ("budget_spacings_m", all(math.isfinite(s) and s > 0 for s in self.budget_spacings_m),
             "spacings must be finite and > 0"),
            ("ghost_tolerance", 0 < self.ghost_tolerance < 10, "expected 0 … 10"),
            ("live_views", 1 <= self.live_views <= 64, "expected 1 … 64"),
            ("live_distance", 1.0 <= self.live_distance <= 100.0, "expected 1 … 100"),
            ("budget_samples", self.budget_samples is None or self.budget_samples >= 1, "at least 1 sample"),
            ("bake_samples", self.bake_samples is None or self.bake_samples >= 1, "at least 1 sample"),
            ("texture_size", self.texture_size >= 64, "at least 64 texels"),
            ("fps_frames", self.fps_frames >= 1, "at least 1 frame"),
        ]
        for name, ok, why in checks:
            if not ok:
                raise InputError(f"--{name.replace('_', '-')}", f"{why}, got {getattr(self, name)!r}")
