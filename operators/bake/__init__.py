"""The ``bake`` step: MR cube maps at every grid point by Cycles IBL and differential rendering.

Paper §4.4, docs/conventions.md §3.4. For each grid point the world light is that
point's real view (``real_views/``, HDR) as an equirect at the strength the artist set,
plus the artist's lights (collection ``Lighting``); the dense real mesh (collection
``Real``) is a shadow catcher; the virtual objects (``Virtual``) render as they are; six
90° faces in the GL layout give the passes combined (film transparent), shadow catcher
and depth, composited by ``operators.bake.composite`` into ``mr_views/p<index>.exr``
(atomic) and recorded in ``mr_views/views.json``.

Modules: ``options`` (``BakeOptions``), ``step`` (``run_bake``, ``bake_status``), ``plan``
(which points, resumability, records), ``composite`` (the differential composite, pure
numpy), ``exr_io`` (EXR passes in or out of process), ``farm`` (Dask farm coordinator),
``bench`` (``mrgrid bench bake``). None imports bpy at the top; the Blender half is
``blender/``: ``scene`` (the scene), ``importer`` (real and virtual worlds into it),
``render`` (the renders), ``preview``, ``batch`` and ``farm_worker`` (``blender -b`` entries).
See docs/bake.md.
"""

from operators.bake.options import BakeOptions
from operators.bake.step import bake_status, run_bake

__all__ = ["BakeOptions", "bake_status", "run_bake"]
