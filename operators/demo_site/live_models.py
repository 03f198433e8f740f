"""The demo site's live objects as numpy geometry (no bpy): a skinned walker, its walk cycle, a hand cart.

Everything is in Blender's object frame of the model (docs/live-objects.md, "The model's
frame"): +Z up, the model faces −Y, its feet (or wheels) touch z = 0, and the glTF exporter
turns it into glTF's +Y up. ``operators.demo_site.blender.live_assets`` makes the objects,
the armature and the animations from these arrays and exports them.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import Mesh, box

#: Period of the walk cycle and of the cart's wheel turn, seconds (one loop of each animation).
PERIOD_S = 1.0
#: Thigh swing (±) and the walker's hip-to-ankle length: one walk cycle (two steps) covers
#: 4 · leg · sin(swing) on the ground, so ``animation_speed = speed / WALK_STRIDE_M``.
LEG_SWING_DEG = 28.0
LEG_M = 0.85
WALK_STRIDE_M = 4 * LEG_M * math.sin(math.radians(LEG_SWING_DEG))
#: Upper-arm swing (±), degrees.
ARM_SWING_DEG = 25.0
#: Radius of the cart's wheels: one ``roll`` loop (a full turn) covers 2π · radius.
WHEEL_RADIUS_M = 0.45
CART_STRIDE_M = 2 * math.pi * WHEEL_RADIUS_M

#: Walker materials (slot order) and their linear base colours; ``shirt`` and ``trousers`` per variant.
WALKER_PARTS = ("shirt", "trousers", "skin", "shoes")
SKIN = (0.50, 0.33, 0.22)
SHOES = (0.03, 0.025, 0.02)
WALKER_VARIANTS = {
    "walker_a": {"shirt": (0.04, 0.08, 0.30), "trousers": (0.16, 0.16, 0.17)},  # indigo, grey
    "walker_b": {"shirt": (0.45, 0.10, 0.04), "trousers": (0.04, 0.04, 0.05)},  # madder red, black
    "walker_c": {"shirt": (0.70, 0.68, 0.60), "trousers": (0.30, 0.22, 0.12)},  # off-white, khaki
}
#: Cart materials (slot order) and colours.
CART_PARTS = ("wood", "iron")
CART_COLORS = {"wood": (0.30, 0.17, 0.08), "iron": (0.05, 0.045, 0.04)}

#: The walker's skeleton: (bone, parent, head, tail) in the model frame (the rest pose, arms hanging).
BONES = (
    ("hips", None, (0.0, 0.0, 0.92), (0.0, 0.0, 1.05)),
    ("spine", "hips", (0.0, 0.0, 1.05), (0.0, 0.0, 1.45)),
    ("head", "spine", (0.0, 0.0, 1.50), (0.0, 0.0, 1.75)),
    *((f"thigh.{s}", "hips", (x, 0.0, 0.92), (x, 0.0, 0.50)) for s, x in (("L", 0.10), ("R", -0.10))),
    *((f"shin.{s}", f"thigh.{s}", (x, 0.0, 0.50), (x, 0.0, 0.07)) for s, x in (("L", 0.10), ("R", -0.10))),
    *((f"upper_arm.{s}", "spine", (x * 0.21, 0.0, 1.42), (x * 0.23, 0.0, 1.14)) for s, x in (("L", 1), ("R", -1))),
    *((f"forearm.{s}", f"upper_arm.{s}", (x * 0.23, 0.0, 1.14), (x * 0.25, 0.0, 0.78))
      for s, x in (("L", 1), ("R", -1))),
)
BONE_NAMES = tuple(b[0] for b in BONES)


def tube(rings, sides: int = 10, parts=None, apex=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed vertical tube through ``rings`` (z, rx, ry, cx, cy) listed bottom to top, capped at both
    ends (a cap's centre at ``apex`` = (z bottom, z top), default the end rings' heights); ``parts``:
    one part index per segment (default 0). Returns (vertices, outward faces, per-face part)."""
    r = np.asarray(rings, float)
    k = len(r)
    a = 2 * np.pi * np.arange(sides) / sides
    ring_v = np.stack([r[:, 3:4] + r[:, 1:2] * np.cos(a), r[:, 4:5] + r[:, 2:3] * np.sin(a),
                       np.repeat(r[:, 0:1], sides, 1)], -1).reshape(-1, 3)
    zb, zt = apex if apex is not None else (r[0, 0], r[-1, 0])
    v = np.vstack([ring_v, [[r[0, 3], r[0, 4], zb], [r[-1, 3], r[-1, 4], zt]]])
    i, j = np.meshgrid(np.arange(k - 1), np.arange(sides), indexing="ij")
    a0, a1 = i * sides + j, i * sides + (j + 1) % sides
    b0, b1 = a0 + sides, a1 + sides
    side = np.stack([np.stack([a0, a1, b1], -1), np.stack([a0, b1, b0], -1)], 2).reshape(-1, 3)
    jj = np.arange(sides)
    bottom = np.stack([np.full(sides, k * sides), (jj + 1) % sides, jj], -1)
    top = np.stack([np.full(sides, k * sides + 1), (k - 1) * sides + jj, (k - 1) * sides + (jj + 1) % sides], -1)
    seg = np.asarray(parts if parts is not None else [0] * (k - 1), np.int64)
    part = np.concatenate([np.repeat(seg, 2 * sides), np.full(sides, seg[0]), np.full(sides, seg[-1])])
    return v, np.vstack([side, bottom, top]), part


