"""The proxy triangles that can receive a live object's shadow (docs/live-objects.md).

A receiver point lies in an object's shadow only where its light-space position (the sun's
orthographic frustum) falls inside the object's own light-space footprint. So per frame the
proxy triangles whose light-space bounding box meets a footprint are selected (numpy; the
triangles' light-space boxes are recomputed only when the frustum moves) and only they are
drawn by the receiver pass: its per-pixel cost then follows the shadows, not the screen.
"""

from __future__ import annotations

import numpy as np


def footprints(boxes: list[np.ndarray], light: np.ndarray, margin: float) -> np.ndarray:
    """(K, 4) light-space uv rectangles (u0, v0, u1, v1) of objects' world box corners (8, 4), widened by ``margin``."""
    out = []
    for corners in boxes:
        uv = (corners @ light.T)[:, :2] * 0.5 + 0.5
        out.append([*(uv.min(0) - margin), *(uv.max(0) + margin)])
    return np.array(out, float).reshape(-1, 4)


class Receivers:
    """Selects and draws the receiving triangles of one proxy mesh (a ``GpuMesh``)."""

    def __init__(self, ctx, gpu_mesh):
        self.ctx, self.gpu_mesh = ctx, gpu_mesh
        mesh = gpu_mesh.mesh
        self.faces = np.ascontiguousarray(mesh.faces, np.uint32)
        self.tri = mesh.positions[mesh.faces].astype(np.float64)  # (F, 3, 3)
        self.nbo = ctx.buffer(mesh.vertex_normals().tobytes())
        self.ibo = ctx.buffer(reserve=max(12, 12 * min(len(self.faces), 4096)), dynamic=True)
        self.count = 0
        self._light: bytes | None = None
        self._bbox = np.zeros((0, 4))
        self._vaos: dict[int, object] = {}

    def select(self, light: np.ndarray, rects: np.ndarray) -> int:
        """Keep the triangles whose light-space box meets one of ``rects``; their number."""
        key = np.asarray(light, np.float64).tobytes()
        if key != self._light:
            uv = (self.tri @ light[:2, :3].T + light[:2, 3]) * 0.5 + 0.5  # (F, 3, 2)
            self._bbox, self._light = np.concatenate([uv.min(1), uv.max(1)], axis=1), key
        b = self._bbox
        hit = np.zeros(len(b), bool)
        for r in rects:
            hit |= (b[:, 0] <= r[2]) & (b[:, 2] >= r[0]) & (b[:, 1] <= r[3]) & (b[:, 3] >= r[1])
        data = self.faces[hit].tobytes()
        if len(data) > self.ibo.size:
            self.ibo.orphan(len(data))
            self._vaos.clear()
        if data:
            self.ibo.write(data)
        self.count = int(hit.sum())
        return self.count

    def draw(self, prog) -> None:
        """Draw the selected triangles with ``prog`` (``in_position``, ``in_normal``)."""
        if not self.count:
            return
        vao = self._vaos.get(prog.glo)
        if vao is None:
            vao = self._vaos[prog.glo] = self.ctx.vertex_array(
                prog, [(self.gpu_mesh.vbo, "3f", "in_position"), (self.nbo, "3f", "in_normal")], self.ibo, 4)
        vao.render(vertices=3 * self.count)

    def release(self) -> None:
        for obj in (*self._vaos.values(), self.nbo, self.ibo):
            obj.release()
