"""The live scene file (``live.json``, format ``mrgrid-live`` version 1; docs/live-objects.md).

``read_scene`` checks the file and names what is wrong; ``LiveObject.placement(t)`` gives an
object's ``world_from_model`` and animation clock at scene time ``t``; ``snap_to_ground``
drops points onto a mesh (the package step uses it for ``"snap_to_ground": true``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError
from mrgrid.jsonio import read_json
from mrgrid.meshes import GLTF_FROM_ENU

FORMAT, VERSION = "mrgrid-live", 1
LOOPS = ("cycle", "pingpong", "once")

#: glTF (x, y, z) → ENU (x, −z, y), homogeneous: the inverse of ``mrgrid.meshes.GLTF_FROM_ENU``.
GLTF_TO_ENU4 = np.eye(4)
GLTF_TO_ENU4[:3, :3] = GLTF_FROM_ENU.T


@dataclass
class LiveObject:
    """One placed, timed object of the scene."""

    name: str
    model: str
    """A key of the scene's ``models``."""
    points: np.ndarray
    """(K, 3) ENU waypoints; one row for a fixed position."""
    heading_deg: float = 0.0
    """Fixed heading (positions only); along a path the object faces its travel."""
    speed_m_s: float = 1.0
    loop: str = "cycle"
    start_s: float = 0.0
    animation: str | None = None
    animation_speed: float = 1.0
    scale: float = 1.0
    snap_to_ground: bool = False

    def _polyline(self) -> np.ndarray:
        pts = self.points
        return np.vstack([pts, pts[:1]]) if self.loop == "cycle" and len(pts) > 2 else pts

    def position_heading(self, t: float) -> tuple[np.ndarray, float]:
        """ENU position and heading (degrees) at scene time ``t``."""
        pts = self.points
        if len(pts) == 1:
            return pts[0].copy(), self.heading_deg
        line = self._polyline()
        seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
        total = float(seg.sum())
        s = max(0.0, t - self.start_s) * self.speed_m_s
        backwards = False
        if self.loop == "once" or total <= 0:
            s = min(s, total)
        elif self.loop == "cycle":
            s %= total
        else:  # pingpong
            s %= 2 * total
            backwards = s > total
            s = 2 * total - s if backwards else s
        k = int(min(np.searchsorted(np.cumsum(seg), s, side="right"), len(seg) - 1))
        s0 = float(seg[:k].sum())
        u = (s - s0) / seg[k] if seg[k] > 0 else 0.0
        d = line[k + 1] - line[k]
        if backwards:
            d = -d
        return line[k] + u * (line[k + 1] - line[k]), math.degrees(math.atan2(d[0], -d[1])) % 360.0

    def placement(self, t: float) -> tuple[np.ndarray, float]:
        """(world_from_model 4×4, animation time) at scene time ``t``."""
        pos, heading = self.position_heading(t)
        h = math.radians(heading)
        m = np.eye(4)
        m[:3, :3] = self.scale * np.array([[math.cos(h), -math.sin(h), 0], [math.sin(h), math.cos(h), 0], [0, 0, 1]])
        m[:3, 3] = pos
        return m @ GLTF_TO_ENU4, max(0.0, t) * self.animation_speed


@dataclass
class LiveScene:
    """A parsed ``live.json``."""

    source: str
    models: dict[str, str]
    """Model name → path relative to the scene file's folder."""
    objects: list[LiveObject] = field(default_factory=list)

    def model_path(self, name: str) -> Path:
        return Path(self.source).parent / self.models[name]

    def to_dict(self) -> dict[str, Any]:
        objs = []
        for o in self.objects:
            d: dict[str, Any] = {"name": o.name, "model": o.model, "animation": o.animation,
                                 "animation_speed": o.animation_speed, "scale": o.scale}
            if len(o.points) == 1:
                d.update(position=[float(x) for x in o.points[0]], heading_deg=o.heading_deg)
            else:
                d["path"] = {"points": [[float(x) for x in p] for p in o.points], "speed_m_s": o.speed_m_s,
                             "loop": o.loop, "start_s": o.start_s}
            if o.snap_to_ground:
                d["snap_to_ground"] = True
            objs.append(d)
        return {"format": FORMAT, "version": VERSION, "models": dict(self.models), "objects": objs}


