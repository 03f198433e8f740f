"""Pipeline step implementations (``run_<step>``, ``<step>_status``, options), one module per step.

Modules here that drive Blender import bpy inside the functions that need it; the
rest (sky model, VDTM weights, grid maths) import without bpy or pycolmap.
"""
