"""Colour and depth encodings: round trips within the documented bounds, files, GLSL decode."""

from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrgrid.conventions.colour import linear_to_srgb
from mrgrid.encodings import (
    COLOUR_CODECS,
    DEFAULT_DEPTH_PARAMS,
    DEPTH_CODECS,
    depth_param_problems,
)
from mrgrid.errors import InputError
from mrgrid.images import image_size
from mrgrid.pointfiles import read_colour, read_depth, read_depth_codes, write_colour, write_depth

RNG = np.random.default_rng(7)
QUANTIZED = ("png16-inverse", "png16-linear", "png8-linear", "webp-log12", "webp-log16")
WEBP_LOG = ("webp-log12", "webp-log16")
PARAMS = {"exr-float32": {}, "png16-inverse": {"near_m": 0.5},
          "png16-linear": {"near_m": 2.0, "far_m": 1500.0}, "png8-linear": {"near_m": 2.0, "far_m": 1500.0},
          "webp-log12": {"near_m": 2.0, "far_m": 1500.0}, "webp-log16": {"near_m": 2.0, "far_m": 1500.0}}


def _depths_in_range(name: str, n: int = 200_000) -> np.ndarray:
    lo, hi = DEPTH_CODECS[name].valid_range(PARAMS[name])
    hi = min(hi, 1e6)
    return np.exp(RNG.uniform(np.log(lo), np.log(hi), n))


# ---------------------------------------------------------------------- colour
def test_srgb8_every_code_round_trips_exactly():
    c = COLOUR_CODECS["png-srgb8"]
    codes = np.arange(256, dtype=np.uint8)
    assert np.array_equal(c.encode(c.decode(codes)), codes)


def test_srgb8_error_within_half_a_code():
    c = COLOUR_CODECS["png-srgb8"]
    lin = RNG.uniform(0, 1, (100_000, 3))
    back = c.decode(c.encode(lin))
    err_encoded = np.abs(linear_to_srgb(back) - linear_to_srgb(lin))
    assert err_encoded.max() <= 0.5 / 255 + 1e-6
    assert np.abs(back - lin).max() <= 0.0045
    assert np.array_equal(c.encode(np.array([[-1.0, 2.0, np.inf]])), [[0, 255, 255]])


def test_half_linear_relative_error():
    c = COLOUR_CODECS["exr-half-linear"]
    lin = np.exp(RNG.uniform(np.log(1e-4), np.log(6e4), (50_000, 3)))
    back = c.decode(c.encode(lin))
    assert (np.abs(back - lin) / lin).max() <= 2.0**-11
    with pytest.raises(ValueError, match="NaN"):
        c.encode(np.array([np.nan, 0, 0]))


# ----------------------------------------------------------------------- depth
@pytest.mark.parametrize("name", list(DEPTH_CODECS))
def test_depth_round_trip_within_documented_bound(name):
    codec, p = DEPTH_CODECS[name], PARAMS[name]
    d = _depths_in_range(name)
    err = np.abs(codec.decode(codec.encode(d, p), p).astype(np.float64) - d)
    bound = codec.error_bound(d, p)
    # float32 output adds at most 2^-24 relative on top of the quantization
    assert np.all(err <= bound + d * 2.0**-23), name
    if name in QUANTIZED:  # the bound is tight, not a loose guess
        assert (err / bound).max() > 0.95


@pytest.mark.parametrize("name", list(DEPTH_CODECS))
def test_depth_sky_round_trips_and_is_never_confused(name):
    codec, p = DEPTH_CODECS[name], PARAMS[name]
    d = np.array([np.inf, 1e30, 1e9, p.get("near_m", 1.0), 3.0])
    back = codec.decode(codec.encode(d, p), p)
    assert np.isinf(back[0])
    assert np.all(np.isfinite(back[1:])), "a finite depth must never decode as sky"


