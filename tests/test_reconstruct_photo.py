"""The photometric pose refinement (``operators.reconstruct.photo``) on a ray-traced synthetic site.

A textured terrain with relief and a few blocks, seen by six 360° captures from 40–50 m up, rendered
here by embree (2 × 2 rays a pixel). The poses are then disturbed as the GCP and mesh fits leave
them: a tilt shared by every capture (each centre h·δ off sideways with it, h its height), each
capture's own small turn, its height and its horizontal position. The refinement must bring them
back, also where the captures differ smoothly in brightness (a glossy ground's sheen); on a
texture-less site it must leave them as they are and say why.
"""

from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("embreex")

from scipy.spatial.transform import Rotation  # noqa: E402

from mrgrid.conventions import dirs_from_equirect_px  # noqa: E402
from operators.reconstruct.photo import Anchor, PhotoAlignSettings, refine_photometric  # noqa: E402

W, H = 512, 256


def _site() -> trimesh.Trimesh:
    n, half = 121, 240.0
    xs = np.linspace(-half, half, n)
    gx, gy = np.meshgrid(xs, xs)
    gz = 2.0 * np.sin(gx / 15.0) * np.cos(gy / 21.0)
    v = np.stack([gx, gy, gz], -1).reshape(-1, 3)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    ground = trimesh.Trimesh(v, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]), process=False)
    blocks = [trimesh.creation.box((12, 18, h), trimesh.transformations.translation_matrix((x, y, h / 2)))
              for x, y, h in ((-30, 10, 8.0), (25, -20, 12.0), (5, 40, 6.0), (-15, -35, 10.0))]
    return trimesh.util.concatenate([ground, *blocks])


def _texture(p: np.ndarray, flat: bool) -> np.ndarray:
    if flat:
        return np.full(len(p), 0.05)
    rng = np.random.default_rng(7)
    out = np.zeros(len(p))
    for _ in range(24):
        k = rng.normal(size=3)
        k *= 2 * np.pi / rng.uniform(2.0, 9.0) / np.linalg.norm(k)
        out += np.sin(p @ k + rng.uniform(0, 2 * np.pi))
    return 0.05 * np.exp(0.25 * out)  # positive, lognormal like ground radiance


def _render(mesh: trimesh.Trimesh, rays, r: np.ndarray, c: np.ndarray, flat: bool) -> np.ndarray:
    acc = np.zeros(H * W)
    ys, xs = np.mgrid[0:H, 0:W]
    for dy in (0.25, 0.75):
        for dx in (0.25, 0.75):
            d = dirs_from_equirect_px(np.stack([xs.ravel() + dx, ys.ravel() + dy], -1), W, H) @ r.T
            loc, ray, _ = rays.intersects_location(np.tile(c, (len(d), 1)), d, multiple_hits=False)
            val = np.full(len(d), 0.05 if flat else 2.0)  # the sky
            val[ray] = _texture(loc, flat)
            acc += val
    return (acc / 4).reshape(H, W).astype(np.float32)


def _captures(flat: bool = False):
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = _site()
    rays = RayMeshIntersector(mesh)
    rng = np.random.default_rng(3)
    centres = [np.array([x, y, rng.uniform(40, 50)]) for x, y in
               ((-30, -20), (0, -25), (30, -20), (30, 20), (0, 25), (-30, 20))]
    rotations = [Rotation.from_euler("zyx", [rng.uniform(0, 360), rng.normal(0, 2), rng.normal(0, 2)],
                                     degrees=True).as_matrix() for _ in centres]
    lum = [_render(mesh, rays, r, c, flat) for r, c in zip(rotations, centres, strict=True)]
    valid = [np.ones((H, W), bool) for _ in lum]
    return mesh, rotations, centres, lum, valid


