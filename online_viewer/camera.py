"""The viewer's camera and camera paths (JSON keyframes, Catmull-Rom positions, slerped orientations).

Camera frame: GL convention (looks along −Z, +Y up, +X right). Orientation is given as
a compass ``heading`` (0 = north (+Y), 90° = east (+X)), a ``pitch`` (positive = up) and a
``roll``; internally a unit quaternion (w, x, y, z) of ``world_from_cam``.

Path file (``mrgrid-camera-path`` 1.0; degrees at this edge, radians inside)::

    {"format": "mrgrid-camera-path", "version": "1.0", "fov_y_deg": 60.0, "fps": 30.0,
     "keyframes": [{"t": 0.0, "position": [x, y, z], "heading_deg": 0.0, "pitch_deg": -10.0,
                    "roll_deg": 0.0}, …]}

``t`` (seconds) increases strictly. Between keyframes the position follows a cubic
Hermite spline with Catmull-Rom tangents for non-uniform times (C¹), the orientation
a slerp of the keyframe quaternions (shortest arc).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.errors import InputError

PATH_FORMAT = "mrgrid-camera-path"
PATH_VERSION = "1.0"


# ----------------------------------------------------------------- rotations
def world_from_cam_hpr(heading: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """(3, 3) rotation whose columns are the camera's right, up and backward (−forward) in ENU."""
    ch, sh, cp, sp = math.cos(heading), math.sin(heading), math.cos(pitch), math.sin(pitch)
    forward = np.array([sh * cp, ch * cp, sp])
    right = np.array([ch, -sh, 0.0])
    up = np.cross(right, forward)
    if roll:
        cr, sr = math.cos(roll), math.sin(roll)
        right, up = cr * right + sr * up, -sr * right + cr * up
    return np.stack([right, up, -forward], axis=1)


def hpr_from_world_from_cam(r: np.ndarray) -> tuple[float, float, float]:
    """(heading, pitch, roll) radians of a ``world_from_cam`` rotation (inverse of the above)."""
    forward = -r[:, 2]
    pitch = math.asin(float(np.clip(forward[2], -1.0, 1.0)))
    heading = math.atan2(forward[0], forward[1])
    level = world_from_cam_hpr(heading, pitch)
    roll = math.atan2(float(np.dot(r[:, 0], level[:, 1])), float(np.dot(r[:, 0], level[:, 0])))
    return heading, pitch, roll


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix."""
    m = np.asarray(r, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z) (normalised first)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions along the shortest arc."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(dot, 1.0))
    return (math.sin((1 - u) * theta) * q0 + math.sin(u * theta) * q1) / math.sin(theta)


# -------------------------------------------------------------------- camera
@dataclass
class Camera:
    """A perspective camera in site ENU metres."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Centre of projection, ENU metres."""
    world_from_cam: np.ndarray = field(default_factory=lambda: world_from_cam_hpr(0.0, 0.0))
    """(3, 3) rotation: columns = right, up, backward."""
    fov_y_deg: float = 60.0
    """Vertical field of view, degrees."""

    @classmethod
    def looking(cls, position, heading_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0,
                fov_y_deg: float = 60.0) -> Camera:
        r = world_from_cam_hpr(math.radians(heading_deg), math.radians(pitch_deg), math.radians(roll_deg))
        return cls(np.asarray(position, float).copy(), r, fov_y_deg)

    @property
    def forward(self) -> np.ndarray:
        return -self.world_from_cam[:, 2]

    def hpr_deg(self) -> tuple[float, float, float]:
        return tuple(math.degrees(a) for a in hpr_from_world_from_cam(self.world_from_cam))  # type: ignore[return-value]

    def view_matrix(self) -> np.ndarray:
        """(4, 4) cam_from_world."""
        m = np.eye(4)
        m[:3, :3] = self.world_from_cam.T
        m[:3, 3] = -self.world_from_cam.T @ self.position
        return m

    def projection(self, aspect: float, near: float, far: float) -> np.ndarray:
        """(4, 4) OpenGL perspective projection (clip from cam)."""
        f = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2)
        return np.array([
            [f / aspect, 0, 0, 0],
            [0, f, 0, 0],
            [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
            [0, 0, -1, 0],
        ])

    def pixel_dirs(self, width: int, height: int) -> np.ndarray:
        """(H, W, 3) unit world directions through the pixel centres, row 0 = TOP row of the image."""
        f = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2)
        aspect = width / height
        x = ((np.arange(width) + 0.5) / width * 2 - 1) * aspect / f
        y = (1 - (np.arange(height) + 0.5) / height * 2) / f
        gx, gy = np.meshgrid(x, y)
        d_cam = np.stack([gx, gy, -np.ones_like(gx)], -1)
        d = d_cam @ self.world_from_cam.T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


# --------------------------------------------------------------------- paths
@dataclass(frozen=True)
class Keyframe:
    t: float
    """Time, seconds."""
    position: tuple[float, float, float]
    """ENU metres."""
    heading_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def quat(self) -> np.ndarray:
        return quat_from_matrix(world_from_cam_hpr(*(math.radians(a) for a in
                                                    (self.heading_deg, self.pitch_deg, self.roll_deg))))


