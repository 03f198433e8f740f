"""Baseline: plain rendering of the textured simplified mesh (no view-dependent blending).

What a game engine would show with the same data: the dataset's simplified mesh with
one static texture. The texture is made from the same baked MR views the method
blends, so the comparison isolates the view-dependent rendering:

1. UV atlas of the simplified mesh by xatlas (``texture_size`` texels square);
2. the world position of every texel, rasterised in UV space on the GPU (moderngl,
   a float32 target: one draw call);
3. each texel's colour from the grid points' MR views (``mr_views/``, linear float +
   radial depth): among the views that see the texel (|depth − distance| within the
   viewer's visibility tolerance) the nearest grid point's, which sees it at the finest
   resolution; texels no view sees take the nearest view's colour; the charts are
   then dilated by a few texels so bilinear lookups at seams do not pick the background;
4. drawn with a textured-mesh shader; rays that miss the mesh show the nearest grid
   point's view along the ray (a sky box).

Output: 8-bit sRGB (H, W, 3), row 0 = top, like ``renders.render_views``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrgrid.conventions import encode_srgb8, sample_cube
from mrgrid.errors import InputError
from mrgrid.jsonio import read_json
from mrgrid.project import Project
from mrgrid.views import INDEX_FILE, read_view, view_filename

from .options import EvaluateOptions
from .renders import camera_of, viewer_options
from .viewpoints import View

#: Seams are dilated this many texels.
DILATE = 4

_UV_VS = """
#version 400
in vec3 in_pos; in vec2 in_uv; out vec3 v_world;
void main() { v_world = in_pos; gl_Position = vec4(in_uv * 2.0 - 1.0, 0.0, 1.0); }
"""
_UV_FS = """
#version 400
in vec3 v_world; out vec4 f_out;
void main() { f_out = vec4(v_world, 1.0); }
"""
_DRAW_VS = """
#version 400
uniform mat4 u_clip_from_world;
in vec3 in_pos; in vec2 in_uv; out vec2 v_uv;
void main() { v_uv = in_uv; gl_Position = u_clip_from_world * vec4(in_pos, 1.0); }
"""
_DRAW_FS = """
#version 400
uniform sampler2D u_tex; in vec2 v_uv; out vec4 f_out;
void main() { f_out = vec4(texture(u_tex, v_uv).rgb, 1.0); }
"""


def atlas(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (N, 3) float32, faces (F, 3) uint32, uv (N, 2) float32) of the mesh unwrapped by xatlas."""
    import xatlas

    vmap, f, uv = xatlas.parametrize(np.asarray(positions, np.float32), np.asarray(faces, np.uint32))
    return np.asarray(positions, np.float32)[vmap], np.asarray(f, np.uint32), np.asarray(uv, np.float32)


