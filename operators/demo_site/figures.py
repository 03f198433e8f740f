"""Figures of a demo site: a contact sheet of the captures and an annotated top view (no bpy)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_bytes

MAX_BYTES = 290_000


def write_png(path: str | Path, img: np.ndarray) -> Path:
    """Write a uint8 image (H, W[, 3]) as PNG atomically (deterministic bytes for the same pixels)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=6)
    return write_bytes(path, buf.getvalue())


#: Colours of the annotations, kept exact when a figure is reduced to a palette.
FLIGHT, GPS, GRID, PALACE, WHITE, BLACK, MASK = ((60, 200, 255), (255, 140, 0), (255, 40, 200), (255, 220, 60),
                                                 (255, 255, 255), (0, 0, 0), (230, 40, 40))
KEEP = (FLIGHT, GPS, GRID, PALACE, WHITE, BLACK, MASK)


def _quantize(img, colors: int):
    """A palette image of ``colors`` entries whose last ones are exactly the annotation colours."""
    from PIL import Image

    img = img.convert("RGB")
    n = colors - len(KEEP)
    base = img.quantize(colors=n, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    pal = base.getpalette()[: 3 * n]
    pal += [0] * (3 * n - len(pal))
    for c in KEEP:
        pal += list(c)
    pal_img = Image.new("P", (1, 1))
    pal_img.putpalette(pal + [0] * (768 - len(pal)))
    return img.quantize(palette=pal_img, dither=Image.Dither.NONE)


def _png_bytes(img, colors: int | None) -> bytes:
    im = img if colors is None else _quantize(img, colors)
    buf = io.BytesIO()
    im.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def save_small_png(path: str | Path, img, max_bytes: int = MAX_BYTES) -> int:
    """Write ``img`` (PIL) as a PNG under ``max_bytes``: full colour, else fewer palette colours, else smaller."""
    from PIL import Image

    for scale in (1.0, 0.85, 0.7, 0.55, 0.4):
        im = img if scale == 1.0 else img.resize((int(img.width * scale), int(img.height * scale)), Image.LANCZOS)
        for colors in (None, 256, 128, 64):
            data = _png_bytes(im, colors)
            if len(data) <= max_bytes:
                write_bytes(path, data)
                return len(data)
    write_bytes(path, data)
    return len(data)


def contact_sheet(images: list[np.ndarray], labels: list[str], mask: np.ndarray | None = None,
                  thumb_w: int = 200, cols: int = 6):
    """A PIL image: thumbnails (sRGB uint8 (H, W, 3)) in a grid with labels; ``mask`` outlined in red."""
    from PIL import Image, ImageDraw

    th = thumb_w // 2
    rows = (len(images) + cols - 1) // cols
    pad, lab = 4, 14
    sheet = Image.new("RGB", (cols * (thumb_w + pad) + pad, rows * (th + lab + pad) + pad), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    edge = None
    if mask is not None:
        m = np.asarray(Image.fromarray(mask.astype(np.uint8) * 255).resize((thumb_w, th), Image.NEAREST)) > 127
        edge = m & ~(np.roll(m, 1, 0) & np.roll(m, -1, 0) & np.roll(m, 1, 1) & np.roll(m, -1, 1))
    for k, (img, text) in enumerate(zip(images, labels, strict=True)):
        t = np.asarray(Image.fromarray(img).resize((thumb_w, th), Image.LANCZOS)).copy()
        if edge is not None:
            t[edge] = MASK
        x = pad + (k % cols) * (thumb_w + pad)
        y = pad + (k // cols) * (th + lab + pad)
        sheet.paste(Image.fromarray(t), (x, y + lab))
        draw.text((x + 2, y + 1), text, fill=WHITE)
    return sheet


def annotate_top_view(img: np.ndarray, half: float, centres: np.ndarray, gps_enu: np.ndarray,
                      grid_xy: np.ndarray, outlines: list[tuple[float, float, float, float]], title: str):
    """A PIL image: the orthographic top view (sRGB uint8, square, ±``half`` m) with the flight,
    GPS fixes, grid points and the virtual palace's outline drawn on it."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img).convert("RGB")
    n = im.width
    draw = ImageDraw.Draw(im)

    def px(x, y):
        return ((x + half) / (2 * half) * n, (half - y) / (2 * half) * n)

    for x0, y0, x1, y1 in outlines:
        pts = [px(x0, y0), px(x1, y0), px(x1, y1), px(x0, y1), px(x0, y0)]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            _dashed(draw, a, b, PALACE)
    for x, y in grid_xy:
        u, v = px(x, y)
        draw.rectangle([u - 4, v - 4, u + 4, v + 4], fill=GRID, outline=BLACK)
    draw.line([px(x, y) for x, y in centres[:, :2]], fill=FLIGHT, width=2)
    for (x, y), (gx, gy) in zip(centres[:, :2], gps_enu[:, :2], strict=True):
        u, v = px(gx, gy)
        draw.line([px(x, y), (u, v)], fill=GPS, width=2)
        draw.line([(u - 4, v - 4), (u + 4, v + 4)], fill=GPS, width=2)
        draw.line([(u - 4, v + 4), (u + 4, v - 4)], fill=GPS, width=2)
    for k, (x, y) in enumerate(centres[:, :2]):
        u, v = px(x, y)
        draw.ellipse([u - 4, v - 4, u + 4, v + 4], fill=FLIGHT, outline=BLACK)
        draw.text((u + 5, v - 12), str(k), fill=WHITE)
    # scale bar (100 m) and north arrow
    u0, v0 = px(-half * 0.92, -half * 0.92)
    u1, _ = px(-half * 0.92 + 100, 0)
    draw.line([(u0, v0), (u1, v0)], fill=WHITE, width=3)
    draw.text((u0, v0 - 14), "100 m", fill=WHITE)
    ua, va = px(half * 0.9, half * 0.8)
    draw.polygon([(ua, va - 18), (ua - 7, va), (ua + 7, va)], fill=WHITE)
    draw.text((ua - 3, va + 2), "N", fill=WHITE)
    draw.rectangle([0, 0, 250, 78], fill=BLACK)
    draw.text((6, 4), title, fill=WHITE)
    legend = [("flight / captures", FLIGHT), ("GPS fix (error x1)", GPS), ("grid points", GRID),
              ("virtual palace (outline)", PALACE)]
    for k, (text, col) in enumerate(legend):
        y = 20 + 13 * k
        draw.rectangle([6, y + 3, 14, y + 10], fill=col)
        draw.text((18, y), text, fill=WHITE)
    return im


def _dashed(draw, a, b, fill, dash: float = 6.0) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    steps = max(1, int(length / dash))
    for k in range(0, steps, 2):
        p = a + (b - a) * k / steps
        q = a + (b - a) * min(k + 1, steps) / steps
        draw.line([tuple(p), tuple(q)], fill=fill, width=2)