def test_depth_sentinel_codes():
    assert DEPTH_CODECS["png16-inverse"].encode(np.array([np.inf]), PARAMS["png16-inverse"])[0] == 0
    assert DEPTH_CODECS["png16-linear"].encode(np.array([np.inf]), PARAMS["png16-linear"])[0] == 65535
    assert DEPTH_CODECS["png8-linear"].encode(np.array([np.inf]), PARAMS["png8-linear"])[0] == 255
    assert DEPTH_CODECS["webp-log12"].encode(np.array([np.inf, 2.0, 1500.0]), PARAMS["webp-log12"]).tolist() == [
        4095, 0, 4094]
    assert DEPTH_CODECS["webp-log16"].encode(np.array([np.inf, 2.0, 1500.0]), PARAMS["webp-log16"]).tolist() == [
        65535, 0, 65534]
    assert DEPTH_CODECS["png16-inverse"].encode(np.array([1e12]), PARAMS["png16-inverse"])[0] == 1


@pytest.mark.parametrize("name", QUANTIZED)
def test_depth_outside_range_is_clamped(name):
    codec, p = DEPTH_CODECS[name], PARAMS[name]
    lo, hi = codec.valid_range(p)
    back = codec.decode(codec.encode(np.array([lo / 10, hi * 10]), p), p)
    assert back == pytest.approx([lo, hi], rel=1e-6)


@pytest.mark.parametrize("name", list(DEPTH_CODECS))
@pytest.mark.parametrize("bad", [np.nan, 0.0, -1.0, -np.inf])
def test_depth_refuses_nan_and_non_positive(name, bad):
    with pytest.raises(ValueError, match="depth must be > 0"):
        DEPTH_CODECS[name].encode(np.array([1.0, bad]), PARAMS[name])


@settings(max_examples=200, deadline=None)
@given(near=st.floats(0.01, 100.0), frac=st.floats(1.0, 65535.0))
def test_inverse_depth_bound_property(near, frac):
    codec, p = DEPTH_CODECS["png16-inverse"], {"near_m": near}
    d = np.array([near * frac])
    err = abs(float(codec.decode(codec.encode(d, p), p)[0]) - d[0])
    assert err <= codec.error_bound(d, p)[0] + d[0] * 2.0**-23
    # equivalently, the inverse depth is off by at most half a code
    inv_err = abs(1 / float(codec.decode(codec.encode(d, p), p)[0]) - 1 / d[0])
    assert inv_err <= 1 / (2 * 65535 * near) + 2.0**-23 / d[0]  # + float32 rounding of the output


@pytest.mark.parametrize("name, n, step_range", [("webp-log12", 4095, (4.8e-4, 4.9e-4)),
                                                  ("webp-log16", 65535, (3.0e-5, 3.1e-5))])
def test_log_codes_match_their_definition(name, n, step_range):
    """code = clip(round((N−1)·ln(d/near)/ln(far/near)), 0, N−1); d = near·(far/near)^(code/(N−1))."""
    codec, p, m = DEPTH_CODECS[name], {"near_m": 45.0, "far_m": 2437.0}, n - 1
    assert codec.max_code == n
    d = np.exp(RNG.uniform(np.log(10.0), np.log(5000.0), 10_000))
    want = np.clip(np.rint(m * np.log(d / 45.0) / np.log(2437.0 / 45.0)), 0, m)
    assert np.array_equal(codec.encode(d, p), want)
    codes = np.arange(n + 1)
    back = codec.decode(codes, p)
    assert np.isinf(back[n]) and np.allclose(back[:n], 45.0 * (2437.0 / 45.0) ** (codes[:n] / m), rtol=1e-7)
    step = (2437.0 / 45.0) ** (1 / (2 * m)) - 1  # webp-log12: the 4.9e-4 at these parameters
    assert codec.error_bound(np.array([100.0]), p)[0] == pytest.approx(100.0 * step)
    assert step_range[0] < step < step_range[1]


