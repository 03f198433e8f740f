"""numpy tests of mrgrid.conventions: round trips, known directions, property tests."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mrgrid.conventions as mc

finite = st.floats(-1.0, 1.0, allow_nan=False, width=64)
vectors = arrays(np.float64, (3,), elements=finite).filter(lambda v: np.linalg.norm(v) > 1e-3)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_dirs(n, seed=0):
    return unit(np.random.default_rng(seed).normal(size=(n, 3)))


def angle(a, b):
    cos = np.sum(unit(a) * unit(b), axis=-1)
    cross = np.linalg.norm(np.cross(unit(a), unit(b)), axis=-1)
    return np.arctan2(cross, cos)


# --- equirect --------------------------------------------------------------------------


def test_equirect_known_directions_follow_blender():
    w, h = 128, 64
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, -1, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]])
    px = mc.equirect_px_from_dirs(dirs, w, h)
    # +X centre, +Y (north) at W/4 (left of centre), -Y at 3W/4, -X on the seam.
    np.testing.assert_allclose(px[:4], [[64, 32], [32, 32], [96, 32], [0, 32]])
    assert px[4, 1] == 0 and px[5, 1] == h  # zenith = top row of the file, nadir = bottom


def test_equirect_dirs_shape_and_centres():
    dirs = mc.equirect_dirs(8, 4)
    assert dirs.shape == (4, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1)
    # pixel (col 4, row 1) centre is at longitude pi - 2 pi 4.5/8, colatitude pi 1.5/4
    phi, theta = np.pi - 2 * np.pi * 4.5 / 8, np.pi * 1.5 / 4
    expected = [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)]
    np.testing.assert_allclose(dirs[1, 4], expected, atol=1e-12)


@given(vectors)
def test_equirect_round_trip_dir(v):
    px = mc.equirect_px_from_dirs(v, 256, 128)
    assert 0 <= px[0] < 256 and 0 <= px[1] <= 128
    back = mc.dirs_from_equirect_px(px, 256, 128)
    assert angle(back, v) < 1e-9


@given(st.floats(0, 255.999), st.floats(0.01, 127.99))
def test_equirect_round_trip_px(x, y):
    dirs = mc.dirs_from_equirect_px(np.array([x, y]), 256, 128)
    px = mc.equirect_px_from_dirs(dirs, 256, 128)
    dx = (px[0] - x + 128) % 256 - 128
    assert abs(dx) < 1e-7 and abs(px[1] - y) < 1e-7


def test_sample_equirect_nearest_returns_own_pixel_and_wraps():
    w, h = 16, 8
    img = np.arange(w * h).reshape(h, w)
    assert np.array_equal(mc.sample_equirect(img, mc.equirect_dirs(w, h), "nearest"), img)
    bil = mc.sample_equirect(img.astype(float), mc.equirect_dirs(w, h))
    np.testing.assert_allclose(bil, img, atol=1e-9)
    # across the seam (x = 0) bilinear mixes the first and last columns
    seam = mc.dirs_from_equirect_px(np.array([0.0, 4.5]), w, h)
    assert mc.sample_equirect(img.astype(float), seam) == pytest.approx(
        (img[4, 0] + img[4, -1]) / 2
    )


def test_sample_equirect_gives_the_result_dtype_asked_for():
    rng = np.random.default_rng(2)
    img = rng.uniform(0, 1, (8, 16)).astype(np.float32)
    dirs = mc.dirs_from_equirect_px(rng.uniform([0, 0], [16, 8], (50, 2)), 16, 8)
    default = mc.sample_equirect(img, dirs)
    wide = mc.sample_equirect(img, dirs, dtype=np.float64)
    assert default.dtype == np.float32 and wide.dtype == np.float64
    np.testing.assert_allclose(wide, default, rtol=1e-6)
    assert not np.array_equal(wide, default.astype(np.float64))  # the float32 rounding is not taken
    # the weights are the same as a float64 copy of the image gives (the photometric fit's finite differences)
    np.testing.assert_array_equal(wide, mc.sample_equirect(img.astype(np.float64), dirs))
    assert mc.sample_equirect(img, dirs, "nearest", dtype=np.float64).dtype == np.float64


def test_sample_equirect_catmull_rom_wraps_the_seam_and_its_clamp_never_rings():
    w, h = 16, 8
    img = np.random.default_rng(5).random((h, w, 3))
    np.testing.assert_allclose(mc.sample_equirect(img, mc.equirect_dirs(w, h), "catmull-rom"), img, atol=1e-9)
    # Halfway across the seam: the taps are columns w-2, w-1, 0, 1 of the same row.
    seam = mc.dirs_from_equirect_px(np.array([0.0, 4.5]), w, h)
    taps = dict(mc.filter_taps("catmull-rom", np.array(0.5)))
    want = sum(taps[o] * img[4, c] for o, c in zip((-1, 0, 1, 2), (w - 2, w - 1, 0, 1), strict=True))
    np.testing.assert_allclose(mc.sample_equirect(img, seam, "catmull-rom"), want, atol=1e-9)
    # A bright pixel (the sun's disc) beside dark ones: the plain kernel rings below zero, the clamp keeps
    # every value within the 2 x 2 pixels around it.
    sun = np.full((h, w), 0.1)
    sun[4, 8] = 1000.0
    beside = mc.dirs_from_equirect_px(np.array([[10.2, 4.5], [7.0, 3.0], [8.7, 4.5]]), w, h)
    plain = mc.sample_equirect(sun, beside, "catmull-rom")
    assert plain[0] < 0 and plain[1] > 1.0
    clamped = mc.sample_equirect(sun, beside, "catmull-rom", clamp=True)
    np.testing.assert_allclose(clamped[:2], 0.1)
    assert clamped[2] == plain[2] and 0.1 < clamped[2] < 1000.0


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"dirs.shape=\(4, 2\) but expected \(...,3\)"):
        mc.equirect_px_from_dirs(np.zeros((4, 2)), 8, 4)
    with pytest.raises(ValueError, match="px.shape"):
        mc.dirs_from_equirect_px(np.zeros((4, 3)), 8, 4)
    with pytest.raises(ValueError, match="cube.shape"):
        mc.sample_cube(np.zeros((5, 4, 4)), np.zeros(3))
    with pytest.raises(ValueError, match="mode"):
        mc.sample_equirect(np.zeros((4, 8)), np.ones(3), mode="cubic")
    with pytest.raises(ValueError, match="face"):
        mc.dirs_from_cube_texel(np.array([6]), 0.5, 0.5, 4)


# --- cube ------------------------------------------------------------------------------


def test_cube_gl_table_known_directions():
    s = 8
    # GL Table 8.19 corners: +X face, direction (1, 1, 1) -> sc = -z = -1, tc = -y = -1
    face, sp, tp = mc.cube_texel_from_dirs(np.array([[1, 0.5, 0.25], [0.25, 0.5, -1]]), s)
    assert face.tolist() == [0, 5]
    np.testing.assert_allclose(sp, [(-0.25 + 1) * 4, (-0.25 + 1) * 4])
    np.testing.assert_allclose(tp, [(-0.5 + 1) * 4, (-0.5 + 1) * 4])
    face, sp, tp = mc.cube_texel_from_dirs(np.array([[0.5, 1, 0.25], [0.5, -1, 0.25]]), s)
    assert face.tolist() == [2, 3]
    np.testing.assert_allclose(sp, [6, 6])  # sc = +x on both Y faces
    np.testing.assert_allclose(tp, [5, 3])  # tc = +z on +Y, -z on -Y
    assert mc.CUBE_FACE_NAMES == ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


def test_cube_dirs_land_on_own_texel():
    s = 16
    dirs = mc.cube_dirs(s)
    assert dirs.shape == (6, s, s, 3)
    face, sp, tp = mc.cube_texel_from_dirs(dirs, s)
    f, r, c = np.meshgrid(np.arange(6), np.arange(s), np.arange(s), indexing="ij")
    assert np.array_equal(face, f)
    np.testing.assert_allclose(sp, c + 0.5, atol=1e-9)
    np.testing.assert_allclose(tp, r + 0.5, atol=1e-9)


@given(vectors, st.integers(1, 64))
def test_cube_round_trip_dir(v, size):
    face, sp, tp = mc.cube_texel_from_dirs(v, size)
    assert 0 <= sp <= size and 0 <= tp <= size
    assert angle(mc.dirs_from_cube_texel(face, sp, tp, size), v) < 1e-9


@given(st.integers(0, 5), st.floats(0.001, 0.999), st.floats(0.001, 0.999))
def test_cube_round_trip_texel(face, s, t):
    size = 32
    d = mc.dirs_from_cube_texel(np.array(face), s * size, t * size, size)
    f2, sp, tp = mc.cube_texel_from_dirs(d, size)
    assert f2 == face and sp == pytest.approx(s * size) and tp == pytest.approx(t * size)


def test_strip_layout_is_face_concatenation():
    cube = np.random.default_rng(1).random((6, 4, 4, 3)).astype(np.float32)
    strip = mc.cube_to_strip(cube)
    assert strip.shape == (24, 4, 3)
    assert np.array_equal(strip[8:12], cube[2])
    assert strip.tobytes() == cube.tobytes()
    assert np.array_equal(mc.strip_to_cube(strip), cube)
    with pytest.raises(ValueError):
        mc.strip_to_cube(np.zeros((20, 4)))


def smooth(dirs):
    d = unit(dirs)
    return np.stack([d[..., 0] + 0.5 * d[..., 1] * d[..., 2], d[..., 1] ** 2, d[..., 2]], -1)


def test_sample_cube_bilinear_is_seamless():
    s = 32
    cube = smooth(mc.cube_dirs(s))
    dirs = random_dirs(20000, seed=2)
    err = np.abs(mc.sample_cube(cube, dirs) - smooth(dirs)).max()
    assert err < 3 * (2 / s) ** 2 + 1e-3, err  # bilinear error is O(texel^2), edges too
    near = mc.sample_cube(cube, dirs, "nearest")
    assert np.abs(near - smooth(dirs)).max() < 2 * 2 / s


@pytest.mark.parametrize("mode", ["bilinear", "catmull-rom"])
def test_filter_taps_interpolate_texels_and_reproduce_linear_ramps(mode):
    f = np.linspace(0.0, 0.999, 101)
    taps = mc.filter_taps(mode, f)
    np.testing.assert_allclose(sum(w for _, w in taps), 1.0, atol=1e-12)
    np.testing.assert_allclose(sum(w * o for o, w in taps), f, atol=1e-12)  # a linear ramp is exact
    at_centre = dict(mc.filter_taps(mode, np.array(0.0)))
    assert at_centre[0] == 1.0 and all(at_centre[o] == 0.0 for o in at_centre if o != 0)


def test_sample_cube_catmull_rom_is_seamless_and_sharper_than_bilinear():
    s = 32
    cube = smooth(mc.cube_dirs(s))
    dirs = random_dirs(20000, seed=3)
    err_cr = np.abs(mc.sample_cube(cube, dirs, "catmull-rom") - smooth(dirs))
    err_bl = np.abs(mc.sample_cube(cube, dirs, "bilinear") - smooth(dirs))
    assert err_cr.max() < 3 * (2 / s) ** 2 + 1e-3, err_cr.max()  # edges included
    assert err_cr.mean() < 0.5 * err_bl.mean(), (err_cr.mean(), err_bl.mean())
    # At texel centres both return the texels; a step keeps more contrast through Catmull-Rom.
    np.testing.assert_allclose(mc.sample_cube(cube, mc.cube_dirs(s), "catmull-rom"), cube, atol=1e-6)
    step = np.zeros((6, s, s))
    step[4, :, s // 2:] = 1.0
    rows = np.arange(8) + 12.5
    lo, hi = (mc.dirs_from_cube_texel(np.full(8, 4), np.full(8, s / 2 + ds), rows, s) for ds in (-0.25, 0.25))
    contrast = {m: mc.sample_cube(step, hi, m) - mc.sample_cube(step, lo, m) for m in ("catmull-rom", "bilinear")}
    np.testing.assert_allclose(contrast["bilinear"], 0.5, atol=1e-6)
    np.testing.assert_allclose(contrast["catmull-rom"], 0.59375, atol=1e-6)
    with pytest.raises(ValueError, match="catmull-rom"):
        mc.sample_cube(cube, dirs, "bicubic")


def test_cube_equirect_resampling_close_to_identity():
    w, h, s = 256, 128, 64
    img = smooth(mc.equirect_dirs(w, h))
    cube = mc.cube_from_equirect(img, s)
    np.testing.assert_allclose(cube, smooth(mc.cube_dirs(s)), atol=2e-3)
    back = mc.equirect_from_cube(cube, w, h)
    assert np.abs(back - img).max() < 5e-3
    cube2 = mc.cube_from_equirect(mc.equirect_from_cube(smooth(mc.cube_dirs(s)), w, h), s)
    assert np.abs(cube2 - smooth(mc.cube_dirs(s))).max() < 5e-3
    ss = mc.cube_from_equirect(img, s, supersample=3)
    assert ss.shape == cube.shape and np.abs(ss - cube).max() < 2e-3


# --- sky image -------------------------------------------------------------------------


@pytest.mark.parametrize("max_zenith", [math.pi / 2, math.radians(60), math.pi])
def test_skyimg_solid_angle_sums_to_cap(max_zenith):
    n = 256
    _, valid = mc.skyimg_dirs(n, max_zenith)
    total = valid.sum() * mc.skyimg_pixel_solid_angle(n, max_zenith)
    assert total == pytest.approx(2 * math.pi * (1 - math.cos(max_zenith)), rel=5e-3)


def test_skyimg_known_directions():
    n = 100
    px = mc.skyimg_px_from_dirs(np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, 0, 0]]), n)
    # zenith at the centre; east to the right, north to the top (row 0) on the rim
    np.testing.assert_allclose(px, [[50, 50], [100, 50], [50, 0], [0, 50]], atol=1e-9)
    dirs, valid = mc.dirs_from_skyimg_px(np.array([[50, 50], [99.9, 50], [0.5, 0.5]]), n)
    assert valid.tolist() == [True, True, False]
    np.testing.assert_allclose(dirs[0], [0, 0, 1])


@given(vectors, st.sampled_from([math.pi / 2, math.radians(70), math.pi]))
def test_skyimg_round_trip(v, max_zenith):
    d = unit(v)
    px = mc.skyimg_px_from_dirs(d, 64, max_zenith)
    back, valid = mc.dirs_from_skyimg_px(px, 64, max_zenith)
    theta = math.acos(np.clip(d[2], -1, 1))
    if theta > math.pi - 1e-3:
        return  # the nadir is a singular point of the projection (the whole rim)
    assert angle(back, d) < 1e-7
    if theta < max_zenith - 1e-9:
        assert valid
    elif theta > max_zenith + 1e-9:
        assert not valid


def test_skyimg_is_equal_area():
    # the solid angle of the cap theta <= a equals (pixels inside radius r(a)) / f^2
    n, a = 512, math.radians(40)
    dirs, valid = mc.skyimg_dirs(n)
    inside = valid & (dirs[..., 2] >= math.cos(a))
    assert inside.sum() * mc.skyimg_pixel_solid_angle(n) == pytest.approx(
        2 * math.pi * (1 - math.cos(a)), rel=5e-3
    )


# --- depth -----------------------------------------------------------------------------


def test_radial_planar_round_trip_and_sky():
    dirs = mc.cube_face_render_dirs_in_cam(8)
    planar = np.full((8, 8), 2.0)
    radial = mc.radial_from_planar(planar, dirs)
    np.testing.assert_allclose(radial, 2.0 / -dirs[..., 2])
    np.testing.assert_allclose(mc.planar_from_radial(radial, dirs), planar)
    assert mc.radial_from_planar(mc.SKY_DEPTH, np.array([0.1, 0.2, -1])) == math.inf
    assert np.isnan(mc.radial_from_planar(1.0, np.array([1.0, 0, 0])))
    assert mc.SKY_DEPTH == math.inf


@given(vectors, st.floats(0.01, 1e4))
def test_radial_planar_property(v, r):
    if v[2] >= -1e-3:
        return
    p = mc.planar_from_radial(r, v)
    assert mc.radial_from_planar(p, v) == pytest.approx(r, rel=1e-9)
    assert p <= r * (1 + 1e-12)


# --- colour ----------------------------------------------------------------------------


def test_srgb_breakpoints_and_known_values():
    assert mc.srgb_to_linear(0.04045) == pytest.approx(0.04045 / 12.92)
    assert mc.srgb_to_linear(0.5) == pytest.approx(0.21404114, abs=1e-7)
    assert mc.linear_to_srgb(0.0031308) == pytest.approx(0.0031308 * 12.92)
    assert mc.linear_to_srgb(0.18) == pytest.approx(0.46135612, abs=1e-7)
    assert mc.srgb_to_linear(1.0) == pytest.approx(1) and mc.linear_to_srgb(0.0) == 0
    # the two pieces meet (continuity at the breakpoints, to the standard's precision)
    assert mc.linear_to_srgb(0.0031308 + 1e-12) == pytest.approx(0.0031308 * 12.92, abs=1e-7)
    assert mc.srgb_to_linear(0.04045 + 1e-12) == pytest.approx(0.04045 / 12.92, abs=1e-7)


@given(st.floats(0, 1))
def test_srgb_round_trip(c):
    # the standard's two breakpoints differ by ~3e-8 in the round trip (0.04045 -> 0.0404500)
    assert mc.linear_to_srgb(mc.srgb_to_linear(c)) == pytest.approx(c, abs=1e-7)


def test_srgb8_codes_round_trip():
    codes = np.arange(256, dtype=np.uint8)
    lin = mc.decode_srgb8(codes)
    assert lin.dtype == np.float32 and lin[0] == 0 and lin[255] == pytest.approx(1)
    assert np.all(np.diff(lin) > 0)
    assert np.array_equal(mc.encode_srgb8(lin), codes)
    assert mc.encode_srgb8(np.array([-1.0, 2.0, np.nan, np.inf])).tolist() == [0, 255, 0, 255]
    with pytest.raises(ValueError, match="uint8"):
        mc.decode_srgb8(np.zeros(3, np.uint16))


# --- Blender camera maths (no bpy) -----------------------------------------------------


def test_cube_face_cameras_are_rotations_looking_at_their_faces():
    rots = mc.cube_face_world_from_cam()
    _, _, ma = mc.cube_face_axes()
    for f, r in enumerate(rots):
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1)
        np.testing.assert_allclose(r @ [0, 0, -1], ma[f])  # camera forward = face normal


def test_face_render_dirs_map_to_gl_face_after_flip():
    s = 8
    rots = mc.cube_face_world_from_cam()
    cam_dirs = mc.cube_face_render_dirs_in_cam(s)
    for f in range(6):
        world = mc.cube_face_from_blender_render(cam_dirs @ rots[f].T)
        np.testing.assert_allclose(world, mc.cube_dirs(s)[f], atol=1e-12)


def test_equirect_camera_rotation():
    r = mc.equirect_world_from_cam()
    np.testing.assert_allclose(r @ [0, 0, -1], [1, 0, 0])  # forward -> image centre (+X)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1])  # up -> zenith
    c, s = math.cos, math.sin
    a, g = math.pi / 2, -math.pi / 2  # Euler XYZ (90, 0, -90) deg = Rz(g) @ Rx(a)
    rz = np.array([[c(g), -s(g), 0], [s(g), c(g), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, c(a), -s(a)], [0, s(a), c(a)]])
    np.testing.assert_allclose(rz @ rx, r, atol=1e-12)


@settings(max_examples=50)
@given(arrays(np.float32, (5, 3), elements=st.floats(-1, 1, width=32)))
def test_float32_inputs_stay_float32(d):
    d = d + np.float32(2)  # away from zero
    assert mc.equirect_px_from_dirs(d, 8, 4).dtype == np.float32
    assert mc.cube_texel_from_dirs(d, 4)[1].dtype == np.float32


def test_conventions_import_without_bpy():
    code = (
        "import sys; sys.modules['bpy'] = None; import mrgrid.conventions as c; "
        "assert 'bpy' not in [m for m in sys.modules if sys.modules[m] is not None]; "
        "print(len(c.__all__))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
