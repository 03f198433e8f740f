"""GL helpers of the viewer: shader sources with defines, programs, uniforms, offscreen targets and read-back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHADER_DIR = Path(__file__).resolve().parent / "shaders"


def _shader_file(name: str) -> str:
    return (SHADER_DIR / name).read_text(encoding="utf-8")


def shader_source(name: str, stage: str, defines: dict[str, object] | None = None) -> str:
    """Text of ``shaders/<name>.glsl`` for ``stage`` (``VERTEX_SHADER`` …), moderngl-window style.

    ``#define``s go right after the ``#version`` line; ``#include "x.glsl"`` lines are
    replaced by that file of ``shaders/``.
    """
    first, rest = _shader_file(f"{name}.glsl").split("\n", 1)
    extra = "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
    lines = [(_shader_file(line.split('"')[1]) if line.startswith("#include ") else line)
             for line in rest.split("\n")]
    return f"{first}\n#define {stage} 1\n{extra}" + "\n".join(lines)


def program(ctx, name: str, defines: dict[str, object] | None = None):
    """The moderngl program of ``shaders/<name>.glsl`` with ``defines``."""
    return ctx.program(vertex_shader=shader_source(name, "VERTEX_SHADER", defines),
                       fragment_shader=shader_source(name, "FRAGMENT_SHADER", defines))


def set_uniforms(prog, **values) -> None:
    """Set uniforms that the compiler kept (an unused uniform is optimised away)."""
    for name, value in values.items():
        if name in prog:
            uniform = prog[name]
            if isinstance(value, list) and uniform.array_length == 1:
                value = value[0]
            uniform.value = value


def mat_bytes(m: np.ndarray) -> bytes:
    """A numpy (4, 4) matrix as the column-major float32 bytes GLSL's mat4 takes."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


def read_rgb(fbo) -> np.ndarray:
    """(H, W, 3) uint8 image of a framebuffer's first colour attachment, row 0 = TOP."""
    w, h = fbo.size
    data = np.frombuffer(fbo.read(components=3, alignment=1), dtype=np.uint8).reshape(h, w, 3)
    return np.ascontiguousarray(data[::-1])


def offscreen_target(ctx, size: tuple[int, int]):
    """An RGBA8 + depth framebuffer of ``size`` (EGL contexts have no default framebuffer)."""
    return ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4)],
                           depth_attachment=ctx.depth_renderbuffer(size))
