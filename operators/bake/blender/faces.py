"""One grid point's six cube faces rendered by Cycles, each inside its rectangle, passes read back (imports bpy)."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from mrgrid.conventions import (
    cube_face_from_blender_render,
    cube_face_render_dirs_in_cam,
    cube_face_world_from_cam,
    equirect_from_cube,
    radial_from_planar,
)
from mrgrid.quiet import quiet
from operators.bake import exr_io
from operators.bake.blender import scene as bake_scene
from operators.bake.blender.render_settings import configure_render
from operators.bake.influence import Rect
from operators.bake.options import BakeOptions

ENV_IMAGE = "mrgrid_real_view"
#: Equirect width of the world light per cube-face texel (4 S × 2 S keeps the cube's angular resolution).
ENV_WIDTH_PER_FACE_TEXEL = 4


log = logging.getLogger("mrgrid.bake")



def set_border(scene: bpy.types.Scene, rect: Rect, size: int) -> None:
    """Cycles renders only ``rect`` (grown by a texel against Blender's rounding; the whole face: no border).

    The GL face is Blender's image bottom row first, so GL rows are Blender's y from the bottom.
    """
    r = scene.render
    r0, r1, c0, c1 = rect
    if (r0, r1, c0, c1) == (0, size, 0, size):
        r.use_border = False
        return
    r.use_border, r.use_crop_to_border = True, False
    r.border_min_x, r.border_max_x = max(c0 - 1, 0) / size, min(c1 + 1, size) / size
    r.border_min_y, r.border_max_y = max(r0 - 1, 0) / size, min(r1 + 1, size) / size




def set_linear(img: bpy.types.Image) -> None:
    """Mark a float image as scene-linear Rec.709 (named "Linear" before Blender 4)."""
    for name in ("Linear Rec.709", "Linear"):
        try:
            img.colorspace_settings.name = name
            return
        except TypeError:
            continue


@dataclass
class PointPasses:
    """One grid point's passes in the GL cube layout."""

    combined: np.ndarray
    """(6, S, S, 4) premultiplied RGBA of the virtual objects."""
    shadow: np.ndarray
    """(6, S, S, 3) shadow-catcher factor (denoised when denoising is on)."""
    noisy_shadow: np.ndarray
    """(6, S, S, 3) the factor before denoising (the same array without denoising)."""
    z_radial: np.ndarray
    """(6, S, S) radial depth of the first surface (real or virtual)."""


class FaceRenderer:
    """Renders the six faces of one grid point at a time in the current scene."""

    def __init__(self, scene: bpy.types.Scene, face_size: int, options: BakeOptions):
        self.scene, self.size = scene, face_size
        self.camera = bake_scene.ensure_camera(scene)
        scene.camera = self.camera
        configure_render(scene, options, face_size)
        self.env_node = bake_scene.find_env_node(scene.world)
        self._tmp = tempfile.TemporaryDirectory(prefix="mrgrid-bake-")
        self.io = exr_io.backend()
        self._dirs = cube_face_render_dirs_in_cam(face_size)
        self._faces: list[dict[str, np.ndarray] | None] = []
        self._rects: list[Rect | None] = []
        self._serial = 0

    def world_equirect(self, real_rgb: np.ndarray) -> np.ndarray:
        """The real view (6, S, S, 3) as the 4 S × 2 S equirect (H, W, 3) the world light shows."""
        w, h = ENV_WIDTH_PER_FACE_TEXEL * self.size, ENV_WIDTH_PER_FACE_TEXEL * self.size // 2
        return equirect_from_cube(np.asarray(real_rgb, np.float32), w, h).astype(np.float32)

    def set_environment(self, eq: np.ndarray) -> None:
        """The world light = the equirect ``eq`` (``world_equirect``) in ``mrgrid_env``.

        Measured in Blender 5.0.1: with persistent data Cycles keeps an image's pixels even
        when they change and the world is tagged, so each point gets a new image datablock
        (the previous one is removed); and the world's automatic importance map costs
        about 4 s per change, so an automatic map is set to the equirect's width.
        """
        h, w = eq.shape[:2]
        rgba = np.concatenate([eq, np.ones((h, w, 1), np.float32)], axis=-1)[::-1]  # Blender: bottom row first
        self._serial += 1
        img = bpy.data.images.new(f"{ENV_IMAGE}.{self._serial:05d}", w, h, alpha=True, float_buffer=True)
        set_linear(img)
        img.pixels.foreach_set(np.ascontiguousarray(rgba).ravel())
        old, self.env_node.image = self.env_node.image, img
        if old is not None and old.name.startswith(ENV_IMAGE) and old.users == 0:
            bpy.data.images.remove(old)
        wc = self.scene.world.cycles
        if wc.sampling_method == "AUTOMATIC":
            wc.sampling_method = "MANUAL"
            wc.sample_map_resolution = w

    def render_face(self, position: np.ndarray, face: int, rect: Rect | None) -> None:
        """Render cube face ``face`` seen from ``position`` (ENU metres) inside ``rect`` and keep its passes.

        ``rect`` = (row0, row1, col0, col1) of the GL-layout face (end-exclusive); None: nothing
        is rendered and the face's passes say "no influence" (transparent, factor 1, sky depth).
        """
        if face == 0:
            self._faces, self._rects = [], []
        s = self.size
        self._rects.append(rect)
        if rect is None:
            self._faces.append(None)
            return
        m = np.eye(4)
        m[:3, :3] = cube_face_world_from_cam()[face]
        m[:3, 3] = position
        self.camera.matrix_world = Matrix(m.tolist())
        set_border(self.scene, rect, s)
        path = Path(self._tmp.name) / f"face{face}.exr"
        self.scene.render.filepath = str(path)
        with quiet():
            bpy.ops.render.render(write_still=True, scene=self.scene.name)
        self._faces.append(self.io.read_passes(path))

    @property
    def rects(self) -> list[Rect | None]:
        """The rectangles of the faces rendered since face 0 (None = not rendered)."""
        return list(self._rects)

    def passes(self) -> PointPasses:
        """The six faces rendered since face 0, flipped into the GL layout, depth made radial.

        Outside each face's rectangle the passes are neutral: α = 0, factor 1, sky depth.
        """
        if len(self._faces) != 6:
            raise RuntimeError(f"{len(self._faces)} faces rendered, expected 6")
        s = self.size
        comb = np.zeros((6, s, s, 4), np.float32)
        shadow = np.ones((6, s, s, 3), np.float32)
        noisy = np.ones((6, s, s, 3), np.float32)
        z = np.full((6, s, s), np.inf, np.float32)
        gl = cube_face_from_blender_render
        for f, (p, rect) in enumerate(zip(self._faces, self._rects, strict=True)):
            if p is None:
                continue
            r0, r1, c0, c1 = rect
            inside = (slice(r0, r1), slice(c0, c1))
            comb[f][inside] = gl(p["Combined"])[inside]
            if "Shadow Catcher" not in p:
                raise RuntimeError("the render has no Shadow Catcher pass (view layer's Cycles pass disabled?)")
            shadow[f][inside] = gl(p["Shadow Catcher"])[inside]
            noisy[f][inside] = gl(p.get("Noisy Shadow Catcher", p["Shadow Catcher"]))[inside]
            z[f][inside] = gl(radial_from_planar(p["Depth.Z"], self._dirs))[inside]
        return PointPasses(comb, shadow, noisy, z)

    def close(self) -> None:
        self.io.close()
        self._tmp.cleanup()


__all__ = ["ENV_IMAGE", "FaceRenderer", "PointPasses", "set_border", "set_linear"]
