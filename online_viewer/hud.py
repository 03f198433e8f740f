"""The window's overlay: a text HUD and a mini-map of the grid, drawn with Pillow into one texture.

``hud_image`` returns an RGBA image (row 0 = top): the text lines at the top left and,
below them, the mini-map: every grid point (missing or unreadable ones in red), the
cell holding the viewpoint, the blended neighbours as discs sized by their weight and
the camera as a dot with a heading line. ``Overlay`` uploads it and draws it with
alpha blending over the frame (``shaders/overlay.glsl``).
"""

from __future__ import annotations

import math

import numpy as np

MAP_SIZE = 200
LINE_H = 14
PANEL_W = 360


def hud_image(lines: list[str], grid, position: np.ndarray, heading_rad: float,
              blend: list[tuple[int, float]], bad: set[int], missing: set[int]) -> np.ndarray:
    """(H, W, 4) uint8 RGBA overlay (see the module docstring)."""
    from PIL import Image, ImageDraw

    text_h = LINE_H * len(lines) + 8
    img = Image.new("RGBA", (PANEL_W, text_h + MAP_SIZE + 8), (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    draw.rectangle((0, 0, PANEL_W - 1, text_h), fill=(0, 0, 0, 150))
    for n, line in enumerate(lines):
        draw.text((6, 4 + n * LINE_H), line, fill=(255, 255, 255, 255))
    _minimap(draw, (4, text_h + 4), grid, position, heading_rad, blend, bad, missing)
    return np.asarray(img)


def _minimap(draw, origin, grid, position, heading, blend, bad, missing) -> None:
    ox, oy = origin
    lo, hi = grid.bounds()
    span = max(float(np.max(hi[:2] - lo[:2])), 1e-6)
    scale = (MAP_SIZE - 20) / span

    def to_px(x: float, y: float) -> tuple[float, float]:
        return ox + 10 + (x - lo[0]) * scale, oy + MAP_SIZE - 10 - (y - lo[1]) * scale

    draw.rectangle((ox, oy, ox + MAP_SIZE, oy + MAP_SIZE), fill=(0, 0, 0, 150))
    nx, ny, _ = grid.shape
    dot = 1 if nx * ny > 400 else 2
    k = grid.cell(position).base[2]
    for j in range(ny):
        for i in range(nx):
            idx = grid.index(i, j, k)
            x, y = to_px(*grid.position(idx)[:2])
            colour = (230, 60, 60, 255) if idx in bad or idx in missing else (170, 170, 170, 255)
            draw.rectangle((x - dot, y - dot, x + dot, y + dot), fill=colour)
    for idx, w in blend:
        x, y = to_px(*grid.position(idx)[:2])
        r = 2 + 8 * math.sqrt(max(w, 0.0))
        draw.ellipse((x - r, y - r, x + r, y + r), outline=(255, 220, 60, 255), width=2)
    q = grid.clamp(position)
    cx, cy = to_px(q[0], q[1])
    hx, hy = cx + 14 * math.sin(heading), cy - 14 * math.cos(heading)
    draw.line((cx, cy, hx, hy), fill=(80, 200, 255, 255), width=2)
    draw.ellipse((cx - 4, cy - 4, cx + 4, cy + 4), fill=(80, 200, 255, 255))


class Overlay:
    """An RGBA image drawn over the frame at the top-left corner, pixel for pixel."""

    def __init__(self, ctx):
        from .gl import program

        self.ctx = ctx
        self.prog = program(ctx, "overlay")
        self.vao = ctx.vertex_array(self.prog, [])
        self.texture = None

    def set_image(self, rgba: np.ndarray) -> None:
        h, w = rgba.shape[:2]
        if self.texture is None or self.texture.size != (w, h):
            if self.texture is not None:
                self.texture.release()
            self.texture = self.ctx.texture((w, h), 4)
        self.texture.write(np.ascontiguousarray(rgba).tobytes())

    def draw(self, target_size: tuple[int, int], unit: int = 5) -> None:
        if self.texture is None:
            return
        tw, th = target_size
        w, h = self.texture.size
        x0, y1 = -1.0, 1.0
        x1, y0 = -1.0 + 2.0 * w / tw, 1.0 - 2.0 * h / th
        self.ctx.enable_only(self.ctx.BLEND)
        self.ctx.blend_func = self.ctx.SRC_ALPHA, self.ctx.ONE_MINUS_SRC_ALPHA
        self.texture.use(unit)
        self.prog["u_image"].value = unit
        self.prog["u_rect"].value = (x0, y0, x1, y1)
        self.vao.render(mode=self.ctx.TRIANGLE_STRIP, vertices=4)
        self.ctx.disable(self.ctx.BLEND)

    def release(self) -> None:
        if self.texture is not None:
            self.texture.release()
        self.vao.release()
        self.prog.release()