def _disturbed(rotations, centres, seed: int = 5):
    rng = np.random.default_rng(seed)
    tilt = Rotation.from_rotvec(np.radians([0.25, -0.2, 0.05])).as_matrix()  # shared by every capture
    rs = [Rotation.from_rotvec(np.radians(rng.normal(0, 0.15, 3))).as_matrix() @ tilt @ r for r in rotations]
    ground = [np.array([c[0], c[1], 0.0]) for c in centres]  # the valley: each camera h·δ off sideways
    cs = [g + tilt @ (c - g) for c, g in zip(centres, ground, strict=True)]
    return rs, cs


def _rot_err_deg(a, b) -> float:
    return float(np.mean([np.degrees(np.linalg.norm(Rotation.from_matrix(x @ y.T).as_rotvec()))
                          for x, y in zip(a, b, strict=True)]))


def _centre_err_m(a, b) -> float:
    return float(np.sqrt(np.mean([np.sum((x - y) ** 2) for x, y in zip(a, b, strict=True)])))


def _refined(rs, cs, mesh, lum, valid, **settings):
    names = [f"c{i}" for i in range(len(rs))]
    res = refine_photometric(names, rs, cs, lum, valid, mesh, PhotoAlignSettings(**{"max_points": 20000, **settings}))
    assert res.accepted, res.why
    assert res.cost_after < res.cost_before
    assert set(res.report()["corrections"]) == set(names)
    return res, [res.rotations[n] for n in names], [res.centres[n] for n in names]


def test_each_captures_own_turn_is_brought_back():
    mesh, rotations, centres, lum, valid = _captures()
    rng = np.random.default_rng(5)
    rs = [Rotation.from_rotvec(np.radians(rng.normal(0, 0.15, 3))).as_matrix() @ r for r in rotations]
    res, after_r, after_c = _refined(rs, centres, mesh, lum, valid)
    before = _rot_err_deg(rs, rotations)
    assert before > 0.2
    assert _rot_err_deg(after_r, rotations) < 0.35 * before, (before, _rot_err_deg(after_r, rotations))
    assert _centre_err_m(after_c, centres) < 0.05  # a centre moves only with the shared turn and its height, little


def test_each_captures_height_is_brought_back():
    mesh, rotations, centres, lum, valid = _captures()
    rng = np.random.default_rng(11)
    dz = rng.normal(0, 0.25, len(centres))
    cs = [c + np.array([0.0, 0.0, d]) for c, d in zip(centres, dz - dz.mean(), strict=True)]  # the mean is the mesh fit's
    rs = [Rotation.from_rotvec(np.radians(rng.normal(0, 0.1, 3))).as_matrix() @ r for r in rotations]
    res, after_r, after_c = _refined(rs, cs, mesh, lum, valid)
    before_r, before_c = _rot_err_deg(rs, rotations), _centre_err_m(cs, centres)
    assert before_c > 0.15  # 0.20 m
    assert _centre_err_m(after_c, centres) < 0.3 * before_c, (before_c, _centre_err_m(after_c, centres))  # 0.03 m
    assert _rot_err_deg(after_r, rotations) < 0.6 * before_r, (before_r, _rot_err_deg(after_r, rotations))
    assert max(abs(c["height_m"]) for c in res.corrections.values()) > 0.1
    assert abs(np.mean([c["height_m"] for c in res.corrections.values()])) < 1e-4  # their common height is kept
    # with the centres held, the rotations take the height errors up instead (0.13° → 0.16°)
    _, held_r, held_c = _refined(rs, cs, mesh, lum, valid, fit_height=False, fit_position=False)
    assert _rot_err_deg(held_r, rotations) > 2 * _rot_err_deg(after_r, rotations)


