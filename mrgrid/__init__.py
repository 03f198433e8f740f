"""mrgrid: mixed-reality world exploration by image-based rendering on a grid of viewpoints.

The package ``mrgrid`` holds what every step shares and that never imports bpy or
pycolmap: the conventions (frames, projections, cube-face layout, depth, colour),
the viewpoint grid, the dataset format, the project-folder layout, atomic file
writes and the ``mrgrid`` command line. The pipeline steps live in ``operators``,
the viewer in ``online_viewer`` and the Blender extension in ``blender_addon``.
"""

__version__ = "0.1.0"
