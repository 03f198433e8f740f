"""The Blender half of the bake: every module here imports bpy (or runs inside Blender).

``scene`` (open or build the project's scene), ``importer`` (real mesh, virtual models,
grid and captures into it), ``render`` (the six faces of a point, the composite, headless
and per-face timer bakes), ``preview`` (one face in the viewport), ``batch`` (the
``blender -b … --python batch.py`` entry) and ``farm_worker`` (one farm task).
"""
