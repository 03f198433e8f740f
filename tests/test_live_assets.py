"""The demo site's live objects: the animated glTF models (``operators.demo_site.blender.live_assets``, built
with bpy in a second or so) read back with pygltflib and with the viewers' loader, their geometry
(``live_models``), and the scene file that places them (``live_scene``, on the tiny preset's plan).
docs/live-objects.md is the format."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from mrgrid.jsonio import read_json
from mrgrid.project import Project
from operators.demo_site import PRESETS, Size, live_models, live_scene, palace
from operators.demo_site.plan import make_plan

_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPES = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    """({name: pygltflib.GLTF2} of the exported models, whether the session's data was left as it was,
    {name: path})."""
    pytest.importorskip("bpy")
    pygltflib = pytest.importorskip("pygltflib")
    import bpy

    from operators.demo_site.blender import live_assets

    def state():
        return bpy.context.scene.name, {k: sorted(getattr(bpy.data, k).keys()) for k in (*live_assets._KINDS, "scenes")}

    before = state()
    paths = live_assets.build_live_assets(Project(tmp_path_factory.mktemp("project")).path("live"))
    models = {p.stem: pygltflib.GLTF2().load(str(p)) for p in paths}
    return models, before == state(), {p.stem: p for p in paths}


def _accessor(g, index: int) -> np.ndarray:
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    n = _COMPONENTS[acc.type]
    dt = np.dtype(_DTYPES[acc.componentType])
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    stride = view.byteStride or n * dt.itemsize
    raw = np.frombuffer(g.binary_blob(), np.uint8, count=stride * (acc.count - 1) + n * dt.itemsize, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (acc.count, n * dt.itemsize), (stride, 1))
    return np.ascontiguousarray(rows).view(dt).reshape(acc.count, n)


def _primitives(g):
    return [p for m in g.meshes for p in m.primitives]


def _triangles(g) -> int:
    return sum(g.accessors[p.indices].count // 3 for p in _primitives(g))


def _channel(g, anim, node_name: str, path: str) -> tuple[np.ndarray, np.ndarray]:
    for ch in anim.channels:
        if g.nodes[ch.target.node].name == node_name and ch.target.path == path:
            s = anim.samplers[ch.sampler]
            return _accessor(g, s.input)[:, 0], _accessor(g, s.output)
    raise AssertionError(f"no {path} channel on {node_name}")


def _at(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    return values[int(np.argmin(np.abs(times - t)))]


def _angle_deg(q0: np.ndarray, q1: np.ndarray) -> float:
    return math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(q0, q1))))))


def test_building_leaves_the_session_as_it_was(assets):
    models, unchanged, _ = assets
    assert sorted(models) == sorted([*live_models.WALKER_VARIANTS, live_scene.CART])
    assert unchanged  # the current scene, and no object, mesh, action … added or removed


@pytest.mark.parametrize("name", list(live_models.WALKER_VARIANTS))
def test_walker_is_skinned_and_walks(assets, name):
    g = assets[0][name]
    assert len(g.skins) == 1 and len(g.skins[0].joints) >= 8
    joints = {g.nodes[j].name for j in g.skins[0].joints}
    assert {"hips", "spine", "head", "thigh.L", "shin.R", "upper_arm.L", "forearm.R"} <= joints
    prims = _primitives(g)
    assert all(p.attributes.JOINTS_0 is not None and p.attributes.WEIGHTS_0 is not None for p in prims)
    assert 300 <= _triangles(g) <= 2000
    lo = np.min([g.accessors[p.attributes.POSITION].min for p in prims], axis=0)
    hi = np.max([g.accessors[p.attributes.POSITION].max for p in prims], axis=0)
    assert abs(lo[1]) < 0.01 and 1.6 <= hi[1] - lo[1] <= 1.9  # glTF +Y up, feet on y = 0
    assert hi[2] > 0.15 > -lo[2]  # the toes point to glTF +Z (Blender −Y): it faces forward
    colours = {tuple(np.round(m.pbrMetallicRoughness.baseColorFactor[:3], 3)) for m in g.materials}
    assert len(colours) == 4
    (walk,) = [a for a in g.animations if a.name == "walk"]
    times = np.concatenate([_accessor(g, s.input)[:, 0] for s in walk.samplers])
    assert times.min() == pytest.approx(0.0, abs=1e-6) and times.max() == pytest.approx(1.0, abs=0.05)
    t, q = _channel(g, walk, "thigh.L", "rotation")
    swing = _angle_deg(_at(t, q, 0.25), _at(t, q, 0.75))  # thigh from ahead to behind
    assert 2 * 25 <= swing <= 2 * 30 + 1
    assert _angle_deg(q[0], q[-1]) < 0.5  # it loops
    t, q = _channel(g, walk, "upper_arm.R", "rotation")
    assert 2 * 22 <= _angle_deg(_at(t, q, 0.25), _at(t, q, 0.75)) <= 2 * 30
    t, xyz = _channel(g, walk, "hips", "translation")
    assert 0.01 < np.ptp(xyz[:, 1]) < 0.06  # the bob, glTF +Y


def test_cart_rolls_its_wheels_without_a_skin(assets):
    g = assets[0]["cart"]
    assert not g.skins and 300 <= _triangles(g) <= 2000
    assert all(p.attributes.JOINTS_0 is None for p in _primitives(g))
    (roll,) = [a for a in g.animations if a.name == "roll"]
    targets = {(g.nodes[c.target.node].name, c.target.path) for c in roll.channels}
    assert targets == {("cart_wheel_L", "rotation"), ("cart_wheel_R", "rotation")}
    for wheel in ("cart_wheel_L", "cart_wheel_R"):
        t, q = _channel(g, roll, wheel, "rotation")
        assert t.min() == pytest.approx(0.0, abs=1e-6) and t.max() == pytest.approx(1.0, abs=0.05)
        assert _angle_deg(_at(t, q, 0.5), q[0]) == pytest.approx(180.0, abs=2.0)  # half a turn
        assert abs(_at(t, q, 0.25)[0]) == pytest.approx(math.sin(math.pi / 4), abs=0.02)  # about glTF x
        node = next(n for n in g.nodes if n.name == wheel)
        low = min(g.accessors[p.attributes.POSITION].min[1] for p in g.meshes[node.mesh].primitives)
        assert node.translation[1] + low == pytest.approx(0.0, abs=0.01)  # touches the ground
    body = next(n for n in g.nodes if n.name == "cart")
    prims = g.meshes[body.mesh].primitives
    lo = np.min([g.accessors[p.attributes.POSITION].min for p in prims], axis=0)
    hi = np.max([g.accessors[p.attributes.POSITION].max for p in prims], axis=0)
    assert hi[2] - lo[2] == pytest.approx(2.5, abs=0.1) and hi[2] > -lo[2]  # the shafts ahead, at glTF +Z


def test_models_are_closed_and_skin_weights_blend_at_the_joints():
    trimesh = pytest.importorskip("trimesh")
    v, f, part, w = live_models.walker_mesh()
    assert np.allclose(w.sum(1), 1.0) and part.max() < len(live_models.WALKER_PARTS)
    assert ((w > 0).sum(1) > 1).sum() > 20  # vertices near the hips, knees, shoulders, elbows, neck share bones
    for verts, faces in ((v, f), live_models.wheel_mesh()[:2], live_models.cart_body()[:2]):
        for piece in trimesh.Trimesh(verts, faces, process=False).split(only_watertight=False):
            assert piece.is_watertight and piece.volume > 0  # closed, faces outwards
    w2 = live_models.chain_weights(np.array([1.0, 0.9, 0.5, 0.0]), [0.9, 0.5], 0.05)
    assert np.allclose(w2, [[1, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0.5], [0, 0, 1]])


@pytest.fixture(scope="module")
def plan():
    return make_plan(PRESETS[Size.TINY])


def test_scene_file_places_walkers_in_the_courtyard_and_the_rest_on_open_ground(plan, tmp_path):
    path = live_scene.write_live_scene(Project(tmp_path), plan)
    assert path == tmp_path / "inputs" / "live" / "scene.json"
    d = read_json(path)
    assert d == json.loads(json.dumps(live_scene.live_scene(plan)))
    assert d["format"] == "mrgrid-live" and d["version"] == 1
    assert d["models"] == {n: f"{n}.glb" for n in (*live_models.WALKER_VARIANTS, "cart")}  # beside the scene
    objs = d["objects"]
    assert len({o["name"] for o in objs}) == len(objs) and len({o["path"]["start_s"] for o in objs}) == len(objs)
    for o in objs:
        p = o["path"]
        assert o["model"] in d["models"] and o["snap_to_ground"] is True and o["animation"] in ("walk", "roll")
        assert len(p["points"]) >= 2 and all(len(q) == 3 and q[2] == 0.0 for q in p["points"])
        assert p["loop"] in ("cycle", "pingpong", "once") and p["speed_m_s"] > 0 and p["start_s"] >= 0
        assert o["animation_speed"] > 0
    walkers = [o for o in objs if o["animation"] == "walk"]
    assert all(1.0 <= o["path"]["speed_m_s"] <= 1.5 for o in walkers)
    x0, y0, x1, y1 = live_scene.COURTYARD
    inside = [o for o in walkers if all(x0 <= x <= x1 and y0 <= y <= y1 for x, y, _ in o["path"]["points"])]
    assert len(inside) >= 3 and {o["path"]["loop"] for o in inside} == {"cycle", "pingpong"}
    free = live_scene.open_ground(plan)
    outside = [o for o in objs if o not in inside]
    assert sorted(o["animation"] for o in outside) == ["roll", "walk"]  # one walker outside, and the cart
    for o in outside:  # the outside walker and the cart: open ground every metre of the way
        assert all(free(x, y) for x, y in live_scene.sample_path(np.array(o["path"]["points"])))
    cart = next(o for o in objs if o["model"] == "cart")
    assert cart["animation"] == "roll"
    assert cart["animation_speed"] == pytest.approx(cart["path"]["speed_m_s"] / live_models.CART_STRIDE_M, abs=1e-3)


def test_courtyard_is_the_palace_open_ground(plan):
    x0, y0, x1, y1 = live_scene.COURTYARD
    cx0, cy0, cx1, cy1 = palace.COMPOUND
    bay = palace.CORRIDOR_BAY
    assert cx0 + bay < x0 < x1 < cx1 - bay and cy0 + bay < y0 < y1 < cy1 - bay
    for name, mesh, rot, (bx, by) in palace.buildings(0.1):
        c, s = math.cos(rot), math.sin(rot)
        xy = mesh.vertices[:, :2] @ np.array([[c, s], [-s, c]]) + (bx, by)
        (lx, ly), (hx, hy) = xy.min(0), xy.max(0)
        assert hx < x0 or lx > x1 or hy < y0 or ly > y1, name  # no hall, gate or corridor reaches into it
    assert not plan.layout.in_pond(np.array([x0, x1]), np.array([y0, y1])).any()


def test_scene_is_seeded(plan):
    again = live_scene.live_scene(plan)
    assert again == live_scene.live_scene(plan)
    other = live_scene.live_scene(make_plan(dataclasses.replace(PRESETS[Size.TINY], seed=1)))
    assert [o["path"]["points"] for o in other["objects"]] != [o["path"]["points"] for o in again["objects"]]


def test_live_objects_option_and_flag():
    from mrgrid.cli.main import build_parser
    from mrgrid.options import options_from_args
    from operators.demo_site import DemoSiteOptions

    assert all(p.live_objects for p in PRESETS.values())
    args = build_parser().parse_args(["demo-site", "--out", "x", "--no-live-objects"])
    assert options_from_args(DemoSiteOptions, args, base=PRESETS[Size.TINY]).live_objects is False
    args = build_parser().parse_args(["demo-site", "--out", "x"])
    assert options_from_args(DemoSiteOptions, args, base=PRESETS[Size.TINY]).live_objects is True


def test_the_viewers_load_and_pose_the_models(assets, plan):
    """The viewers' glTF loader reads every model and its animation; the scene file parses, and each
    object's model (by the scene's relative path) plays the animation it names."""
    from online_viewer.live.gltf import load_model
    from online_viewer.live.pose import bounds, pose
    from online_viewer.live.scene import read_scene

    paths = assets[2]
    for name, anim, top in [*((n, "walk", 1.75) for n in live_models.WALKER_VARIANTS), ("cart", "roll", 0.9)]:
        model = load_model(paths[name])
        animation = model.animation(anim)
        assert animation.duration == pytest.approx(1.0, abs=0.05)
        for t in (0.0, 0.25, 0.5):
            lo, hi = bounds(pose(model, animation, t))
            assert -0.03 < lo[1] < 0.03 and top - 0.04 < hi[1] < top + 0.01, (name, t, lo, hi)
    project = Project(paths["cart"].parents[2])
    scene = read_scene(live_scene.write_live_scene(project, plan))  # every model beside it
    for o in scene.objects:
        load_model(scene.model_path(o.model)).animation(o.animation)