def test_depth_param_problems():
    assert depth_param_problems("png16-linear", {"near_m": 1.0, "far_m": 10.0}) == []
    assert depth_param_problems("png16-linear", {"near_m": 5.0, "far_m": 1.0})[0][0] == "far_m"
    assert depth_param_problems("png16-inverse", {"near_m": 0})[0][0] == "near_m"
    assert depth_param_problems("png8-linear", {"near_m": True, "far_m": 3.0})[0][0] == "near_m"
    assert depth_param_problems("webp-log12", {"near_m": 2.0, "far_m": 2.0})[0][0] == "far_m"
    assert depth_param_problems("webp-log12", {"near_m": 2.0})[0][0] == "far_m"
    assert depth_param_problems("webp-log16", {"near_m": 2.0})[0][0] == "far_m"


def test_registries_agree():
    assert set(DEFAULT_DEPTH_PARAMS) == set(DEPTH_CODECS)
    for name, p in DEFAULT_DEPTH_PARAMS.items():
        assert set(p) == set(DEPTH_CODECS[name].params) and not depth_param_problems(name, p)
    ids = [c.glsl_id for c in DEPTH_CODECS.values() if c.glsl_id]
    assert sorted(ids) == [1, 2, 3, 4, 5]


# ----------------------------------------------------------------------- files
def _strip(s=4, c=None):
    shape = (6 * s, s) if c is None else (6 * s, s, c)
    return shape


@pytest.mark.parametrize("name", list(COLOUR_CODECS))
def test_colour_file_round_trip(tmp_path, name):
    codec = COLOUR_CODECS[name]
    rgb = RNG.uniform(0, 1, _strip(4, 3))
    path = write_colour(tmp_path / f"c{codec.extension}", name, rgb)
    back = read_colour(path, name)
    assert back.shape == rgb.shape and back.dtype == np.float32
    assert np.allclose(back, codec.decode(codec.encode(rgb)))
    assert image_size(path) == (4, 24)
    assert [p.name for p in tmp_path.iterdir()] == [path.name], "no temporary file left"


@pytest.mark.parametrize("name", list(DEPTH_CODECS))
def test_depth_file_round_trip(tmp_path, name):
    codec, p = DEPTH_CODECS[name], PARAMS[name]
    d = RNG.uniform(3.0, 1000.0, _strip(4))
    d[0, :2] = np.inf
    path = write_depth(tmp_path / f"d{codec.extension}", name, d, p)
    assert np.array_equal(read_depth_codes(path, name), codec.encode(d, p))
    back = read_depth(path, name, p)
    assert np.isinf(back[0, :2]).all() and np.isfinite(back[1:]).all()
    assert image_size(path) == (4, 24)


def test_strip_shape_and_file_kind_are_checked(tmp_path):
    with pytest.raises(ValueError, match="cube strip"):
        write_depth(tmp_path / "d.png", "png16-inverse", np.ones((8, 4)), PARAMS["png16-inverse"])
    with pytest.raises(ValueError, match="cube strip"):
        write_colour(tmp_path / "c.png", "png-srgb8", np.ones((24, 4)))
    colour = write_colour(tmp_path / "c.png", "png-srgb8", np.ones((24, 4, 3)) * 0.5)
    with pytest.raises(InputError, match="16-bit greyscale PNG"):
        read_depth(colour, "png16-inverse", PARAMS["png16-inverse"])
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="junk.png"):
        read_colour(tmp_path / "junk.png", "png-srgb8")
    depth = write_depth(tmp_path / "d.exr", "exr-float32", np.ones((24, 4)), {})
    with pytest.raises(InputError, match="R"):
        read_colour(depth, "exr-half-linear")


def _log12_file(tmp_path, rgb: np.ndarray, lossless: bool = True):
    from PIL import Image

    path = tmp_path / "d.webp"
    opts = {"lossless": True, "exact": True} if lossless else {"quality": 90}
    Image.fromarray(rgb.astype(np.uint8)).save(path, format="WEBP", **opts)
    return path


