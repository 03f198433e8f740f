"""A mesh uploaded to the GPU once, drawn by any of the viewer's programs."""

from __future__ import annotations

import numpy as np

from .dataset import MeshData


class GpuMesh:
    """A mesh uploaded once, with a depth-only VAO and (lazily) a smooth-shaded one."""

    def __init__(self, ctx, mesh: MeshData):
        self.ctx, self.mesh = ctx, mesh
        self.vbo = ctx.buffer(np.ascontiguousarray(mesh.positions, dtype="f4").tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(mesh.faces, dtype="u4").tobytes())
        self._vaos: dict[int, object] = {}
        self._nbo = None

    def vao(self, prog):
        """The VAO drawing this mesh with ``prog`` (positions, and normals if it reads them)."""
        vao = self._vaos.get(prog.glo)
        if vao is None:
            content = [(self.vbo, "3f", "in_position")]
            if "in_normal" in prog:
                if self._nbo is None:
                    self._nbo = self.ctx.buffer(self.mesh.vertex_normals().tobytes())
                content.append((self._nbo, "3f", "in_normal"))
            vao = self._vaos[prog.glo] = self.ctx.vertex_array(prog, content, self.ibo, 4)
        return vao

    def release(self) -> None:
        for obj in (*self._vaos.values(), self.vbo, self.ibo, self._nbo):
            if obj is not None:
                obj.release()