def chain_weights(z: np.ndarray, joints, blend: float) -> np.ndarray:
    """(n, len(joints) + 1) skin weights of a vertical chain of bones listed top to bottom, the joints
    between them at heights ``joints`` (descending): each weight ramps linearly over ± ``blend``."""
    z = np.asarray(z, float)
    below = [np.clip((zj + blend - z) / (2 * blend), 0.0, 1.0) for zj in joints]  # share of the lower bone
    t = [np.ones_like(z), *below, np.zeros_like(z)]
    return np.stack([t[i] * (1 - t[i + 1]) for i in range(len(joints) + 1)], -1)


class _Skinned:
    """Accumulates parts of a skinned mesh: vertices, faces, face parts and (n, bones) weights."""

    def __init__(self):
        self.v, self.f, self.p, self.w = [], [], [], []
        self.n = 0

    def add(self, v, f, part, bones, weights):
        w = np.zeros((len(v), len(BONE_NAMES)))
        w[:, [BONE_NAMES.index(b) for b in bones]] = weights
        self.v.append(v)
        self.f.append(f + self.n)
        self.p.append(np.broadcast_to(part, (len(f),)))
        self.w.append(w)
        self.n += len(v)

    def arrays(self):
        return np.vstack(self.v), np.vstack(self.f), np.concatenate(self.p), np.vstack(self.w)


