"""The bake's influence region (``operators.bake.influence``, no bpy): what it must contain, that its
block culling changes nothing, and that a bright world region is tested as a sun."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrgrid.conventions import SKY_DEPTH, cube_dirs
from mrgrid.conventions.equirect import equirect_dirs
from operators.bake.influence import (
    Box,
    InfluenceScene,
    LocalLight,
    Sun,
    face_rects,
    influence_mask,
    rect_fraction,
    rect_mask,
    world_lights,
)

ORIGIN = np.array([0.0, -40.0, 30.0])
LOW_SUN = np.array([0.0, 1.0, math.tan(math.radians(8))]) / math.hypot(1, math.tan(math.radians(8)))


def ground_depth(origin: np.ndarray, size: int) -> np.ndarray:
    """Radial depth (6, S, S) of the plane z = 0 seen from ``origin`` (sky above the horizon)."""
    d = cube_dirs(size).astype(np.float64)
    with np.errstate(divide="ignore"):
        t = np.where(d[..., 2] < -1e-9, -origin[2] / d[..., 2], SKY_DEPTH)
    return t


def _unit_box_hit(o, d, t0, t1, grow, eps=0.0):
    """Independent ray / box test in unit-box coordinates (per ray, plain loops over axes)."""
    enter, leave = np.array(t0, float), np.array(t1, float)
    lim = 1 + np.asarray(grow, float)
    for a in range(3):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (-lim - o[:, a]) / d[:, a], (lim - o[:, a]) / d[:, a]
        par = d[:, a] == 0
        lo = np.where(par, np.where(np.abs(o[:, a]) <= lim, -np.inf, np.inf), np.minimum(ta, tb))
        hi = np.where(par, np.where(np.abs(o[:, a]) <= lim, np.inf, -np.inf), np.maximum(ta, tb))
        enter, leave = np.maximum(enter, lo), np.minimum(leave, hi)
    return enter <= leave + eps


def brute_force(scene: InfluenceScene, origin, depth, eps=0.0):
    """Own pixels and shadows texel by texel, without blocks (what the blocked version must equal),
    ties decided by ``eps`` (> 0: a tie counts as a hit)."""
    from operators.bake.influence_geometry import DEPTH_SLACK_M, DEPTH_SLACK_REL

    dirs = cube_dirs(depth.shape[1]).astype(np.float64).reshape(-1, 3)
    t = depth.reshape(-1)
    fin = np.isfinite(t)
    far = np.where(fin, t * (1 + DEPTH_SLACK_REL) + DEPTH_SLACK_M, np.inf)
    pts = origin + dirs * np.where(fin, t, 0)[:, None]
    out = np.zeros(len(t), bool)
    for box in scene.boxes:
        inv = np.linalg.inv(box.world_from_unit)
        o = np.broadcast_to(inv[:3, :3] @ origin + inv[:3, 3], dirs.shape)
        out |= _unit_box_hit(o, dirs @ inv[:3, :3].T, np.zeros(len(t)), far, 0, eps)
        po = pts @ inv[:3, :3].T + inv[:3, 3]
        reach = np.linalg.norm(pts - box.centre, axis=1) + box.radius
        k = box.unit_per_metre()
        for sun in scene.suns:
            grow = (reach * math.tan(sun.angle / 2) + DEPTH_SLACK_M) * k
            sd = np.broadcast_to(inv[:3, :3] @ sun.direction, po.shape)
            out |= fin & _unit_box_hit(po, sd, np.zeros(len(t)), np.full(len(t), np.inf), grow, eps)
        for light in scene.lights:
            ld = (light.position - pts) @ inv[:3, :3].T
            out |= fin & _unit_box_hit(po, ld, np.zeros(len(t)), np.ones(len(t)), (light.radius + DEPTH_SLACK_M) * k,
                                       eps)
    return out.reshape(depth.shape)


def near_field_per_texel(scene: InfluenceScene, origin, depth, tolerance):
    """The near-field bound of each texel's own surface point (no blocks)."""
    from operators.bake.influence_types import cell_dirs, cell_half_diagonal, cell_omega

    dirs = cube_dirs(depth.shape[1]).astype(np.float64).reshape(-1, 3)
    t = depth.reshape(-1)
    fin = np.isfinite(t)
    pts = origin + dirs * np.where(fin, t, 0)[:, None]
    acc = np.zeros((len(t), len(cell_dirs())))
    total = np.zeros(len(t))
    for box in scene.boxes:
        v = box.centre - pts
        d = np.linalg.norm(v, axis=1)
        acc[d <= box.radius] = np.inf
        beta = np.arcsin(np.minimum(1, box.radius / np.maximum(d, box.radius)))
        touch = (v / d[:, None]) @ cell_dirs().T >= np.cos(np.minimum(beta[:, None] + cell_half_diagonal(), math.pi))
        omega = np.where(d <= box.radius, 4 * math.pi, 2 * math.pi * (1 - np.cos(beta)))
        acc += touch * omega[:, None]
        total += omega
    union = (np.minimum(acc, cell_omega()) * scene.density).sum(axis=1)
    p = np.minimum(union, np.minimum(total, 4 * math.pi) * scene.density.max())  # both bound it
    return (fin & (p >= tolerance)).reshape(depth.shape)


