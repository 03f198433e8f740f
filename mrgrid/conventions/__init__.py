"""mrgrid conventions (docs/conventions.md section 2): frames, projections, cube layout, depth, colour.

World frame: site ENU in metres, +X east, +Y north, +Z up (= Blender's world frame).
Every function is pure numpy (no bpy), vectorised over leading dimensions, and names
its frames (``dirs_in_world``, ``world_from_cam``).  Modules:

- ``equirect``: Blender/Cycles equirect mapping, pixel (x right, y down from the top row).
- ``cube``: OpenGL cube maps (face order +X -X +Y -Y +Z -Z, GL Table 8.19), on-disk strip.
- ``resample``: equirect <-> cube map.
- ``skyimg``: equisolid-angle sky images (paper Sec. 4.2).
- ``depth``: radial depth, ``SKY_DEPTH``, planar <-> radial for Blender Z passes.
- ``colour``: sRGB transfer functions, 8-bit codes.
- ``blender_cameras``: camera rotations for cube-face and equirect captures in Blender.

The GLSL side lives in ``mrgrid/glsl/cube.glsl`` (``glsl_source()`` returns it).
"""

from __future__ import annotations

from importlib import resources

from .blender_cameras import (
    cube_face_from_blender_render,
    cube_face_render_dirs_in_cam,
    cube_face_world_from_cam,
    equirect_world_from_cam,
)
from .colour import decode_srgb8, encode_srgb8, linear_to_srgb, srgb_to_linear
from .cube import (
    CUBE_FACE_NAMES,
    CUBE_SAMPLE_MODES,
    cube_dirs,
    cube_face_axes,
    cube_texel_from_dirs,
    cube_to_strip,
    dirs_from_cube_texel,
    filter_taps,
    sample_cube,
    strip_to_cube,
)
from .depth import SKY_DEPTH, planar_from_radial, radial_from_planar
from .equirect import (
    EQUIRECT_SAMPLE_MODES,
    dirs_from_equirect_px,
    equirect_dirs,
    equirect_pixel_solid_angle,
    equirect_px_from_dirs,
    sample_equirect,
)
from .resample import cube_from_equirect, equirect_from_cube
from .skyimg import (
    dirs_from_skyimg_px,
    skyimg_dirs,
    skyimg_pixel_solid_angle,
    skyimg_px_from_dirs,
)


def glsl_source() -> str:
    """The text of ``mrgrid/glsl/cube.glsl`` (paste it after the shader's ``#version``)."""
    return resources.files("mrgrid").joinpath("glsl/cube.glsl").read_text(encoding="utf-8")


__all__ = [
    "CUBE_FACE_NAMES",
    "SKY_DEPTH",
    "cube_dirs",
    "cube_face_axes",
    "cube_face_from_blender_render",
    "cube_face_render_dirs_in_cam",
    "cube_face_world_from_cam",
    "cube_from_equirect",
    "cube_texel_from_dirs",
    "cube_to_strip",
    "decode_srgb8",
    "dirs_from_cube_texel",
    "dirs_from_equirect_px",
    "dirs_from_skyimg_px",
    "encode_srgb8",
    "equirect_dirs",
    "equirect_from_cube",
    "equirect_pixel_solid_angle",
    "equirect_px_from_dirs",
    "equirect_world_from_cam",
    "glsl_source",
    "linear_to_srgb",
    "planar_from_radial",
    "radial_from_planar",
    "sample_cube",
    "filter_taps",
    "CUBE_SAMPLE_MODES",
    "EQUIRECT_SAMPLE_MODES",
    "sample_equirect",
    "skyimg_dirs",
    "skyimg_pixel_solid_angle",
    "skyimg_px_from_dirs",
    "srgb_to_linear",
    "strip_to_cube",
]
