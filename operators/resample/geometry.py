"""Pure-numpy parts of the offline VDTM (no GL): face projections, penalties, camera choice, mesh.

Cube-face rendering with a GL camera: for grid point ``g`` and face ``f`` with the GL
table's axes ``sc_f``, ``tc_f``, ``ma_f`` (``mrgrid.conventions.cube_face_axes``), the
matrix ``face_clip_from_world(f, g, near, far)`` maps a world point ``p`` to clip space
with ``x_clip = sc_f·(p − g)``, ``y_clip = tc_f·(p − g)``, ``w_clip = ma_f·(p − g)``.
Framebuffer pixel (x = col, y = row), with GL's window y counted from the first row in
memory, then sees exactly the direction ``cube_dirs(S)[f, row, col]``: ``fbo.read()``
returns the face in the cube storage layout (row 0 = t ≈ 0) with no flip. The matrix is
a reflection (det < 0), so GL's front/back facing is inverted; the shaders never use it.

Eq. 5 penalty: the distance from a camera centre ``c`` to the desired ray, the half-line
from ``g`` along unit ``r`` (towards the polygon centre, or a sky direction)::

    w = c − g,   t = max(w·r, 0),   penalty = |w − t r|

so ``penalty ≤ |c − g|`` for every ray: the k cameras nearest to ``g`` have the smallest
worst-case penalty, which is how ``select_cameras`` bounds the work (Buehler et al. 2001).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrgrid.conventions import cube_face_axes

#: glTF is +Y up: ENU (east, north, up) = (x, −z, y) of glTF (``tests/helpers/synth_dataset``).


def face_clip_from_world(face: int, centre: np.ndarray, near: float, far: float) -> np.ndarray:
    """(4, 4) clip_from_world of cube face ``face`` seen from ``centre`` (module docstring)."""
    if not 0 < near < far:
        raise ValueError(f"{near=}, {far=} but expected 0 < near < far")
    sc, tc, ma = (a[face] for a in cube_face_axes())
    c = np.asarray(centre, float).reshape(3)
    a, b = (far + near) / (far - near), -2.0 * far * near / (far - near)
    m = np.zeros((4, 4))
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = sc, tc, a * ma, ma
    m[:3, 3] = -m[:3, :3] @ c
    m[2, 3] += b
    m[3, 3] = -ma @ c
    return m


def penalty(centres: np.ndarray, point: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """Eq. 5 penalty (..., N): distance of each camera centre (N, 3) to each half-line
    from ``point`` (3,) along unit ``rays`` (..., 3)."""
    w = np.asarray(centres, float) - np.asarray(point, float)
    r = np.asarray(rays, float)[..., None, :]
    t = np.maximum(np.sum(w * r, axis=-1), 0.0)
    return np.linalg.norm(w - t[..., None] * r, axis=-1)


def select_cameras(centres: np.ndarray, point: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` camera centres (N, 3) nearest to ``point``, nearest first
    (ties by index, so the choice is deterministic)."""
    d = np.linalg.norm(np.asarray(centres, float) - np.asarray(point, float), axis=-1)
    return np.lexsort((np.arange(len(d)), d))[: max(int(k), 0)]


def load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices float32 (V, 3) in ENU metres, faces uint32 (F, 3)) of a triangle mesh file,
    read and checked by ``mrgrid.meshes.load_mesh`` (glTF's +Y up converted there)."""
    from mrgrid.meshes import load_mesh as load_enu

    mesh = load_enu(path)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)
