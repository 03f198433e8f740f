"""The demo site's live scene: ``inputs/live/scene.json`` (docs/live-objects.md, format ``mrgrid-live`` 1).

Walkers stroll in the palace's courtyard and one on the open ground outside the palace; the hand cart
rolls to and fro on open ground. Paths outside keep clear of buildings, trees, the pond and the GCP
targets (``transients.free_for_vehicle``), of the monuments' grounds (the layout's flat zones) and the
railway. Heights are 0: every object says ``"snap_to_ground": true`` and the package step drops it
onto the dataset's mesh. The models (``operators.demo_site.blender.live_assets``) lie beside the
scene file, which names them relative to its folder; package copies them into the dataset's
``live/``. Pure numpy, deterministic from the seed.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from mrgrid.atomic import write_json
from mrgrid.project import Project
from online_viewer.live.scene import FORMAT, VERSION

from . import live_models as lm
from .terrain import RAILWAY_Y
from .transients import free_for_vehicle

#: The project's folder role of live objects (``inputs/live/``: the models and ``scene.json``).
LIVE_ROLE = "live"
SCENE_FILE = "scene.json"
CART = "cart"
#: Open ground of the palace's courtyard (x0, y0, x1, y1), site ENU metres: inside the corridors of
#: ``palace.COMPOUND``, 4 m clear of the side halls (|x| ≥ 38), the middle gate (y ≤ −33) and the
#: main hall's steps (y ≥ 61).
COURTYARD = (-34.0, -29.0, 34.0, 57.0)
#: Walkers in the courtyard (one more walks outside the palace).
COURTYARD_WALKERS = 4
#: Walkers' speeds, metres per second.
WALK_SPEED_M_S = (1.0, 1.5)
#: Least distance between the outside objects' paths, metres.
PATH_GAP_M = 8.0


def models() -> dict[str, str]:
    """Model name → file, relative to the scene file's folder (``walker_a.glb`` …, ``cart.glb``)."""
    return {name: f"{name}.glb" for name in (*lm.WALKER_VARIANTS, CART)}


def live_scene(plan) -> dict:
    """The live scene of ``plan``'s site (the ``mrgrid-live`` document)."""
    rng = np.random.default_rng([plan.options.seed, 31])
    variants = list(lm.WALKER_VARIANTS)
    objects = []
    for k in range(COURTYARD_WALKERS):
        points, loop = _courtyard_path(rng, cycle=k % 2 == 1)
        objects.append(_walker(f"walker-courtyard-{k + 1}", variants[k % len(variants)], points, loop, rng))
    free = open_ground(plan)
    reach = plan.options.area_m / 2 + plan.options.flight_margin_m
    taken: list[np.ndarray] = []
    walk = _clear_path(rng, free, reach, taken, legs=2, length=(12.0, 20.0))
    if walk is not None:
        taken.append(walk)
        objects.append(_walker("walker-outside", variants[COURTYARD_WALKERS % len(variants)], walk, "pingpong", rng))
    cart = _clear_path(rng, free, reach, taken, legs=1, length=(25.0, 40.0))
    if cart is not None:
        speed = round(float(rng.uniform(1.0, 1.3)), 2)
        objects.append(_placed("cart", CART, "roll", speed / lm.CART_STRIDE_M, cart, speed, "pingpong",
                               float(rng.uniform(0.0, 4.0))))
    return {"format": FORMAT, "version": VERSION, "models": models(), "objects": objects}


def write_live_scene(project: Project, plan) -> Path:
    """Write ``plan``'s live scene as the project's ``inputs/live/scene.json`` (atomically)."""
    return write_json(project.path(LIVE_ROLE, SCENE_FILE), live_scene(plan))


def _placed(name: str, model: str, animation: str, animation_speed: float, points: np.ndarray, speed: float,
            loop: str, start_s: float) -> dict:
    pts = [[round(float(x), 2), round(float(y), 2), 0.0] for x, y in np.asarray(points)[:, :2]]
    return {"name": name, "model": model, "animation": animation, "animation_speed": round(animation_speed, 3),
            "path": {"points": pts, "speed_m_s": speed, "loop": loop, "start_s": round(start_s, 2)},
            "scale": 1.0, "snap_to_ground": True}


def _walker(name: str, model: str, points: np.ndarray, loop: str, rng: np.random.Generator) -> dict:
    speed = round(float(rng.uniform(*WALK_SPEED_M_S)), 2)
    return _placed(name, model, "walk", speed / lm.WALK_STRIDE_M, points, speed, loop, float(rng.uniform(0.0, 6.0)))


def _courtyard_path(rng: np.random.Generator, cycle: bool) -> tuple[np.ndarray, str]:
    """A loop (a rectangle walked round, ``cycle``) or a stroll of 2–3 waypoints walked to and fro
    (``pingpong``), inside ``COURTYARD`` (a rectangle, so the segments stay inside too)."""
    x0, y0, x1, y1 = COURTYARD
    lo, hi = np.array([x0, y0]), np.array([x1, y1])
    if cycle:
        half = rng.uniform([6.0, 6.0], [14.0, 18.0])
        c = rng.uniform(lo + half, hi - half)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half + c
        return (corners if rng.random() < 0.5 else corners[::-1]), "cycle"
    while True:
        pts = rng.uniform(lo, hi, (int(rng.integers(2, 4)), 2))
        legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if legs.min() > 12.0:
            return pts, "pingpong"


def open_ground(plan) -> Callable[[float, float], bool]:
    """Whether a walker or the cart may be at ENU (x, y) outside the palace: ``free_for_vehicle`` (clear of
    buildings, trees, the pond and the GCP targets), off the monuments' grounds and the railway."""
    layout, gcps = plan.layout, plan.gcps.true_enu

    def free(x: float, y: float) -> bool:
        if any(a <= x <= c and b <= y <= d for a, b, c, d in layout.flat_zones) or abs(y - RAILWAY_Y) < 6.0:
            return False
        return free_for_vehicle(layout, gcps, x, y)

    return free


def _clear_path(rng: np.random.Generator, free, reach: float, taken: list[np.ndarray], legs: int,
                length: tuple[float, float], tries: int = 400) -> np.ndarray | None:
    """Waypoints ((legs + 1, 2)) of a path on open ground whose legs (``length`` m each, turning up to 60°)
    stay ``free`` every metre and ``PATH_GAP_M`` from the ``taken`` paths; searched within ±``reach`` of
    the origin first, then farther out; None when nowhere fits."""
    for half in (reach, reach + 30.0, reach + 60.0, reach + 100.0):
        for _ in range(tries):
            pts = [rng.uniform(-half, half, 2)]
            heading = rng.uniform(0, 2 * np.pi)
            for _leg in range(legs):
                pts.append(pts[-1] + rng.uniform(*length) * np.array([np.cos(heading), np.sin(heading)]))
                heading += rng.uniform(-1, 1) * np.pi / 3
            pts = np.array(pts)
            if np.abs(pts).max() <= half and _clear(pts, free, taken):
                return pts
    return None


def _clear(pts: np.ndarray, free, taken: list[np.ndarray]) -> bool:
    samples = sample_path(pts)
    if any(np.min(np.linalg.norm(sample_path(t)[:, None] - samples[None], axis=-1)) < PATH_GAP_M for t in taken):
        return False
    return all(free(float(x), float(y)) for x, y in samples)


def sample_path(pts: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Points every ``step`` metres (at most) along the open polyline ``pts`` (k, ≥ 2), both ends included."""
    pts = np.asarray(pts, float)[:, :2]
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)
