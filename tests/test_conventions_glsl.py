"""GLSL side of the conventions: samplerCube / equirect lookups agree with numpy.

A vertex shader with transform feedback samples 10,000 random world directions (fixed
seed) through ``mrgrid/glsl/cube.glsl`` in textures whose texels code their own index.
"""

from __future__ import annotations

import numpy as np
import pytest

import mrgrid.conventions as mc

pytestmark = pytest.mark.gl

N_DIRS = 10_000
CUBE_SIZE = 64
EQ_W, EQ_H = 256, 128
BOUNDARY_TOL = 1e-4  # texels

VERTEX_SHADER = """
uniform samplerCube cube_tex;
uniform sampler2D eq_tex;
in vec3 in_dir;
out vec3 out_cube;
out vec2 out_eq;
void main() {
    out_cube = textureLod(cube_tex, mrgrid_cube_dir(in_dir), 0.0).rgb;
    out_eq = textureLod(eq_tex, mrgrid_equirect_uv(in_dir), 0.0).rg;
    gl_Position = vec4(0.0);
}
"""


@pytest.fixture(scope="module")
def gl_samples():
    """(dirs float32 (N,3), cube codes (N,3) = face,row,col, equirect codes (N,2) = row,col)."""
    moderngl = pytest.importorskip("moderngl")
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # no EGL/GL 3.3 here: the gl marker's precondition fails
        pytest.skip(f"no OpenGL context through EGL: {exc}")
    dirs = np.random.default_rng(12345).normal(size=(N_DIRS, 3)).astype(np.float32)
    face, row, col = np.meshgrid(
        np.arange(6), np.arange(CUBE_SIZE), np.arange(CUBE_SIZE), indexing="ij"
    )
    cube_code = np.stack([face, row, col], axis=-1).astype(np.float32)
    cube_tex = ctx.texture_cube((CUBE_SIZE, CUBE_SIZE), 3, cube_code.tobytes(), dtype="f4")
    cube_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    erow, ecol = np.meshgrid(np.arange(EQ_H), np.arange(EQ_W), indexing="ij")
    eq_code = np.stack([erow, ecol], axis=-1).astype(np.float32)  # row 0 = top of file
    eq_tex = ctx.texture((EQ_W, EQ_H), 2, eq_code.tobytes(), dtype="f4")
    eq_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    eq_tex.repeat_x, eq_tex.repeat_y = True, False
    prog = ctx.program(
        vertex_shader="#version 330\n" + mc.glsl_source() + VERTEX_SHADER,
        varyings=["out_cube", "out_eq"],
    )
    prog["cube_tex"].value, prog["eq_tex"].value = 0, 1
    cube_tex.use(0)
    eq_tex.use(1)
    ctx.simple_framebuffer((1, 1)).use()  # EGL has no default framebuffer: draws need one
    vbo = ctx.buffer(dirs.tobytes())
    out = ctx.buffer(reserve=N_DIRS * 5 * 4)
    vao = ctx.vertex_array(prog, [(vbo, "3f", "in_dir")])
    vao.transform(out, mode=moderngl.POINTS, vertices=N_DIRS)
    result = np.frombuffer(out.read(), dtype=np.float32).reshape(N_DIRS, 5)
    ctx.release()
    return dirs, result[:, :3].round().astype(int), result[:, 3:].round().astype(int)


def near_boundary(coord: np.ndarray) -> np.ndarray:
    return np.abs(coord - np.round(coord)) < BOUNDARY_TOL


def report(record_property, name: str, exact: int, mismatched_ok: int, bad: int) -> None:
    line = (
        f"{name}: {exact}/{N_DIRS} exact ({100 * exact / N_DIRS:.2f} %), "
        f"{mismatched_ok} mismatches within {BOUNDARY_TOL} texel of a boundary, {bad} others"
    )
    print(line)
    record_property(name, line)


def test_samplercube_returns_module_texel(gl_samples, record_property):
    dirs, got, _ = gl_samples
    face, s_px, t_px = mc.cube_texel_from_dirs(dirs.astype(np.float64), CUBE_SIZE)
    expected = np.stack([face, np.floor(t_px), np.floor(s_px)], axis=-1).astype(int)
    expected[:, 1:] = np.clip(expected[:, 1:], 0, CUBE_SIZE - 1)
    mismatch = np.any(got != expected, axis=-1)
    explained = mismatch & (near_boundary(s_px) | near_boundary(t_px))
    report(
        record_property,
        "cube",
        int((~mismatch).sum()),
        int(explained.sum()),
        int((mismatch & ~explained).sum()),
    )
    assert (~mismatch).mean() >= 0.999
    assert not np.any(mismatch & ~explained), np.flatnonzero(mismatch & ~explained)[:10]


def test_glsl_equirect_uv_matches_module(gl_samples, record_property):
    dirs, _, got = gl_samples
    px = mc.equirect_px_from_dirs(dirs.astype(np.float64), EQ_W, EQ_H)
    rows = np.clip(np.floor(px[:, 1]), 0, EQ_H - 1)
    cols = np.mod(np.floor(px[:, 0]), EQ_W)
    expected = np.stack([rows, cols], axis=-1).astype(int)
    mismatch = np.any(got != expected, axis=-1)
    explained = mismatch & (near_boundary(px[:, 0]) | near_boundary(px[:, 1]))
    report(
        record_property,
        "equirect",
        int((~mismatch).sum()),
        int(explained.sum()),
        int((mismatch & ~explained).sum()),
    )
    assert (~mismatch).mean() >= 0.999
    assert not np.any(mismatch & ~explained), np.flatnonzero(mismatch & ~explained)[:10]
