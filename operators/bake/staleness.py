"""When a baked point is current: everything its pixels depend on is unchanged (no bpy here).

Each MR view records, in ``mr_views/views.json``, the content hashes of what it was baked
from (``deps``):

- ``real``: its real view (``real_views/p<index>.exr``, the point's world light);
- ``mesh``: the real mesh (shadow catcher); ``virtual``: every virtual model file;
- ``options``: the render options that change pixels (``PIXEL_OPTIONS``: not the point
  selection, threads, ``force`` or ``save_blend``); ``composite``: ``COMPOSITE_VERSION``;
- ``scene_file``: the artist's ``.blend`` (its bytes) or the template and the sun lamp a
  template set-up adds (strength, colour, direction: ``plan.resolve_sun``);
- ``scene``: recorded inside Blender only, a signature of the live scene's lights, world,
  objects and render settings (``operators.bake.blender.signature``), so that an edit not
  yet saved to the ``.blend`` (the add-on's panel) still makes points stale.

Outside Blender (``mrgrid run``, ``bake_status``, ``--dry-run``) every component but
``scene`` is compared; inside Blender (the bake itself) every one but ``scene_file``.
``stale_reasons`` names what changed, for ``mrgrid bake --dry-run`` and the panel.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from mrgrid.atomic import sha256_file
from mrgrid.options import options_to_dict
from mrgrid.project import Project
from operators.bake.options import BakeOptions

#: Bumped whenever the composite (``operators.bake.composite``) or the passes it reads change.
COMPOSITE_VERSION = 1
#: Options that change a baked pixel.
PIXEL_OPTIONS = ("samples", "adaptive", "adaptive_threshold", "adaptive_min_samples", "denoise", "denoise_prefilter",
                 "denoise_quality", "full_frame", "influence_tolerance", "seed", "device", "sun_strength", "sun_colour")
#: Components compared outside Blender and inside it.
OUTSIDE = ("real", "mesh", "virtual", "options", "composite", "scene_file")
INSIDE = ("real", "mesh", "virtual", "options", "composite", "scene")


def _sha_json(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _files_sha(paths: list[Path]) -> str:
    return _sha_json([[p.name, sha256_file(p)] for p in sorted(paths)])


def dependencies(project: Project, options: BakeOptions) -> dict[str, str]:
    """The components every point of this bake shares (``real`` and ``scene`` are per point / per scene)."""
    from mrgrid.paths import BLEND_TEMPLATE
    from operators.bake.options import blend_path
    from operators.bake.sources import real_mesh_source, virtual_sources
    from operators.bake.sun import resolve_sun

    blend = blend_path(project, options)
    if blend.is_file():
        scene_file = "blend:" + sha256_file(blend)
    else:
        sun = resolve_sun(project, options)
        template = sha256_file(BLEND_TEMPLATE) if BLEND_TEMPLATE.is_file() else "built in memory"
        scene_file = "template:" + _sha_json([template, sun.strength, sun.colour, sun.direction])
    opts = options_to_dict(options)
    return {
        "mesh": sha256_file(mesh) if (mesh := real_mesh_source(project)) is not None else "none",
        "virtual": _files_sha(virtual_sources(project)),
        "options": _sha_json({k: opts[k] for k in PIXEL_OPTIONS}),
        "composite": str(COMPOSITE_VERSION),
        "scene_file": scene_file,
    }


def stale_reasons(record: dict[str, Any] | None, want: dict[str, str], compare: tuple[str, ...]) -> list[str]:
    """What differs between a point's record and ``want`` (its current dependencies); [] = current."""
    if record is None:
        return ["never baked"]
    have = record.get("deps")
    if not isinstance(have, dict):
        return ["baked before dependencies were recorded"]
    return [k for k in compare if k in want and have.get(k) != want[k]]