def scene_with(**kw) -> InfluenceScene:
    boxes = [Box.from_corners([-5, -5, 0], [5, 5, 12]),
             Box.from_corners([-2, -1, 0], [2, 1, 3], _rot_z(0.6, [25, 10, 0]))]
    return InfluenceScene(boxes, **kw)


def _rot_z(angle, t):
    m = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = t
    return m


NO_NEAR_FIELD = np.full(512, 1e-12)  # a path density too small for any near field


@pytest.mark.parametrize("size", [16, 32, 40])
def test_the_blocked_region_equals_the_texel_by_texel_one(size):
    depth = ground_depth(ORIGIN, size)
    lamps = dict(suns=[Sun(LOW_SUN)], lights=[LocalLight(np.array([-10.0, 0.0, 8.0]), 0.5)])
    scene = scene_with(**lamps, cell_density=NO_NEAR_FIELD)
    got = influence_mask(scene, ORIGIN, depth, 0.5, margin=0)
    strict = brute_force(scene, ORIGIN, depth, eps=-1e-9)
    loose = brute_force(scene, ORIGIN, depth, eps=1e-9)  # float ties either way
    assert np.all(strict <= got) and np.all(got <= loose)
    assert 0 < strict.sum() < strict.size
    # the near field per block holds every texel's own bound, and not many more
    scene = scene_with()
    for tol in (2e-3, 2e-2, 0.3):
        got = influence_mask(scene, ORIGIN, depth, tol, margin=0)
        own = brute_force(scene, ORIGIN, depth, eps=1e-9)
        per_texel = near_field_per_texel(scene, ORIGIN, depth, tol) | own
        assert np.all(per_texel <= got), (size, tol)
        assert got.sum() <= 3 * per_texel.sum() + 0.02 * got.size, (size, tol, got.sum(), per_texel.sum())


def test_the_region_holds_the_objects_the_whole_low_sun_shadow_and_the_near_field():
    size = 64
    depth = ground_depth(ORIGIN, size)
    scene = scene_with(suns=[Sun(LOW_SUN, 0.0)])
    mask = influence_mask(scene, ORIGIN, depth, tolerance=0.5, margin=0)
    dirs = cube_dirs(size).astype(np.float64)
    pts = ORIGIN + dirs * np.where(np.isfinite(depth), depth, 0)[..., None]
    big = scene.boxes[0]
    # every ground texel in the tall box's 8° shadow (85 m long) is in the region
    s = LOW_SUN
    t_top = 12.0 / s[2]
    along = -5.0 - pts[..., 1]  # the sun is to the north (+y): the shadow falls south
    in_shadow = np.isfinite(depth) & (np.abs(pts[..., 0]) < 4.9) & (along > 0.5) & (along < t_top * s[1] - 0.5)
    assert in_shadow.sum() > 30 and mask[in_shadow].all()
    # the object's own texels, and nothing upwind and far from it
    inv = np.linalg.inv(big.world_from_unit)
    d = dirs.reshape(-1, 3)
    own = _unit_box_hit(np.broadcast_to(inv[:3, :3] @ ORIGIN + inv[:3, 3], d.shape), d @ inv[:3, :3].T,
              np.zeros(len(d)), depth.reshape(-1), 0).reshape(depth.shape)
    assert own.sum() > 20 and mask[own].all()
    upwind_far = np.isfinite(depth) & (pts[..., 1] > 30) & (np.abs(pts[..., 0]) > 40)
    assert upwind_far.sum() > 50 and not mask[upwind_far].any()
    # a smaller tolerance only adds texels
    wide = influence_mask(scene, ORIGIN, depth, tolerance=1e-3, margin=0)
    assert np.all(wide >= mask) and wide.sum() > mask.sum()
    # and the sky never counts unless an object is in front of it
    assert not mask[~np.isfinite(depth) & ~own].any()


