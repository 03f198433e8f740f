"""Regenerate ``blend_templates/mrgrid_template.blend`` (so the binary is reproducible).

Run with the bpy module or a Blender binary (4.2+)::

    .venv/bin/python blend_templates/make_template.py
    blender -b --factory-startup --python blend_templates/make_template.py

The content is ``operators.bake.blender.scene.build_template``: collections Real (shadow
catchers), Virtual, Lighting (the artist's), Grid (bake camera, grid markers) and Captures;
the world ``mrgrid_world`` (Texture Coordinate → Mapping → Environment Texture
``mrgrid_env`` → Background, strength 1); Cycles CPU, transparent film, persistent data,
Standard view transform, metric units. Saved compressed, without UI, without a
``.blend1`` backup.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from operators.bake.blender.batch import _bootstrap_paths  # noqa: E402

_bootstrap_paths()

import bpy  # noqa: E402

from operators.bake.blender import scene as bake_scene  # noqa: E402


def main(out: Path = HERE / "mrgrid_template.blend") -> Path:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bake_scene.build_template(bpy.context.scene)
    bpy.context.preferences.filepaths.save_version = 0
    bpy.context.preferences.filepaths.use_file_compression = True
    path = bake_scene.save_blend(out)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[sys.argv.index("--") + 1]) if "--" in sys.argv else HERE / "mrgrid_template.blend")
