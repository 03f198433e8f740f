"""A glTF model posed at a time: node animation sampled, the hierarchy composed, skins applied.

glTF 2.0 §3.7 and §3.11: a channel's sampler is LINEAR (rotation by spherical linear
interpolation of unit quaternions), STEP or CUBICSPLINE (Hermite with the stored tangents
scaled by the key interval); before the first key the first value holds, after the last the
last. Animations loop here: the clock is taken modulo the animation's duration. A skinned
vertex is Σ_i w_i · G(joint_i) · IBM_i · v in the model's space (the mesh node's own
transform does not apply, §3.7.3); an unskinned mesh node draws with G(node).
Skinning runs on the CPU (numpy), so the desktop and the web viewer share one GPU program.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gltf import Animation, Channel, Model, Node


@dataclass
class PosedPrimitive:
    """A primitive's vertices in the model's space at one time."""

    mesh: int
    primitive: int
    positions: np.ndarray
    """(N, 3) float32."""
    normals: np.ndarray
    """(N, 3) float32."""


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """The 3×3 rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, float) / max(float(np.linalg.norm(q)), 1e-12)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def trs_matrix(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """T · R · S as a 4×4 matrix."""
    m = np.eye(4)
    m[:3, :3] = quat_matrix(r) * np.asarray(s, float)[None, :]
    m[:3, 3] = t
    return m


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    dot = float(np.dot(a, b))
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:
        q = a + u * (b - a)
    else:
        th = np.arccos(dot)
        q = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def sample_channel(ch: Channel, t: float) -> np.ndarray:
    """The channel's value at time ``t`` (clamped to its keys)."""
    times = ch.times
    cubic = ch.interpolation == "CUBICSPLINE"
    vals = ch.values[:, 1] if cubic else ch.values
    if t <= times[0] or len(times) == 1:
        return np.array(vals[0], float)
    if t >= times[-1]:
        return np.array(vals[-1], float)
    k = int(np.searchsorted(times, t, side="right") - 1)
    dt = float(times[k + 1] - times[k])
    u = (t - float(times[k])) / dt if dt > 0 else 0.0
    if ch.interpolation == "STEP":
        out = np.array(vals[k], float)
    elif cubic:
        p0, m0 = ch.values[k, 1], ch.values[k, 2] * dt
        p1, m1 = ch.values[k + 1, 1], ch.values[k + 1, 0] * dt
        u2, u3 = u * u, u * u * u
        out = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
    elif ch.path == "rotation":
        return _slerp(np.asarray(vals[k], float), np.asarray(vals[k + 1], float), u)
    else:
        out = (1 - u) * vals[k] + u * vals[k + 1]
    if ch.path == "rotation":
        out = out / max(float(np.linalg.norm(out)), 1e-12)
    return out


def local_matrices(model: Model, animation: Animation | None, t: float) -> list[np.ndarray]:
    """Each node's local matrix at time ``t`` (looping ``animation``; None: the rest pose)."""
    trs = {i: [n.translation, n.rotation, n.scale] for i, n in enumerate(model.nodes)}
    if animation is not None and animation.channels:
        dur = animation.duration
        tt = float(t) % dur if dur > 0 else 0.0
        slot = {"translation": 0, "rotation": 1, "scale": 2}
        for ch in animation.channels:
            trs[ch.node][slot[ch.path]] = sample_channel(ch, tt)
    return [n.matrix if n.matrix is not None else trs_matrix(*trs[i]) for i, n in enumerate(model.nodes)]


def global_matrices(model: Model, local: list[np.ndarray]) -> list[np.ndarray]:
    """Each node's model-space matrix (parents first from the scene's roots)."""
    out: list[np.ndarray] = [np.eye(4)] * len(model.nodes)
    stack = [(r, np.eye(4)) for r in model.roots]
    while stack:
        i, parent = stack.pop()
        out[i] = parent @ local[i]
        stack.extend((c, out[i]) for c in model.nodes[i].children)
    return out


def pose(model: Model, animation: Animation | None, t: float) -> list[PosedPrimitive]:
    """Every drawn primitive's vertices in the model's space at time ``t``."""
    g = global_matrices(model, local_matrices(model, animation, t))
    posed = []
    for i in _drawn_nodes(model):
        node = model.nodes[i]
        joints = _joint_matrices(model, node, g)
        for k, prim in enumerate(model.meshes[node.mesh]):  # type: ignore[index]
            if joints is not None and prim.joints is not None and prim.weights is not None:
                # blended joint matrices; normals by the blended 3 × 3 (rotations: their own inverse transpose)
                m = np.einsum("nj,njab->nab", prim.weights, joints[np.clip(prim.joints, 0, len(joints) - 1)])
                pos = np.einsum("nab,nb->na", m[:, :3, :3], prim.positions) + m[:, :3, 3]
                nrm = np.einsum("nab,nb->na", m[:, :3, :3], prim.normals)
            else:
                pos = prim.positions @ g[i][:3, :3].T + g[i][:3, 3]
                nrm = prim.normals @ _normal_matrix(g[i][:3, :3]).T
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
            posed.append(PosedPrimitive(node.mesh, k, pos.astype(np.float32), nrm.astype(np.float32)))  # type: ignore[arg-type]
    return posed


def _drawn_nodes(model: Model) -> list[int]:
    seen, stack = [], list(model.roots)
    while stack:
        i = stack.pop()
        seen.append(i)
        stack.extend(model.nodes[i].children)
    return [i for i in sorted(seen) if model.nodes[i].mesh is not None]


def _joint_matrices(model: Model, node: Node, g: list[np.ndarray]) -> np.ndarray | None:
    if node.skin is None:
        return None
    skin = model.skins[node.skin]
    return np.stack([g[j] @ skin.inverse_bind[k] for k, j in enumerate(skin.joints)])


def _normal_matrix(m3: np.ndarray) -> np.ndarray:
    """The inverse transpose of a node's 3 × 3 (non-uniform scale bends normals)."""
    return np.linalg.inv(m3).T if abs(np.linalg.det(m3)) > 1e-12 else m3


def bounds(posed: list[PosedPrimitive]) -> tuple[np.ndarray, np.ndarray]:
    """The model-space AABB (min, max) of posed primitives."""
    pts = np.concatenate([p.positions for p in posed]) if posed else np.zeros((1, 3), np.float32)
    return pts.min(axis=0).astype(float), pts.max(axis=0).astype(float)


def world_box(posed: list[PosedPrimitive], world_from_model: np.ndarray) -> np.ndarray:
    """(8, 4) homogeneous world corners of the posed primitives' model-space AABB, placed."""
    lo, hi = bounds(posed)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return corners @ np.asarray(world_from_model, float).T