@dataclass(frozen=True)
class CameraPath:
    """Keyframes sampled with Catmull-Rom positions and slerped orientations (module docstring)."""

    keyframes: tuple[Keyframe, ...]
    fov_y_deg: float = 60.0
    fps: float = 30.0

    def __post_init__(self) -> None:
        if not self.keyframes:
            raise ValueError("a camera path needs at least one keyframe")
        ts = [k.t for k in self.keyframes]
        if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
            raise ValueError(f"keyframe times must increase strictly, got {ts}")

    @property
    def duration(self) -> float:
        return self.keyframes[-1].t - self.keyframes[0].t

    def frame_times(self, fps: float | None = None) -> np.ndarray:
        """Times of the frames at ``fps`` (default the path's), first to last keyframe inclusive."""
        rate = fps or self.fps
        n = int(math.floor(self.duration * rate + 1e-9)) + 1
        return self.keyframes[0].t + np.arange(n) / rate

    def sample(self, t: float) -> Camera:
        """The camera at time ``t`` (clamped to the path's time range)."""
        ks = self.keyframes
        if len(ks) == 1 or t <= ks[0].t:
            return _camera(ks[0].position, ks[0].quat(), self.fov_y_deg)
        if t >= ks[-1].t:
            return _camera(ks[-1].position, ks[-1].quat(), self.fov_y_deg)
        i = int(np.searchsorted([k.t for k in ks], t, side="right")) - 1
        h = ks[i + 1].t - ks[i].t
        u = (t - ks[i].t) / h
        p0, p1 = np.array(ks[i].position), np.array(ks[i + 1].position)
        m0, m1 = self._tangent(i), self._tangent(i + 1)
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        pos = h00 * p0 + h10 * h * m0 + h01 * p1 + h11 * h * m1
        return _camera(pos, slerp(ks[i].quat(), ks[i + 1].quat(), u), self.fov_y_deg)

    def _tangent(self, i: int) -> np.ndarray:
        ks = self.keyframes
        lo, hi = max(i - 1, 0), min(i + 1, len(ks) - 1)
        return (np.array(ks[hi].position) - np.array(ks[lo].position)) / (ks[hi].t - ks[lo].t)

    # --------------------------------------------------------------- JSON
    def to_dict(self) -> dict[str, Any]:
        return {"format": PATH_FORMAT, "version": PATH_VERSION, "fov_y_deg": self.fov_y_deg, "fps": self.fps,
                "keyframes": [{"t": k.t, "position": list(k.position), "heading_deg": k.heading_deg,
                               "pitch_deg": k.pitch_deg, "roll_deg": k.roll_deg} for k in self.keyframes]}

    @classmethod
    def from_dict(cls, d: Any, source: str | Path | None = None) -> CameraPath:
        if not isinstance(d, dict) or d.get("format") != PATH_FORMAT:
            raise InputError(source, f"not a camera path (expected \"format\": \"{PATH_FORMAT}\")", "format")
        if str(d.get("version", "")).split(".")[0] != PATH_VERSION.split(".")[0]:
            raise InputError(source, f"unsupported camera path version {d.get('version')!r}", "version")
        try:
            keys = tuple(Keyframe(float(k["t"]), tuple(float(x) for x in k["position"]),  # type: ignore[arg-type]
                                  float(k.get("heading_deg", 0.0)), float(k.get("pitch_deg", 0.0)),
                                  float(k.get("roll_deg", 0.0))) for k in d["keyframes"])
            if any(len(k.position) != 3 or not all(map(math.isfinite, (*k.position, k.t))) for k in keys):
                raise ValueError("positions must be 3 finite numbers")
            return cls(keys, float(d.get("fov_y_deg", 60.0)), float(d.get("fps", 30.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(source, f"bad keyframes: {exc}", "keyframes") from None

    @classmethod
    def read(cls, path: str | Path) -> CameraPath:
        from mrgrid.jsonio import read_json

        return cls.from_dict(read_json(path), path)

    def write(self, path: str | Path) -> Path:
        from mrgrid.atomic import write_json

        return write_json(path, self.to_dict())


def _camera(position, quat: np.ndarray, fov: float) -> Camera:
    return Camera(np.asarray(position, float).copy(), matrix_from_quat(quat), fov)


def keyframe_of(camera: Camera, t: float) -> Keyframe:
    """The keyframe recording ``camera`` at time ``t``."""
    h, p, r = camera.hpr_deg()
    return Keyframe(float(t), tuple(float(x) for x in camera.position), h, p, r)  # type: ignore[arg-type]


def orbit_path(centre, radius: float, altitude: float, seconds: float = 8.0, n_keys: int = 9,
               pitch_deg: float = -20.0, fps: float = 30.0, fov_y_deg: float = 60.0) -> CameraPath:
    """A closed circle around ``centre`` (x, y) at ``altitude``, looking ahead and down (bench default)."""
    keys = []
    for n in range(n_keys):
        a = 2 * math.pi * n / (n_keys - 1)
        pos = (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), altitude)
        heading = math.degrees(math.atan2(-math.sin(a), math.cos(a))) + 30.0  # along the tangent, turned in
        keys.append(Keyframe(seconds * n / (n_keys - 1), pos, heading, pitch_deg))
    return CameraPath(tuple(keys), fov_y_deg, fps)