def texel_positions(ctx, verts: np.ndarray, faces: np.ndarray, uv: np.ndarray, size: int) -> np.ndarray:
    """(size, size, 4) float32: world position of each texel (row 0 = v 0) and coverage in the last channel."""
    prog = ctx.program(vertex_shader=_UV_VS, fragment_shader=_UV_FS)
    vbo = ctx.buffer(np.hstack([verts, uv]).astype(np.float32).tobytes())
    ibo = ctx.buffer(faces.astype(np.uint32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 2f", "in_pos", "in_uv")], index_buffer=ibo, index_element_size=4)
    tex = ctx.texture((size, size), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[tex])
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        vao.render()
        return np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(size, size, 4).copy()
    finally:
        for o in (fbo, tex, vao, ibo, vbo, prog):
            o.release()


def colour_texels(points: np.ndarray, views: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                  rel_tol: float, abs_tol: float) -> np.ndarray:
    """Linear RGB (N, 3) of world ``points`` (N, 3) from ``views`` [(centre, rgb cube, depth cube)]."""
    n = len(points)
    best = np.full(n, np.inf)
    out = np.zeros((n, 3), np.float32)
    nearest = np.full(n, np.inf)
    fallback = np.zeros((n, 3), np.float32)
    for centre, rgb, depth in views:
        d = points - centre
        dist = np.linalg.norm(d, axis=1)
        col = sample_cube(rgb, d, "bilinear").astype(np.float32)
        seen = sample_cube(depth[..., None], d, "nearest")[..., 0]
        visible = np.abs(seen - dist) <= seen * rel_tol + abs_tol
        take = visible & (dist < best)
        out[take], best[take] = col[take], dist[take]
        near = dist < nearest
        fallback[near], nearest[near] = col[near], dist[near]
    unseen = ~np.isfinite(best)
    out[unseen] = fallback[unseen]
    return out


def dilate(img: np.ndarray, covered: np.ndarray, steps: int) -> np.ndarray:
    """Grow the covered texels of ``img`` outwards by ``steps`` texels (mean of covered 4-neighbours)."""
    img, covered = img.astype(np.float32).copy(), covered.copy()
    for _ in range(steps):
        acc = np.zeros_like(img)
        cnt = np.zeros(covered.shape, np.float32)
        for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
            acc += np.roll(img * covered[..., None], shift, axis)
            cnt += np.roll(covered.astype(np.float32), shift, axis)
        grow = ~covered & (cnt > 0)
        img[grow] = acc[grow] / cnt[grow, None]
        covered |= grow
    return img


def load_mr_views(project: Project) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(centre, rgb cube, depth cube) of every baked MR view of the project."""
    grid = project.load().grid
    folder = project.path("mr_views")
    index = folder / INDEX_FILE
    points = sorted(int(k) for k in read_json(index).get("points", {})) if index.is_file() else []
    out = []
    for n in points:
        path = folder / view_filename(n)
        if path.is_file():
            rgb, depth, _ = read_view(path)
            out.append((grid.position(n), rgb, depth))
    if not out:
        raise InputError(folder, "no baked MR view for the textured-mesh baseline (run `mrgrid bake` first)")
    return out


def build_texture(ctx, project: Project, views: list[tuple[np.ndarray, np.ndarray, np.ndarray]], size: int,
                  out_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(verts, faces, uv, texture sRGB8 (size, size, 3)) of the project's simplified mesh coloured from
    ``views`` (``load_mr_views``); the atlas is saved as ``out_dir/atlas.png``."""
    from PIL import Image

    from online_viewer.dataset import ViewerDataset

    mesh = ViewerDataset.open(project.path("online"), validate="none").load_mesh()
    if mesh is None:
        raise InputError(project.path("online"), "the dataset has no mesh to texture")
    verts, faces, uv = atlas(mesh.positions, mesh.faces)
    texels = texel_positions(ctx, verts, faces, uv, size)
    covered = texels[..., 3] > 0.5
    o = viewer_options(16, 16, 60.0)
    lin = np.zeros((size, size, 3), np.float32)
    lin[covered] = colour_texels(texels[covered][:, :3].astype(np.float64), views, o.rel_tol, o.abs_tol)
    tex = encode_srgb8(np.clip(dilate(lin, covered, DILATE), 0.0, 1.0))
    out_dir.mkdir(parents=True, exist_ok=True)
    from mrgrid.atomic import atomic_path

    with atomic_path(out_dir / "atlas.png") as tmp:
        Image.fromarray(tex[::-1]).save(tmp, format="PNG")  # image row 0 = v 1
    return verts, faces, uv, tex


def render_textured_baseline(ctx, project: Project, views: list[View], options: EvaluateOptions,
                             out_dir: Path) -> dict[str, np.ndarray]:
    """``{view name: sRGB8}`` of the textured simplified mesh seen from each view."""
    from online_viewer.gl import offscreen_target, read_rgb

    mr_views = load_mr_views(project)
    verts, faces, uv, tex = build_texture(ctx, project, mr_views, options.texture_size, out_dir)
    centres = np.array([c for c, _, _ in mr_views])
    prog = ctx.program(vertex_shader=_DRAW_VS, fragment_shader=_DRAW_FS)
    vbo = ctx.buffer(np.hstack([verts, uv]).astype(np.float32).tobytes())
    ibo = ctx.buffer(faces.astype(np.uint32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 2f", "in_pos", "in_uv")], index_buffer=ibo, index_element_size=4)
    gl_tex = ctx.texture((tex.shape[1], tex.shape[0]), 3, np.ascontiguousarray(tex).tobytes())
    gl_tex.build_mipmaps()
    gl_tex.filter = (ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR)
    w, h = options.width, options.height
    target = offscreen_target(ctx, (w, h))
    vo = viewer_options(w, h, options.fov_y_deg)
    out = {}
    try:
        for view in views:
            cam = camera_of(view, options.fov_y_deg)
            clip = cam.projection(w / h, vo.near_m, vo.far_m) @ cam.view_matrix()
            target.use()
            target.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable_only(ctx.DEPTH_TEST)
            prog["u_clip_from_world"].write(clip.T.astype("f4").tobytes())
            gl_tex.use(0)
            prog["u_tex"].value = 0
            vao.render()
            ctx.finish()
            img = read_rgb(target)
            alpha = np.frombuffer(target.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)[::-1, :, 3]
            miss = alpha == 0
            if miss.any():
                _, rgb, _ = mr_views[int(np.argmin(np.linalg.norm(centres - np.asarray(view.position), axis=1)))]
                dirs = cam.pixel_dirs(w, h)[miss]
                img[miss] = encode_srgb8(np.clip(sample_cube(rgb, dirs, "bilinear"), 0.0, 1.0))
            out[view.name] = img
    finally:
        for o in (target, gl_tex, vao, ibo, vbo, prog):
            o.release()
    return out