def walker_mesh(sides: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The walker, 1.75 m tall: (vertices, faces, per-face part index into ``WALKER_PARTS``, (n, bones)
    skin weights in ``BONE_NAMES`` order, blended across the joints)."""
    shirt, trousers, skin, shoes = range(4)
    m = _Skinned()
    torso = [(0.84, .16, .10), (0.95, .17, .11), (1.02, .155, .10), (1.15, .165, .105), (1.30, .19, .12),
             (1.42, .20, .11), (1.48, .12, .08)]
    v, f, p = tube([(z, rx, ry, 0, 0) for z, rx, ry in torso], sides, [trousers, trousers] + [shirt] * 4)
    m.add(v, f, p, ("spine", "hips"), chain_weights(v[:, 2], [1.05], 0.08))
    v, f, p = tube([(1.46, .05, .05, 0, 0), (1.56, .05, .05, 0, 0)], sides, [skin])
    m.add(v, f, p, ("head", "spine"), chain_weights(v[:, 2], [1.51], 0.04))
    th = np.radians([150, 120, 90, 60, 30])
    head = [(1.645 + 0.11 * np.cos(t), 0.098 * np.sin(t), 0.112 * np.sin(t), 0, -0.01) for t in th]
    v, f, p = tube(head, sides, [skin] * 4, apex=(1.535, 1.755))
    m.add(v, f, p, ("head",), np.ones((len(v), 1)))
    for side in (1, -1):
        s = "L" if side > 0 else "R"
        leg = [(0.07, .042), (0.10, .042), (0.28, .05), (0.45, .052), (0.52, .055), (0.62, .062), (0.80, .075),
               (0.93, .08)]
        v, f, p = tube([(z, r, r, side * 0.10, 0) for z, r in leg], sides, [trousers] * 7)
        m.add(v, f, p, ("hips", f"thigh.{s}", f"shin.{s}"), chain_weights(v[:, 2], [0.88, 0.50], 0.05))
        v, f = box((side * 0.10 - 0.05, -0.17, 0.0), (side * 0.10 + 0.05, 0.06, 0.08))
        m.add(v, f, shoes, (f"shin.{s}",), np.ones((len(v), 1)))
        arm = [(0.78, .035, 0.25), (0.87, .032, 0.245), (0.88, .036, 0.245), (0.94, .038, 0.24), (1.12, .043, 0.23),
               (1.18, .045, 0.225), (1.36, .052, 0.215), (1.45, .055, 0.21)]
        v, f, p = tube([(z, r, r, side * x, 0) for z, r, x in arm], sides, [skin] + [shirt] * 6, apex=(0.75, 1.45))
        m.add(v, f, p, ("spine", f"upper_arm.{s}", f"forearm.{s}"), chain_weights(v[:, 2], [1.40, 1.15], 0.05))
    return m.arrays()


def _rx(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def walk_pose(t: float) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The walk cycle at ``t`` seconds (period ``PERIOD_S``): each bone's rotation relative to its parent,
    about its head, in the model's rest axes (3 × 3), and the hips' offset (a bob of 2.5 cm down when
    the legs are spread). Legs swing ±``LEG_SWING_DEG`` (knees bend in the swing), arms ±``ARM_SWING_DEG``
    opposite, the pelvis and the shoulders turn ±4° against each other."""
    phi = 2 * math.pi * t / PERIOD_S
    rot: dict[str, np.ndarray] = {}
    for s, ph in (("L", phi), ("R", phi + math.pi)):
        fwd = LEG_SWING_DEG * math.sin(ph)  # the foot ahead of the hip (towards −Y) when > 0
        rot[f"thigh.{s}"] = _rx(-fwd)
        rot[f"shin.{s}"] = _rx(5.0 + 45.0 * max(0.0, math.cos(ph)))  # knee flexion, largest mid-swing
        arm = -ARM_SWING_DEG * math.sin(ph)  # swings with the other leg
        rot[f"upper_arm.{s}"] = _rx(-arm)
        rot[f"forearm.{s}"] = _rx(-(12.0 + 10.0 * max(0.0, math.sin(-ph))))
    twist = 4.0 * math.sin(phi)
    rot["hips"], rot["spine"], rot["head"] = _rz(-twist), _rz(2 * twist), _rz(-twist)
    bob = -0.025 * (1 - math.cos(2 * phi)) / 2
    return rot, np.array([0.0, 0.0, bob])


def _rotate_x(v: np.ndarray, deg: float) -> np.ndarray:
    return v @ _rx(deg).T


def wheel_mesh(spokes: int = 8, sides: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One wheel centred on its axle (the model's X axis): iron rim, wooden hub and spokes;
    (vertices, outward faces, per-face part index into ``CART_PARTS``)."""
    wood, iron = 0, 1
    r, w = WHEEL_RADIUS_M, 0.035
    outer, _, _ = tube([(-w, r, r, 0, 0), (w, r, r, 0, 0)], sides)  # tube along z, turned onto x below
    inner = outer[: 2 * sides] * [(r - 0.05) / r, (r - 0.05) / r, 1]
    rv = np.vstack([outer[: 2 * sides], inner])  # outer bottom, outer top, inner bottom, inner top rings
    j = np.arange(sides)
    jn = (j + 1) % sides
    ob, ot, ib, it = j, sides + j, 2 * sides + j, 3 * sides + j
    obn, otn, ibn, itn = jn, sides + jn, 2 * sides + jn, 3 * sides + jn
    quads = [(ob, obn, otn, ot), (ib, it, itn, ibn), (ob, ib, ibn, obn), (ot, otn, itn, it)]
    rf = np.vstack([np.stack([a, b, c], -1) for a, b, c, d in quads] + [np.stack([a, c, d], -1) for a, b, c, d in quads])
    rim = (rv[:, [2, 1, 0]] * [1, 1, -1], rf)  # (x, y, z) → (z, y, −x): a rotation about y, winding kept
    hv, hf, _ = tube([(-0.07, 0.08, 0.08, 0, 0), (0.07, 0.08, 0.08, 0, 0)], 10)
    meshes: list[tuple[Mesh, int]] = [(rim, iron), ((hv[:, [2, 1, 0]] * [1, 1, -1], hf), wood)]
    sv, sf = box((-0.018, -0.022, 0.07), (0.018, 0.022, r - 0.04))
    meshes += [((_rotate_x(sv, k * 360.0 / spokes), sf), wood) for k in range(spokes)]
    return _merge(meshes)


def cart_body() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cart without its wheels, 2.5 m long (a two-wheeled *daihachi-guruma*): bed with side boards,
    axle and its blocks, two shafts ahead (−Y) with a crossbar; (vertices, faces, part index)."""
    wood, iron = 0, 1
    r = WHEEL_RADIUS_M
    boxes_ = [
        ((-0.55, -0.55, 0.60), (0.55, 0.95, 0.66), wood),  # bed
        ((-0.55, 0.91, 0.66), (0.55, 0.95, 0.90), wood),  # back board
        ((-0.55, -0.55, 0.66), (0.55, -0.51, 0.90), wood),  # front board
        ((-0.55, -0.51, 0.66), (-0.51, 0.91, 0.90), wood),  # side boards
        ((0.51, -0.51, 0.66), (0.55, 0.91, 0.90), wood),
        ((-0.72, 0.12, r - 0.03), (0.72, 0.18, r + 0.03), iron),  # axle
        ((-0.50, 0.10, r), (-0.40, 0.20, 0.60), wood),  # axle blocks
        ((0.40, 0.10, r), (0.50, 0.20, 0.60), wood),
        ((-0.43, -1.55, 0.61), (-0.37, -0.55, 0.67), wood),  # shafts
        ((0.37, -1.55, 0.61), (0.43, -0.55, 0.67), wood),
        ((-0.43, -1.55, 0.61), (0.43, -1.49, 0.67), wood),  # crossbar
    ]
    return _merge([(box(lo, hi), part) for lo, hi, part in boxes_])


#: Where the wheels' axles are in the cart's frame (x, y, z): their centres.
WHEEL_CENTRES = ((0.66, 0.15, WHEEL_RADIUS_M), (-0.66, 0.15, WHEEL_RADIUS_M))


def _merge(meshes: list[tuple[Mesh, int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vs, fs, ps, n = [], [], [], 0
    for (v, f), part in meshes:
        vs.append(v)
        fs.append(f + n)
        ps.append(np.full(len(f), part))
        n += len(v)
    return np.vstack(vs), np.vstack(fs), np.concatenate(ps)


def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Signed volume of a closed mesh (> 0 when its faces wind counter-clockwise seen from outside)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)