def test_a_face_without_influence_is_not_rendered_and_rects_bound_the_mask():
    size = 32
    depth = ground_depth(ORIGIN, size)
    scene = scene_with(suns=[Sun(LOW_SUN)])
    mask = influence_mask(scene, ORIGIN, depth, tolerance=0.05, margin=1)
    rects = face_rects(mask)
    assert rects[4] is None  # +Z, the sky: nothing to render
    assert np.all(rect_mask(rects, size) >= mask)
    assert 0 < rect_fraction(rects, size) < 5 / 6
    empty = InfluenceScene([])
    assert face_rects(influence_mask(empty, ORIGIN, depth)) == [None] * 6


def test_a_bright_world_region_becomes_a_sun_and_leaves_the_rest_to_the_path_densities():
    h, w = 64, 128
    d = equirect_dirs(w, h).astype(np.float64)
    sky = np.full((h, w, 3), 0.5)
    suns, density = world_lights(sky)
    assert suns == [] and density == pytest.approx(np.full(512, 1 / math.pi))  # BSDF sampling dominates
    sun_dir = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    hot = sky.copy()
    hot[d @ sun_dir > math.cos(math.radians(3))] = 5000.0
    suns, density = world_lights(hot)
    assert len(suns) == 1 and np.degrees(np.arccos(suns[0].direction @ sun_dir)) < 1.5
    assert math.radians(6) <= suns[0].angle <= math.radians(12)
    assert density == pytest.approx(np.full(512, 1 / math.pi))
    # the same world as a cube map (what the bake passes): the same sun
    from mrgrid.conventions import cube_from_equirect

    cube_suns, cube_density = world_lights(cube_from_equirect(hot.astype(np.float32), 32, "nearest"))
    assert len(cube_suns) == 1 and np.degrees(np.arccos(cube_suns[0].direction @ sun_dir)) < 2
    assert cube_density == pytest.approx(density, rel=0.05)
    # two bright spots far apart are not one sun: they stay in the densities
    two = hot.copy()
    two[d @ -sun_dir > math.cos(math.radians(3))] = 5000.0
    suns, density = world_lights(two)
    assert suns == [] and density.max() > 1 and np.median(density) == pytest.approx(1 / math.pi)


def test_boxes_follow_their_world_matrix():
    m = _rot_z(math.pi / 2, [10, 0, 0])
    m[:3, :3] *= 2
    box = Box.from_corners([-1, -2, -3], [1, 2, 3], m)
    np.testing.assert_allclose(box.centre, [10, 0, 0])
    assert box.radius == pytest.approx(2 * math.sqrt(1 + 4 + 9))
    assert box.unit_per_metre() == pytest.approx(1 / 2)


def test_split_boxes_hold_every_triangle_and_leave_a_courtyard_out():
    import trimesh

    from operators.bake.influence_types import split_boxes

    # four wings round a 40 m courtyard: one box would cover the courtyard, the split leaves its middle out
    wings = [trimesh.creation.box(bounds=b) for b in (
        [[-30, -30, 0], [30, -20, 8]], [[-30, 20, 0], [30, 30, 8]], [[-30, -20, 0], [-20, 20, 8]],
        [[20, -20, 0], [30, 20, 8]])]
    mesh = trimesh.util.concatenate(wings)
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=4.0)  # a model's small triangles
    tri = np.asarray(v)[np.asarray(f)]
    boxes = split_boxes(tri, max_boxes=64)
    assert 4 <= len(boxes) <= 64
    held = np.zeros(len(tri), bool)  # each triangle lies wholly in one box
    for b in boxes:
        unit = (tri - b.centre) @ np.linalg.inv(b.world_from_unit)[:3, :3].T
        held |= (np.abs(unit) <= 1 + 1e-9).all(axis=(1, 2))
    assert held.all()
    above = np.array([0.0, 0.0, 60.0])
    size = 32
    dirs = cube_dirs(size).astype(np.float64)
    depth = ground_depth(above, size)
    court = np.isfinite(depth) & (np.abs((above + dirs * np.where(np.isfinite(depth), depth, 0)[..., None])[..., :2])
                                  < 12).all(-1)
    # own pixels only (no near field): the sky and the courtyard ground seen from above
    one = influence_mask(InfluenceScene([Box.from_corners(tri.min((0, 1)), tri.max((0, 1)))], cell_density=NO_NEAR_FIELD),
                         above, depth, 0.5, 0)
    split = influence_mask(InfluenceScene(boxes, cell_density=NO_NEAR_FIELD), above, depth, 0.5, 0)
    assert court.sum() > 20 and one[court].all() and not split[court].any()
    assert split_boxes(np.zeros((0, 3, 3))) == []
