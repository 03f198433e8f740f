"""The Blender half of the demo site: every module here imports bpy.

``scene`` (the truth scene from the pure geometry), ``capture`` (the 360° captures),
``reference`` (the truth scene rendered from any viewpoint).
"""
