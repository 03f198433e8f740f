"""The bundled demo heritage site: a synthetic site with a known truth for every stage.

``run_demo_site(out_dir, options, progress)`` writes a ready project folder (captures,
GPS, mask, capture time and place, survey mesh, virtual palace, grid) plus ``truth/``
(true poses, meshes, HDR sky, the Blender scene) and ``render_reference`` renders the
truth scene from any viewpoint. See ``docs/demo-site.md``.

Pure parts (no bpy): ``options``, ``geometry``, ``terrain``, ``palace``, ``flight``,
``sun``, ``survey``, ``figures``. Blender parts (import bpy at the top): ``scene``,
``capture``, ``reference``. ``run`` ties them together and imports bpy when called.
"""

from .options import PRESETS, DemoSiteOptions, Size, preset

__all__ = ["PRESETS", "DemoSiteOptions", "Size", "existing_site", "preset", "run_demo_site"]


def run_demo_site(out_dir, options=None, progress=None, overwrite=False):
    """Generate a demo site into ``out_dir`` (see ``operators.demo_site.run.run_demo_site``)."""
    from .run import run_demo_site as _run

    return _run(out_dir, options, progress, overwrite=overwrite)


def existing_site(out_dir, options) -> bool:
    """Whether ``out_dir`` holds a demo site made with ``options`` (``operators.demo_site.run.existing_site``)."""
    from .run import existing_site as _existing

    return _existing(out_dir, options)
