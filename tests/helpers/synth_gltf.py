"""Small glTF models written with pygltflib, for the live-object tests.

``box_glb``: an axis-aligned box (glTF +Y up, standing on y = 0), one node, an optional
``slide`` animation (LINEAR translation along +X by ``slide_m`` over 1 s, back at 2 s) and
an optional base colour. ``two_bone_glb``: a skinned strip of 2 joints whose second joint
turns 90° about +Y over 1 s (``bend``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _doc(arrays: list[tuple[np.ndarray, int, str, int | None]]):
    """A GLTF2 holding ``arrays`` (array, componentType, type, target) as accessors 0…n−1."""
    import pygltflib as g

    blob, views, accessors = b"", [], []
    for arr, ctype, atype, target in arrays:
        data = np.ascontiguousarray(arr).tobytes()
        blob += b"\0" * (-len(blob) % 4)
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        flat = np.asarray(arr).reshape(len(arr), -1)
        acc = g.Accessor(bufferView=len(views) - 1, componentType=ctype, count=len(arr), type=atype)
        if atype in ("VEC3",) and ctype == g.FLOAT:
            acc.min, acc.max = flat.min(0).tolist(), flat.max(0).tolist()
        if atype == "SCALAR" and ctype == g.FLOAT:
            acc.min, acc.max = [float(flat.min())], [float(flat.max())]
        accessors.append(acc)
        blob += data
    doc = g.GLTF2(buffers=[g.Buffer(byteLength=len(blob))], bufferViews=views, accessors=accessors)
    doc.set_binary_blob(blob)
    return doc


def _box_arrays(size: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import trimesh

    sx, sy, sz = size
    m = trimesh.creation.box(bounds=[[-sx / 2, 0, -sz / 2], [sx / 2, sy, sz / 2]])
    m = m.copy()
    m.unmerge_vertices()  # flat normals per face
    return (m.vertices.astype(np.float32), m.vertex_normals.astype(np.float32),
            m.faces.astype(np.uint32).reshape(-1))


def box_glb(path: Path, size=(2.0, 3.0, 2.0), colour=(0.8, 0.8, 0.8, 1.0), slide_m: float = 0.0) -> Path:
    """Write the box model (see the module docstring) to ``path``."""
    import pygltflib as g

    pos, nrm, idx = _box_arrays(size)
    arrays = [(pos, g.FLOAT, "VEC3", g.ARRAY_BUFFER), (nrm, g.FLOAT, "VEC3", g.ARRAY_BUFFER),
              (idx, g.UNSIGNED_INT, "SCALAR", g.ELEMENT_ARRAY_BUFFER)]
    if slide_m:
        arrays += [(np.array([0.0, 1.0, 2.0], np.float32), g.FLOAT, "SCALAR", None),
                   (np.array([[0, 0, 0], [slide_m, 0, 0], [0, 0, 0]], np.float32), g.FLOAT, "VEC3", None)]
    doc = _doc(arrays)
    doc.meshes = [g.Mesh(name="box", primitives=[g.Primitive(attributes=g.Attributes(POSITION=0, NORMAL=1),
                                                             indices=2, material=0)])]
    doc.materials = [g.Material(pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=list(colour)))]
    doc.nodes = [g.Node(name="box", mesh=0)]
    doc.scenes, doc.scene = [g.Scene(nodes=[0])], 0
    if slide_m:
        doc.animations = [g.Animation(name="slide", samplers=[g.AnimationSampler(input=3, output=4)],
                                      channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(
                                          node=0, path="translation"))])]
    doc.save_binary(str(path))
    return path


def two_bone_glb(path: Path) -> Path:
    """A 2 m strip along +X skinned to joints at x = 0 and x = 1 (see the module docstring)."""
    import pygltflib as g

    xs = np.array([0.0, 1.0, 2.0], np.float32)
    pos = np.array([[x, y, 0.0] for x in xs for y in (0.0, 0.2)], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (len(pos), 1))
    idx = np.array([0, 2, 1, 1, 2, 3, 2, 4, 3, 3, 4, 5], np.uint32)
    joints = np.array([[0, 1, 0, 0]] * len(pos), np.uint8)
    weights = np.array([[1, 0, 0, 0]] * 2 + [[0.5, 0.5, 0, 0]] * 2 + [[0, 1, 0, 0]] * 2, np.float32)
    ibm = np.stack([np.eye(4), np.linalg.inv(np.array([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))])
    half = np.sin(np.pi / 4)
    arrays = [(pos, g.FLOAT, "VEC3", g.ARRAY_BUFFER), (nrm, g.FLOAT, "VEC3", g.ARRAY_BUFFER),
              (idx, g.UNSIGNED_INT, "SCALAR", g.ELEMENT_ARRAY_BUFFER),
              (joints, g.UNSIGNED_BYTE, "VEC4", g.ARRAY_BUFFER), (weights, g.FLOAT, "VEC4", g.ARRAY_BUFFER),
              (ibm.transpose(0, 2, 1).astype(np.float32).reshape(2, 16), g.FLOAT, "MAT4", None),
              (np.array([0.0, 1.0], np.float32), g.FLOAT, "SCALAR", None),
              (np.array([[0, 0, 0, 1], [0, half, 0, half]], np.float32), g.FLOAT, "VEC4", None)]
    doc = _doc(arrays)
    doc.meshes = [g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0, NORMAL=1, JOINTS_0=3,
                                                                         WEIGHTS_0=4), indices=2)])]
    doc.nodes = [g.Node(name="strip", mesh=0, skin=0), g.Node(name="root", children=[2]),
                 g.Node(name="tip", translation=[1.0, 0.0, 0.0])]
    doc.skins = [g.Skin(joints=[1, 2], inverseBindMatrices=5)]
    doc.scenes, doc.scene = [g.Scene(nodes=[0, 1])], 0
    doc.animations = [g.Animation(name="bend", samplers=[g.AnimationSampler(input=6, output=7)],
                                  channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(
                                      node=2, path="rotation"))])]
    doc.save_binary(str(path))
    return path