def test_each_captures_horizontal_position_is_brought_back_through_a_sheen():
    """Each centre 0.25 m off sideways (their mean kept: the GCP fit's); every capture's brightness also varies
    smoothly across its view, differently in each (a glossy ground's sheen towards a low sun). Compared as
    texture (the captures less their blur) the centres come back; compared as colours they come back less."""
    mesh, rotations, centres, lum, valid = _captures()
    rng = np.random.default_rng(13)
    d = rng.normal(0, 0.25, (len(centres), 3))
    d[:, 2] = 0
    cs = [c + x for c, x in zip(centres, d - d.mean(0), strict=True)]
    rs = [Rotation.from_rotvec(np.radians(rng.normal(0, 0.1, 3))).as_matrix() @ r for r in rotations]
    ys, xs = np.mgrid[0:H, 0:W]
    lum = [y * (1 + 0.3 * np.sin(2 * np.pi * xs / W + rng.uniform(0, 2 * np.pi)) * ys / H).astype(np.float32)
           for y in lum]
    res, after_r, after_c = _refined(rs, cs, mesh, lum, valid)
    before_c = _centre_err_m(cs, centres)
    assert before_c > 0.35  # 0.42 m
    assert _centre_err_m(after_c, centres) < 0.25 * before_c, (before_c, _centre_err_m(after_c, centres))  # 0.07 m
    assert _rot_err_deg(after_r, rotations) < 0.7 * _rot_err_deg(rs, rotations)  # 0.18° → 0.09°
    # their common position is kept: only the shared turn moves it, h·δ (4 cm), not the 0.42 m the fit undid
    assert np.linalg.norm(np.mean(after_c, 0) - np.mean(cs, 0)) < 0.06
    _, _, colour_c = _refined(rs, cs, mesh, lum, valid, highpass_px=0.0)
    assert _centre_err_m(colour_c, centres) > 1.25 * _centre_err_m(after_c, centres)  # 0.11 m against 0.07 m


def test_a_shared_tilt_and_its_sideways_shift_are_brought_back():
    """The tilt-shift valley: every camera turned by δ and h·δ off sideways (h: its height above the ground).

    0.34° / 0.24 m → 0.08° / 0.07 m. (With the heights free but the horizontal positions held, the tilt of the
    whole layout is nearly free on this gentle relief and came back only halfway, 0.17°.)"""
    mesh, rotations, centres, lum, valid = _captures()
    rs, cs = _disturbed(rotations, centres)
    res, after_r, after_c = _refined(rs, cs, mesh, lum, valid)
    before_r, before_c = _rot_err_deg(rs, rotations), _centre_err_m(cs, centres)
    assert before_r > 0.25 and before_c > 0.2  # the disturbance is there to be removed
    assert _rot_err_deg(after_r, rotations) < 0.35 * before_r, (before_r, _rot_err_deg(after_r, rotations))
    assert _centre_err_m(after_c, centres) < 0.4 * before_c, (before_c, _centre_err_m(after_c, centres))
    assert res.common_rotation_deg > 0.05


def test_a_texture_less_site_leaves_the_poses_as_they_were_and_says_why():
    mesh, rotations, centres, lum, valid = _captures(flat=True)
    rs, cs = _disturbed(rotations, centres)
    names = [f"c{i}" for i in range(len(rs))]
    res = refine_photometric(names, rs, cs, lum, valid, mesh, PhotoAlignSettings(max_points=5000))
    assert not res.accepted
    assert res.why.startswith("only 0 textured surface points"), res.why
    for n, r, c in zip(names, rs, cs, strict=True):
        np.testing.assert_array_equal(res.rotations[n], r)
        np.testing.assert_array_equal(res.centres[n], c)


