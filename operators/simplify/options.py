"""Options of step ``simplify`` (``SimplifyOptions``) and its file names."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mrgrid.errors import InputError

if TYPE_CHECKING:
    pass


STEP = "simplify"
MESH_FILE = "mesh.glb"
STATE_FILE = "simplify.json"


class BorderMode(enum.StrEnum):
    """Which open borders decimation keeps fixed."""

    REAL = "real"
    """Pin the real mesh's open border (the terrain's outline, which free collapses erode by
    metres), not the virtual model's: CAD models are made of many open parts (the demo
    palace: 16k border edges) whose pinned borders would stop decimation near 18 %. Each
    part gets the share of triangles an unpinned decimation of the merged mesh gives it.
    For a real mesh cropped near the grid; on the demo site the pinned 8 km outline costs
    the terrain near the grid half its triangles (mean error 4.2 m instead of 2.1 m)."""
    NONE = "none"
    """One decimation of the merged mesh, nothing pinned: quadric error metrics share the
    triangles between the parts; open borders may erode (the demo terrain's, 4 km out, by
    tens of metres), which is what the viewer least sees. The default."""
    ALL = "all"
    """One decimation of the merged mesh with every open border pinned."""


@dataclass(kw_only=True)
class SimplifyOptions:
    """Options of ``mrgrid simplify``."""

    target_ratio: float = 0.014
    """Keep this share of the merged triangles (the paper: 1.4 %)."""
    target_triangles: int | None = None
    """Keep this many triangles instead of ``target_ratio`` (and ``min_triangles``)."""
    min_triangles: int = 50_000
    """Keep at least this many triangles whatever ``target_ratio`` gives (all of them if the merged
    mesh has fewer); 0 = no floor. The paper's 1.4 % kept 104,054 triangles of its 7.5 M; 1.4 % of a
    small mesh is a proxy metres off the surface, which the views' blend pays for (the demo sites:
    docs/evaluate.md), while the viewer's frame time hardly depends on the proxy's triangles."""
    include_real: bool = True
    """Merge the real mesh (inputs/real_mesh.*)."""
    include_virtual: bool = True
    """Merge the virtual model(s) (inputs/virtual/*)."""
    aggressiveness: float = 7.0
    """fast-simplification's ``agg``: higher collapses faster and less carefully (its default 7)."""
    border: BorderMode = BorderMode.NONE
    """Open borders to pin: none (the paper's plain quadric decimation of the combined model), the real mesh's outline, or all."""
    near_grid_m: float = 100.0
    """Also measure the error on the faces within this horizontal distance of the grid's box
    (what the viewer sees up close; the real mesh often extends kilometres further)."""
    error_samples: int = 20000
    """Surface samples per direction for the geometric error (more: slower, tighter Hausdorff)."""
    seed: int = 0
    """Seed of the surface sampling (the error is reproducible)."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("target_ratio", 0 < self.target_ratio <= 1, "expected 0 < ratio ≤ 1"),
            ("target_triangles", self.target_triangles is None or self.target_triangles >= 1, "expected ≥ 1"),
            ("min_triangles", self.min_triangles >= 0, "expected ≥ 0"),
            ("include_virtual", self.include_real or self.include_virtual, "include_real or include_virtual must be on"),
            ("aggressiveness", math.isfinite(self.aggressiveness) and self.aggressiveness > 0, "expected > 0"),
            ("error_samples", self.error_samples >= 100, "expected at least 100"),
            ("near_grid_m", self.near_grid_m >= 0, "expected ≥ 0 metres"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")
