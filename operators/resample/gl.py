"""The OpenGL context and the VDTM programs (moderngl; GLSL 4.30, runs on llvmpipe and any GPU).

Headless contexts come from EGL (``create_standalone_context(backend="egl")``); where
EGL is missing (macOS, some Windows drivers) the platform's default standalone context
is tried. An EGL context has no default framebuffer: every draw here targets an FBO.

Shaders are ``.glsl`` files in ``shaders/`` holding every stage behind
``#if defined VERTEX_SHADER / GEOMETRY_SHADER / FRAGMENT_SHADER`` (as moderngl-window
does); a program's source is ``#version 430`` + the stage define + the program's defines +
``mrgrid/glsl/cube.glsl`` + ``shaders/common.glsl`` + the file.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import numpy as np

from mrgrid.conventions import glsl_source
from mrgrid.errors import MrgridError

GLSL_VERSION = "#version 430\n"
STAGES = {"vertex_shader": "VERTEX_SHADER", "geometry_shader": "GEOMETRY_SHADER",
          "fragment_shader": "FRAGMENT_SHADER"}


def create_context() -> Any:
    """A standalone moderngl context with OpenGL ≥ 4.3 (EGL first)."""
    import moderngl

    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_standalone_context(require=430, **kwargs)
        except Exception as exc:  # noqa: BLE001 - each backend fails in its own way
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}")
    raise MrgridError("no OpenGL 4.3 context (resample needs one; llvmpipe through EGL is enough): "
                      + "; ".join(errors))


def shader_text(name: str) -> str:
    """The text of ``shaders/<name>.glsl``."""
    return resources.files(__package__).joinpath("shaders", f"{name}.glsl").read_text(encoding="utf-8")


def stage_source(name: str, stage: str, defines: dict[str, Any]) -> str:
    """Full source of one stage (``STAGES`` key) of ``shaders/<name>.glsl``."""
    lines = [GLSL_VERSION, f"#define {STAGES[stage]}\n"]
    lines += [f"#define {k} {v}\n" for k, v in defines.items()]
    lines += [glsl_source(), "\n", shader_text("common"), "\n", shader_text(name)]
    return "".join(lines)


def program(ctx: Any, name: str, stages: tuple[str, ...], defines: dict[str, Any]) -> Any:
    """Compile and link ``shaders/<name>.glsl`` with the given stages (``STAGES`` keys)."""
    return ctx.program(**{stage: stage_source(name, stage, defines) for stage in stages})


def renderer_name(ctx: Any) -> str:
    """'<GL_RENDERER> (OpenGL <version>)' for reports."""
    return f"{ctx.info.get('GL_RENDERER', '?')} (OpenGL {ctx.version_code / 100:.1f})"


def read_box_average(texture: Any, k: int) -> np.ndarray:
    """(S, S, 3) float32: the mean RGB of each k × k block of ``texture`` (RGBA float32, kS × kS)."""
    s = texture.width // k
    rgba = np.frombuffer(texture.read(), np.float32).reshape(s, k, s, k, 4)
    return rgba[..., :3].mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