def test_points_at_a_silhouette_are_told_from_the_others():
    """``near_depth_edge``: a point on a block's roof 0.2 m from its edge, seen from 45 m up, lies at a silhouette
    at 0.5°; the roof's middle and open ground do not."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from operators.reconstruct.photo_sampling import near_depth_edge

    mesh = _site()
    c = np.array([-60.0, 10.0, 45.0])
    pts = np.array([[-24.2, 10.0, 8.0], [-30.0, 10.0, 8.0], [-80.0, 60.0, 0.0]])  # the (-30, 10) block is 12 m wide
    pts[2, 2] = 2.0 * np.sin(pts[2, 0] / 15.0) * np.cos(pts[2, 1] / 21.0)
    d = (pts - c) / np.linalg.norm(pts - c, axis=1, keepdims=True)
    edge = near_depth_edge(RayMeshIntersector(mesh), c, d, np.linalg.norm(pts - c, axis=1), np.radians(0.5))
    assert edge.tolist() == [True, False, False]


def test_gcp_rays_bring_a_capture_back_where_its_colours_cannot():
    """On a texture-less view only the capture's rays to the GCPs say where it is: precise ones (0.005°; they weigh
    against the colours' noise, here nil) bring a 0.3 m, 0.2° error back; with ``gcp_weight`` 0 the pose stays."""
    from operators.reconstruct.photo_fit import fit_one, rotvec_matrix

    rng = np.random.default_rng(2)
    r_true = Rotation.from_euler("zyx", [40, 1, -2], degrees=True).as_matrix()
    c_true = np.array([5.0, -3.0, 45.0])
    gcps = np.c_[rng.uniform(-60, 60, (8, 2)), np.zeros(8)]
    dirs = (gcps - c_true) @ r_true  # rows · R = Rᵀ · (X − C): the clicked rays in the pano frame
    anchor = Anchor(gcps, dirs / np.linalg.norm(dirs, axis=1, keepdims=True), np.full(8, np.radians(0.005)))
    r0 = rotvec_matrix(np.radians([0.1, -0.15, 0.05])) @ r_true
    c0 = c_true + np.array([0.2, -0.2, 0.1])
    flat = np.full((H, W), 0.5)
    points = np.c_[rng.uniform(-40, 40, (500, 2)), np.zeros(500)]
    s = PhotoAlignSettings(gcp_weight=100.0)
    x = fit_one(flat, points, np.full(500, 0.5), r0, c0, np.zeros(6), s, anchor)
    assert np.linalg.norm(c0 + x[3:] - c_true) < 0.03, x
    assert _rot_err_deg([rotvec_matrix(x[:3]) @ r0], [r_true]) < 0.02
    held = fit_one(flat, points, np.full(500, 0.5), r0, c0, np.zeros(6), PhotoAlignSettings(gcp_weight=0.0), anchor)
    np.testing.assert_array_equal(held, np.zeros(6))


def test_the_second_pass_moves_the_centres_alone_without_the_silhouettes():
    """``silhouette_deg``: after the fit, the centres are fitted again without the points at silhouettes, the
    rotations exactly as the first pass left them; on these exact renders (no silhouette bias to take out) the
    centres come back as well as without it."""
    mesh, rotations, centres, lum, valid = _captures()
    rng = np.random.default_rng(13)
    d = rng.normal(0, 0.25, (len(centres), 3))
    cs = [c + x for c, x in zip(centres, d - d.mean(0), strict=True)]
    rs = [Rotation.from_rotvec(np.radians(rng.normal(0, 0.1, 3))).as_matrix() @ r for r in rotations]
    _, one_r, one_c = _refined(rs, cs, mesh, lum, valid, silhouette_deg=0.0, max_points=6000)
    _, two_r, two_c = _refined(rs, cs, mesh, lum, valid, silhouette_deg=0.53, max_points=6000)
    for a, b in zip(one_r, two_r, strict=True):
        np.testing.assert_array_equal(a, b)
    assert max(np.linalg.norm(a - b) for a, b in zip(one_c, two_c, strict=True)) > 1e-3
    assert _centre_err_m(two_c, centres) < 1.2 * _centre_err_m(one_c, centres) + 0.01, (
        _centre_err_m(one_c, centres), _centre_err_m(two_c, centres))
    assert _centre_err_m(two_c, centres) < 0.3 * _centre_err_m(cs, centres)
