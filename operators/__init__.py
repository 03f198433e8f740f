"""The pipeline steps, one package each: ``reconstruct``, ``complete_sky``, ``resample``, ``bake``,
``simplify``, ``package``; and ``evaluate`` and ``demo_site``.

Each step package exports its options dataclass, ``run_<step>`` and ``<step>_status``
(the names ``mrgrid.steps`` looks up) and holds its internals and its benchmark. Modules
that drive Blender live in a ``blender/`` sub-package and import bpy at the top; nothing
else here imports bpy or pycolmap at import time, so the pure parts (sky model, VDTM
weights, composite maths) import and are tested without them.
"""