@pytest.mark.parametrize("name", WEBP_LOG)
def test_log_file_layout_is_r_low_byte_g_high_bits(tmp_path, name):
    from PIL import Image

    n = DEPTH_CODECS[name].max_code + 1
    codes = (np.arange(6 * 64 * 64).reshape(6 * 64, 64) * (n // 4096 * 3 + 1)) % n  # every G value
    codes.flat[:2] = [n - 2, n - 1]
    d = DEPTH_CODECS[name].decode(codes, PARAMS[name])
    path = write_depth(tmp_path / "d.webp", name, d, PARAMS[name])
    with Image.open(path) as im:
        assert im.format == "WEBP" and im.mode == "RGB"
        rgb = np.asarray(im).astype(int)
    assert np.array_equal(rgb[..., 0], codes & 255) and np.array_equal(rgb[..., 1], codes >> 8)
    assert set(np.unique(rgb[..., 1])) == set(range(n >> 8))
    assert (rgb[..., 2] == 0).all() and path.read_bytes()[12:16] == b"VP8L"
    assert np.array_equal(read_depth_codes(path, name), codes)


_FOREIGN = [  # files that are no log depth strip, for both webp-log readers
    ("lossy", lambda t: _log12_file(t, np.zeros((24, 4, 3)), lossless=False), "lossy WebP"),
    ("not a strip", lambda t: _log12_file(t, np.zeros((20, 4, 3))), "cube strip"),
    ("a PNG", lambda t: write_depth(t / "d.webp", "png16-linear", np.ones((24, 4)), PARAMS["png16-linear"]),
     "not WebP"),
]


@pytest.mark.parametrize("encoding, what, make, message", [
    ("webp-log12", "G > 15",
     lambda t: _log12_file(t, np.dstack([np.zeros((24, 4)), np.full((24, 4), 16), np.zeros((24, 4))])),
     "G > 15 or B ≠ 0"),
    ("webp-log12", "B ≠ 0",
     lambda t: _log12_file(t, np.dstack([np.zeros((24, 4)), np.zeros((24, 4)), np.ones((24, 4))])),
     "G > 15 or B ≠ 0"),
    *[("webp-log12", *case) for case in _FOREIGN],
    ("webp-log12", "garbage",
     lambda t: (t / "d.webp").write_bytes(b"RIFF\x10\0\0\0WEBPVP8L\x04\0\0\0abcd") and t / "d.webp",
     "cannot read WEBP"),
    ("webp-log16", "B ≠ 0",
     lambda t: _log12_file(t, np.dstack([np.zeros((24, 4)), np.full((24, 4), 255), np.ones((24, 4))])),
     "texel\\(s\\) with B ≠ 0 .*not webp-log16 codes"),
    *[("webp-log16", *case) for case in _FOREIGN],
])
def test_log_readers_refuse_foreign_files_naming_them(tmp_path, encoding, what, make, message):
    path = make(tmp_path)
    with pytest.raises(InputError, match=message) as exc:
        read_depth(path, encoding, PARAMS[encoding])
    assert exc.value.path == path, what


def test_log16_reads_every_g_value(tmp_path):
    """G is the high byte, 0 … 255 (webp-log12's G > 15 is a webp-log16 file's normal texel)."""
    rgb = np.dstack([np.full((24, 4), 7), np.arange(96).reshape(24, 4) + 160, np.zeros((24, 4))])
    path = _log12_file(tmp_path, rgb)
    assert np.array_equal(read_depth_codes(path, "webp-log16"), 7 + 256 * rgb[..., 1])
    with pytest.raises(InputError, match="G > 15"):
        read_depth_codes(path, "webp-log12")


@pytest.mark.parametrize("name", WEBP_LOG)
def test_log_face_size_limit(tmp_path, name):
    with pytest.raises(ValueError, match="16383"):
        write_depth(tmp_path / "d.webp", name, np.ones((6 * 2731, 2731)), PARAMS[name])


# ------------------------------------------------------------------------ GLSL
VERTEX = """#version 330
in vec2 in_pos;
void main() { gl_Position = vec4(in_pos, 0.0, 1.0); }
"""
FRAGMENT = """
uniform sampler2D u_codes;
out float f_depth;
void main() {
    float v = texelFetch(u_codes, ivec2(gl_FragCoord.xy), 0).r;
    f_depth = mrgrid_decode_depth(v);
}
"""
# webp-log12 / webp-log16 as a browser uploads the decoded WebP (RGBA8 UNORM): code = R + 256·G.
FRAGMENT_LOG_RGBA8 = """
uniform sampler2D u_codes;
out float f_depth;
void main() {
    vec4 t = texelFetch(u_codes, ivec2(gl_FragCoord.xy), 0);
    float code = floor(t.r * 255.0 + 0.5) + 256.0 * floor(t.g * 255.0 + 0.5);
    f_depth = mrgrid_depth_FUNCTION(code, u_depth_near_m, u_depth_far_m);
}
"""


def _texture_data(name, codes):
    """(components, bytes, moderngl dtype) of a texture holding ``codes`` as a viewer uploads them."""
    if name == "webp-log12":  # an R32F of v = code/4095 for mrgrid_decode_depth
        return 1, (codes / 4095.0).astype(np.float32).tobytes(), "f4"
    return 1, np.ascontiguousarray(codes).tobytes(), "nu2" if codes.dtype == np.uint16 else "f1"


def _gl_decode(ctx, name, params, components, data, dtype, shape, fragment=FRAGMENT):
    import moderngl

    h, w = shape
    tex = ctx.texture((w, h), components, data, dtype=dtype)
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    out = ctx.texture((w, h), 1, dtype="f4")
    fbo = ctx.framebuffer([out])
    src = resources.files("mrgrid").joinpath("glsl", "depth.glsl").read_text("utf-8")
    prog = ctx.program(vertex_shader=VERTEX, fragment_shader="#version 330\n" + src + fragment)
    values = {"u_depth_encoding": DEPTH_CODECS[name].glsl_id, "u_depth_near_m": params["near_m"],
              "u_depth_far_m": params.get("far_m", 0.0), "u_codes": 0}
    for key, value in values.items():
        if key in prog:
            prog[key].value = value
    vbo = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], dtype="f4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "2f", "in_pos")])
    fbo.use()
    ctx.viewport = (0, 0, w, h)
    tex.use(0)
    vao.render(vertices=3)
    return np.frombuffer(fbo.read(components=1, dtype="f4"), dtype=np.float32).reshape(h, w)


def _assert_decoded(got, want):
    sky = np.isinf(want)
    assert sky.any() and np.all(got[sky] >= 0.5e30), "sky must decode to MRGRID_DEPTH_SKY"
    assert np.all(got[~sky] < 1e29)
    assert np.abs(got[~sky] / want[~sky] - 1).max() <= 1e-4


@pytest.mark.gl
@pytest.mark.parametrize("name", QUANTIZED)
def test_glsl_decode_matches_numpy(name):
    moderngl = pytest.importorskip("moderngl")
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # noqa: BLE001 - no EGL here: nothing to test against
        pytest.skip(f"no EGL OpenGL context: {exc}")
    codec, p = DEPTH_CODECS[name], PARAMS[name]
    dtype = np.uint8 if codec.max_code == 255 else np.uint16
    codes = RNG.integers(0, codec.max_code + 1, size=(32, 64)).astype(dtype)
    codes.flat[:4] = [0, 1, codec.max_code - 1, codec.max_code]  # sentinels and the range ends
    want = codec.decode(codes, p)
    _assert_decoded(_gl_decode(ctx, name, p, *_texture_data(name, codes), codes.shape), want)
    if name in WEBP_LOG:  # and from the file's R, G bytes with the explicit function
        rgba = np.stack([codes & 255, codes >> 8, np.zeros_like(codes), np.full_like(codes, 255)], -1)
        fragment = FRAGMENT_LOG_RGBA8.replace("FUNCTION", name.replace("-", "_"))
        got = _gl_decode(ctx, name, p, 4, rgba.astype(np.uint8).tobytes(), "f1", codes.shape, fragment)
        _assert_decoded(got, want)
    ctx.release()