def _num(src: str, where: str, v: Any, lo: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(src, f"{where}: {v!r} is not a finite number")
    if lo is not None and v <= lo:
        raise InputError(src, f"{where}: {v!r} must be > {lo:g}")
    return float(v)


def _points(src: str, where: str, v: Any, least: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) < least or any(not isinstance(p, list) or len(p) != 3 for p in v):
        raise InputError(src, f"{where}: expected {'a list of ' if least > 1 else ''}[east, north, up] "
                         f"({least}+ points)" if least > 1 else f"{where}: expected [east, north, up]")
    return np.array([[_num(src, where, x) for x in p] for p in v], float)


def _object(src: str, i: int, d: Any, models: dict[str, str]) -> LiveObject:
    where = f"objects[{i}]"
    if not isinstance(d, dict):
        raise InputError(src, f"{where}: expected an object")
    if d.get("model") not in models:
        raise InputError(src, f"{where}.model: {d.get('model')!r} is not one of the scene's models ({', '.join(models)})")
    o = LiveObject(str(d.get("name") or f"object{i}"), d["model"], np.zeros((1, 3)),
                   animation=d.get("animation"), snap_to_ground=bool(d.get("snap_to_ground", False)))
    o.animation_speed = _num(src, f"{where}.animation_speed", d.get("animation_speed", 1.0))
    o.scale = _num(src, f"{where}.scale", d.get("scale", 1.0), 0.0)
    if "path" in d:
        p = d["path"]
        if not isinstance(p, dict):
            raise InputError(src, f"{where}.path: expected an object")
        o.points = _points(src, f"{where}.path.points", p.get("points"), 2)
        o.speed_m_s = _num(src, f"{where}.path.speed_m_s", p.get("speed_m_s", 1.0), 0.0)
        o.start_s = _num(src, f"{where}.path.start_s", p.get("start_s", 0.0))
        o.loop = p.get("loop", "cycle")
        if o.loop not in LOOPS:
            raise InputError(src, f"{where}.path.loop: {o.loop!r} is not one of {', '.join(LOOPS)}")
    elif "position" in d:
        o.points = _points(src, f"{where}.position", [d["position"]], 1)
        o.heading_deg = _num(src, f"{where}.heading_deg", d.get("heading_deg", 0.0))
    else:
        raise InputError(src, f"{where}: needs a 'position' or a 'path'")
    return o


def parse_scene(d: Any, source: str | Path) -> LiveScene:
    """A ``LiveScene`` from the parsed JSON ``d`` of ``source`` (errors name the file and field)."""
    src = str(source)
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError(src, f"not a live scene: expected \"format\": \"{FORMAT}\"")
    if d.get("version") != VERSION:
        raise InputError(src, f"live scene version {d.get('version')!r}; this mrgrid reads version {VERSION}")
    models = d.get("models")
    if not isinstance(models, dict) or not all(isinstance(v, str) for v in models.values()):
        raise InputError(src, "models: expected an object of name → model path")
    objects = d.get("objects", [])
    if not isinstance(objects, list):
        raise InputError(src, "objects: expected a list")
    return LiveScene(src, dict(models), [_object(src, i, o, models) for i, o in enumerate(objects)])


def read_scene(path: str | Path) -> LiveScene:
    """Read and check the live scene at ``path``."""
    path = Path(path)
    scene = parse_scene(read_json(path), path)
    for name in scene.models:
        if not scene.model_path(name).is_file():
            raise InputError(path, f"models.{name}: {scene.models[name]} does not exist next to the scene file")
    return scene


def snap_to_ground(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``points`` with their heights replaced by the mesh's highest surface straight below or above.

    A point over no triangle keeps its height.
    """
    v = np.asarray(vertices, float)
    tri = v[np.asarray(faces, np.int64)]  # (F, 3, 3)
    out = np.array(points, float)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    ok = np.abs(den) > 1e-12
    for p in out:
        l1 = ((b[:, 1] - c[:, 1]) * (p[0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (p[1] - c[:, 1])) / np.where(ok, den, 1)
        l2 = ((c[:, 1] - a[:, 1]) * (p[0] - c[:, 0]) + (a[:, 0] - c[:, 0]) * (p[1] - c[:, 1])) / np.where(ok, den, 1)
        l3 = 1 - l1 - l2
        inside = ok & (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9)
        if inside.any():
            z = l1[inside] * a[inside, 2] + l2[inside] * b[inside, 2] + l3[inside] * c[inside, 2]
            p[2] = float(z.max())
    return out
