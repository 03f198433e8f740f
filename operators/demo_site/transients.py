"""Transient objects: vehicles standing on the open ground of the flight's area, each at another place in
every capture (``DemoSiteOptions.transient_vehicles``; paper §7.5, "dynamic objects on the ground faded
in/out while moving the viewpoint").

The captures see them; nothing else does: the meshes, the GCP clicks and ``truth/`` (``site.blend``, so
every reference the evaluation renders) are of the site without them. They are what resample's robust
blending (``ResampleOptions.robust_tolerance``) must leave out. Pure numpy; the Blender side is
``operators.demo_site.blender.capture.place_transients``.
"""

from __future__ import annotations

import numpy as np

from mrgrid.errors import InputError

#: Length, width and height of a vehicle, metres (a car).
VEHICLE_SIZE_M = (4.5, 1.9, 1.5)
#: Body colours, linear RGB, cycled over the vehicles.
COLOURS = ((0.70, 0.04, 0.03), (0.04, 0.10, 0.55), (0.80, 0.80, 0.76), (0.03, 0.03, 0.035), (0.85, 0.55, 0.04))
#: Clearance kept from trees' crowns, buildings, the pond and the GCP targets, metres.
CLEARANCE_M = 4.0


def plan_transients(options, layout, gcp_enu: np.ndarray) -> np.ndarray:
    """(n_captures, vehicles, 4): x, y, ground z and heading (degrees) of every vehicle in every capture."""
    v = int(options.transient_vehicles)
    out = np.zeros((options.n_captures, v, 4))
    if v == 0:
        return out
    rng = np.random.default_rng([options.seed, 22])
    half = options.area_m / 2 + 0.5 * options.flight_margin_m
    for i in range(options.n_captures):
        for k in range(v):
            for _ in range(1000):
                x, y = rng.uniform(-half, half, 2)
                if free_for_vehicle(layout, gcp_enu, x, y):
                    break
            else:
                raise InputError(None, f"no free ground for {v} vehicles within ±{half:g} m",
                                 "demo-site option transient_vehicles")
            out[i, k] = (x, y, float(layout.height(x, y)), rng.uniform(0.0, 360.0))
    return out


def free_for_vehicle(layout, gcp_enu: np.ndarray, x: float, y: float) -> bool:
    """True where a vehicle may stand: open ground (lawns, gravel), clear of buildings, trees, the pond and GCPs."""
    pad = CLEARANCE_M + VEHICLE_SIZE_M[0] / 2
    if bool(layout.in_pond(np.array([x]), np.array([y]), grow=pad)[0]):
        return False
    for b in layout.buildings:
        if abs(x - b.x) < b.w / 2 + pad and abs(y - b.y) < b.d / 2 + pad:
            return False
    if len(layout.trees) and np.min(np.hypot(layout.trees[:, 0] - x, layout.trees[:, 1] - y) - layout.trees[:, 3]) < pad:
        return False
    g = np.asarray(gcp_enu, float).reshape(-1, 3)
    return not (len(g) and np.min(np.hypot(g[:, 0] - x, g[:, 1] - y)) < pad)


def vehicle_box(position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(8 vertices, 12 triangles, outward) of one vehicle's box at ``position`` (x, y, z, heading°)."""
    length, width, height = VEHICLE_SIZE_M
    c = np.array([[sx * length / 2, sy * width / 2, sz * height] for sz in (0, 1) for sy in (-1, 1) for sx in (-1, 1)])
    a = np.radians(position[3])
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    verts = c @ rot.T + np.asarray(position[:3], float)
    faces = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return verts, faces


def ghost_texels(points: np.ndarray, dirs: np.ndarray, depth: np.ndarray, transients: np.ndarray,
                 margin_m: float = 3.0) -> np.ndarray:
    """Bool mask of the texels (``dirs`` from ``points`` hitting the surface at ``depth``) that land within
    ``margin_m`` of where any vehicle stood in any capture: where a ghost can be."""
    hit = points + dirs * np.where(np.isfinite(depth), depth, 0.0)[..., None]
    xy = np.asarray(transients, float).reshape(-1, 4)[:, :2]
    if len(xy) == 0:
        return np.zeros(depth.shape, bool)
    reach = VEHICLE_SIZE_M[0] / 2 + margin_m
    near = np.zeros(depth.shape, bool)
    for x, y in xy:
        near |= np.hypot(hit[..., 0] - x, hit[..., 1] - y) < reach
    return near & np.isfinite(depth)
