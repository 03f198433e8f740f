"""Reading glTF 2.0 models (GLB or glTF) into numpy arrays for the live-object pass.

Parsing is pygltflib's; this module turns accessors into arrays and keeps what the
viewers draw (docs/live-objects.md, "What the viewers support"): triangle primitives, the
node hierarchy, node animations, skins, base colour factor and texture. Everything else is
ignored; what cannot be drawn right (sparse accessors, non-triangle primitives) is an
``InputError`` naming the file.
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.errors import InputError

log = logging.getLogger("mrgrid.viewer")

_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_TRIANGLES = 4


@dataclass
class Primitive:
    """One triangle primitive of a mesh, in the mesh node's (or the skin's bind) space."""

    positions: np.ndarray
    """(N, 3) float32."""
    normals: np.ndarray
    """(N, 3) float32 unit normals (computed when the file has none)."""
    indices: np.ndarray
    """(F, 3) uint32."""
    uvs: np.ndarray | None = None
    """(N, 2) float32 TEXCOORD_0, or None."""
    joints: np.ndarray | None = None
    """(N, 4) int32 JOINTS_0 (indices into the skin's joints), or None."""
    weights: np.ndarray | None = None
    """(N, 4) float32 WEIGHTS_0, rows summing to 1, or None."""
    material: int | None = None


@dataclass
class Material:
    base_colour: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """baseColorFactor, linear RGBA."""
    texture: np.ndarray | None = None
    """(H, W, 4) uint8 sRGB baseColorTexture, rows top first, or None."""


@dataclass
class Node:
    name: str
    children: list[int]
    translation: np.ndarray
    rotation: np.ndarray
    """Unit quaternion (x, y, z, w), glTF's order."""
    scale: np.ndarray
    matrix: np.ndarray | None = None
    """A fixed local matrix (then TRS animation does not apply)."""
    mesh: int | None = None
    skin: int | None = None


@dataclass
class Skin:
    joints: list[int]
    inverse_bind: np.ndarray
    """(J, 4, 4) float64."""


@dataclass
class Channel:
    node: int
    path: str
    """``translation``, ``rotation`` or ``scale``."""
    times: np.ndarray
    values: np.ndarray
    """(K, 3|4), or (K, 3, 3|4) in-tangent/value/out-tangent for CUBICSPLINE."""
    interpolation: str


@dataclass
class Animation:
    name: str
    channels: list[Channel]

    @property
    def duration(self) -> float:
        return max((float(c.times[-1]) for c in self.channels if len(c.times)), default=0.0)


@dataclass
class Model:
    """A loaded glTF model (one scene)."""

    source: str
    nodes: list[Node]
    roots: list[int]
    meshes: list[list[Primitive]]
    materials: list[Material]
    skins: list[Skin]
    animations: dict[str, Animation] = field(default_factory=dict)

    def animation(self, name: str | None) -> Animation | None:
        """The named animation (None → none); an unknown name is an error naming the file."""
        if name is None:
            return None
        if name not in self.animations:
            raise InputError(self.source, f"no animation {name!r} (it has: {', '.join(self.animations) or 'none'})")
        return self.animations[name]


def load_model(path: str | Path) -> Model:
    """Read the GLB or glTF at ``path`` (buffers embedded, data URIs or files beside it)."""
    import pygltflib

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such model file")
    try:
        doc = pygltflib.GLTF2().load(str(path))
        doc.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
        blob = doc.binary_blob() or b""
    except Exception as exc:  # noqa: BLE001 - pygltflib raises many kinds on bad input
        raise InputError(path, f"not a readable glTF 2.0 file: {exc}") from exc
    reader = _Reader(doc, blob, str(path))
    scene = doc.scenes[doc.scene or 0] if doc.scenes else None
    nodes = [_node(n, i) for i, n in enumerate(doc.nodes or [])]
    roots = list(scene.nodes) if scene is not None else _roots(nodes)
    return Model(str(path), nodes, roots, [reader.mesh(m) for m in doc.meshes or []],
                 [reader.material(m) for m in doc.materials or []], [reader.skin(s) for s in doc.skins or []],
                 {a.name or f"animation{i}": reader.animation(a, i) for i, a in enumerate(doc.animations or [])})


def load_scene_models(scene) -> dict[str, Model]:
    """Every model of a ``LiveScene`` loaded, and every animation its objects name checked (errors name the file)."""
    models = {name: load_model(scene.model_path(name)) for name in scene.models}
    for o in scene.objects:
        models[o.model].animation(o.animation)
    return models


def _roots(nodes: list[Node]) -> list[int]:
    children = {c for n in nodes for c in n.children}
    return [i for i in range(len(nodes)) if i not in children]


def _node(n, i: int) -> Node:
    matrix = None
    if n.matrix is not None and list(n.matrix) != [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]:
        matrix = np.asarray(n.matrix, np.float64).reshape(4, 4).T  # column-major on disk
    return Node(n.name or f"node{i}", list(n.children or []), np.asarray(n.translation or (0, 0, 0), float),
                np.asarray(n.rotation or (0, 0, 0, 1), float), np.asarray(n.scale or (1, 1, 1), float),
                matrix, n.mesh, n.skin)


class _Reader:
    def __init__(self, doc, blob: bytes, source: str):
        self.doc, self.blob, self.source = doc, blob, source

    def accessor(self, index: int) -> np.ndarray:
        acc = self.doc.accessors[index]
        if acc.sparse is not None:
            raise InputError(self.source, f"accessor {index} is sparse, which the viewers do not read")
        width, dtype = _WIDTH[acc.type], np.dtype(_DTYPES[acc.componentType])
        if acc.bufferView is None:
            return np.zeros((acc.count, width), dtype)
        view = self.doc.bufferViews[acc.bufferView]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        stride = view.byteStride or width * dtype.itemsize
        need = start + stride * (acc.count - 1) + width * dtype.itemsize
        if need > len(self.blob):
            raise InputError(self.source, f"accessor {index} runs past the end of its buffer")
        raw = np.frombuffer(self.blob, np.uint8, count=need - start, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, (acc.count, width * dtype.itemsize), (stride, 1))
        out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width)
        if acc.normalized and dtype.kind in "iu":
            out = np.maximum(out.astype(np.float32) / np.iinfo(dtype).max, -1.0)
        return out

    def mesh(self, mesh) -> list[Primitive]:
        prims = []
        for p in mesh.primitives:
            if (p.mode if p.mode is not None else _TRIANGLES) != _TRIANGLES:
                raise InputError(self.source, f"mesh {mesh.name!r} has a primitive of mode {p.mode}; only triangles are drawn")
            if p.targets:
                log.warning("%s: mesh %r has morph targets; they are ignored", self.source, mesh.name)
            prims.append(self.primitive(p))
        return prims

    def primitive(self, p) -> Primitive:
        a = p.attributes
        if a.POSITION is None:
            raise InputError(self.source, "a primitive has no POSITION")
        pos = self.accessor(a.POSITION).astype(np.float32)
        idx = (self.accessor(p.indices).reshape(-1) if p.indices is not None else np.arange(len(pos)))
        idx = idx.astype(np.uint32).reshape(-1, 3)
        nrm = self.accessor(a.NORMAL).astype(np.float32) if a.NORMAL is not None else _normals(pos, idx)
        uvs = self.accessor(a.TEXCOORD_0).astype(np.float32) if a.TEXCOORD_0 is not None else None
        joints = weights = None
        if a.JOINTS_0 is not None and a.WEIGHTS_0 is not None:
            joints = self.accessor(a.JOINTS_0).astype(np.int32)
            weights = self.accessor(a.WEIGHTS_0).astype(np.float32)
            weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
        return Primitive(pos, nrm, idx, uvs, joints, weights, p.material)

    def material(self, m) -> Material:
        pbr = m.pbrMetallicRoughness
        if pbr is None:
            return Material()
        factor = tuple(float(x) for x in (pbr.baseColorFactor or (1, 1, 1, 1)))
        tex = pbr.baseColorTexture
        return Material(factor, self.image(self.doc.textures[tex.index].source) if tex is not None else None)  # type: ignore[arg-type]

    def image(self, index: int | None) -> np.ndarray | None:
        if index is None:
            return None
        from PIL import Image

        img = self.doc.images[index]
        if img.bufferView is None:
            raise InputError(self.source, f"image {index} is not embedded (convert the model to GLB)")
        view = self.doc.bufferViews[img.bufferView]
        data = self.blob[view.byteOffset or 0:(view.byteOffset or 0) + view.byteLength]
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))

    def skin(self, s) -> Skin:
        n = len(s.joints)
        ibm = (self.accessor(s.inverseBindMatrices).astype(np.float64).reshape(n, 4, 4).transpose(0, 2, 1)
               if s.inverseBindMatrices is not None else np.tile(np.eye(4), (n, 1, 1)))
        return Skin(list(s.joints), ibm)

    def animation(self, anim, i: int) -> Animation:
        channels = []
        for ch in anim.channels:
            if ch.target.node is None or ch.target.path not in ("translation", "rotation", "scale"):
                continue  # morph weights and pointer targets are not animated here
            smp = anim.samplers[ch.sampler]
            times = self.accessor(smp.input).reshape(-1).astype(np.float64)
            values = self.accessor(smp.output).astype(np.float64)
            interp = smp.interpolation or "LINEAR"
            if interp == "CUBICSPLINE":
                values = values.reshape(len(times), 3, -1)
            channels.append(Channel(ch.target.node, ch.target.path, times, values, interp))
        return Animation(anim.name or f"animation{i}", channels)


def _normals(pos: np.ndarray, idx: np.ndarray) -> np.ndarray:
    v = pos.astype(np.float64)
    fn = np.cross(v[idx[:, 1]] - v[idx[:, 0]], v[idx[:, 2]] - v[idx[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, idx[:, k], fn)
    return (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)).astype(np.float32)
