"""The virtual "lost palace": Nara-period-style halls generated procedurally (no bpy).

Each hall stands on a stone podium (*kidan*) with steps, has vermilion columns on a
bay grid, white plaster walls, bracket blocks, and a hip-and-gable roof (*irimoya*)
with a concave profile, upturned corners (*sori*), round-tile corrugation, a ridge and
golden ridge-end ornaments (*shibi*). Corridors (*kairō*) with gable roofs enclose a
courtyard; a middle gate opens in the south corridor; the main audience hall
(*Daigokuden*) stands at the north and two side halls face the courtyard.

Coordinates are site ENU metres (+X east, +Y north, +Z up, ground of the compound at
z = 0), so the asset drops into the site unchanged. ``detail`` scales the tessellation:
1.0 gives several hundred thousand triangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import (
    MeshBuilder,
    PartMesh,
    box,
    boxes,
    concat,
    cylinders,
    face_normals,
    flip,
    grid_faces,
)

#: Material (part) names of every hall, in slot order.
PARTS = ["stone", "vermilion", "plaster", "tile", "ridge", "gold", "wood_dark"]

#: Linear base colours of the parts (also used for the glTF materials).
PART_COLORS = {
    "stone": (0.42, 0.40, 0.36),
    "vermilion": (0.50, 0.07, 0.03),
    "plaster": (0.78, 0.76, 0.70),
    "tile": (0.09, 0.09, 0.10),
    "ridge": (0.05, 0.05, 0.055),
    "gold": (0.80, 0.55, 0.15),
    "wood_dark": (0.10, 0.05, 0.03),
}


@dataclass(frozen=True)
class HallSpec:
    """One hall: footprint by bays, heights, and its roof."""

    bays_x: int
    """Bays along the hall's long axis."""
    bays_y: int
    """Bays across."""
    bay_m: float = 4.5
    """Bay width (column spacing), metres."""
    podium_m: float = 1.5
    """Podium height, metres."""
    column_m: float = 5.5
    """Column height above the podium, metres."""
    column_d_m: float = 0.65
    """Column diameter, metres."""
    overhang_m: float = 3.5
    """Roof overhang beyond the outer column lines, metres."""
    roof_rise: float = 0.8
    """Ridge height above the eaves as a fraction of the roof's half-depth."""
    hip_gable: bool = True
    """Hip-and-gable (irimoya) roof; False gives a plain gable roof (corridors)."""
    walls: str = "back"
    """Which outer column lines carry plaster walls: 'back', 'sides+back', 'none', 'centre'."""
    steps: bool = True
    """Front (south, −y) steps on the podium."""


def roof_height(x, y, a: float, b: float, z0: float, rise: float, xg: float, sori: float,
                tile_amp: float, tile_period: float) -> np.ndarray:
    """Height of a hip-and-gable roof over the eave rectangle |x| ≤ a, |y| ≤ b.

    The long slopes rise from the eaves (|y| = b) to the ridge (y = 0) with a concave
    profile; beyond |x| = ``xg`` (the gable) the hip slopes fall to the end eaves
    (|x| = a), stopping at the gable height. ``xg ≥ a`` makes a plain gable roof.
    """
    x, y = np.abs(np.asarray(x, float)), np.abs(np.asarray(y, float))
    h = rise * b
    zl = z0 + h * ((b - y) / b) ** 1.35
    if xg < a:
        zg = z0 + 0.55 * h
        ze = z0 + (zg - z0) * np.clip((a - x) / (a - xg), 0, None) ** 1.2
        hip = np.minimum(zl, ze)
        z = np.where(x <= xg, zl, hip)
        long_slope = (x <= xg) | (zl <= ze)
    else:
        z = zl
        long_slope = np.ones_like(z, bool)
    z = z + sori * (x / a) ** 4 * (y / b) ** 2 + sori * 0.5 * (x / a) ** 6
    ripple = np.where(long_slope, x, y)
    return z + tile_amp * np.abs(np.sin(np.pi * ripple / tile_period))


def roof_mesh(a: float, b: float, z0: float, rise: float, xg: float, detail: float) -> tuple:
    """(top surface, underside) meshes of a roof centred on the origin, eaves at ``z0``."""
    period = 0.4
    dx = max(period / 4, period / 4 / max(detail, 1e-3))
    dy = max(0.5, 0.5 / max(detail, 1e-3))
    nx = max(8, int(np.ceil(2 * a / dx))) | 1
    ny = max(4, int(np.ceil(b / dy))) * 2 + 1  # odd: a row on the ridge
    xs, ys = np.linspace(-a, a, nx), np.linspace(-b, b, ny)
    gx, gy = np.meshgrid(xs, ys)
    kw = dict(a=a, b=b, z0=z0, rise=rise, xg=xg, sori=0.35 * b * rise * 0.35)
    gz = roof_height(gx, gy, tile_amp=0.05, tile_period=period, **kw)
    top = (np.stack([gx, gy, gz], -1).reshape(-1, 3), grid_faces(nx, ny))
    cx, cy = np.meshgrid(np.linspace(-a, a, 9), np.linspace(-b, b, 5))
    cz = roof_height(cx, cy, tile_amp=0.0, tile_period=period, **kw) - 0.35
    under = flip((np.stack([cx, cy, cz], -1).reshape(-1, 3), grid_faces(9, 5)))
    return top, under


def hall(spec: HallSpec, detail: float = 1.0) -> PartMesh:
    """One hall centred on the origin, long axis along +x, front facing −y, ground at z = 0."""
    mb = MeshBuilder(PARTS)
    wx, wy = spec.bays_x * spec.bay_m, spec.bays_y * spec.bay_m
    margin = 1.8 if spec.podium_m > 0.8 else 1.0
    px, py, pz = wx / 2 + margin, wy / 2 + margin, spec.podium_m
    mb.add("stone", box((-px, -py, -2.0), (px, py, pz), bottom=False))
    if spec.steps:
        n = max(2, int(round(pz / 0.3)))
        for k in range(n):
            z_top = pz * (n - k) / n
            depth = 0.4 * (k + 1)
            mb.add("stone", box((-spec.bay_m * 1.5, -py - depth, -0.5), (spec.bay_m * 1.5, -py, z_top), bottom=False))
    # columns on the bay grid
    sides = max(8, int(round(16 * detail)))
    ix, iy = np.meshgrid(np.arange(spec.bays_x + 1), np.arange(spec.bays_y + 1))
    cx = (ix.ravel() - spec.bays_x / 2) * spec.bay_m
    cy = (iy.ravel() - spec.bays_y / 2) * spec.bay_m
    bases = np.stack([cx, cy, np.full(cx.shape, pz)], -1)
    r = spec.column_d_m / 2
    mb.add("stone", cylinders(bases - [0, 0, 0.01], r * 1.5, 0.25, sides=sides))
    mb.add("vermilion", cylinders(bases, r, spec.column_m, sides=sides, top=False, taper=0.92))
    zt = pz + spec.column_m
    # beams along the column lines and bracket blocks on every column
    beam = 0.35
    for yy in np.unique(cy):
        mb.add("vermilion", box((-wx / 2 - 0.6, yy - beam, zt - 0.7), (wx / 2 + 0.6, yy + beam, zt)))
    for xx in np.unique(cx):
        mb.add("vermilion", box((xx - beam, -wy / 2 - 0.6, zt - 0.7), (xx + beam, wy / 2 + 0.6, zt)))
    mb.add("wood_dark", boxes(bases + [0, 0, spec.column_m + 0.25], [0.55, 0.55, 0.25]))
    _walls(mb, spec, wx, wy, pz, zt)
    # roof
    a, b = wx / 2 + spec.overhang_m, wy / 2 + spec.overhang_m
    xg = a - b * 0.75 if spec.hip_gable else a + 1.0
    z0 = zt + 0.3
    top, under = roof_mesh(a, b, z0, spec.roof_rise, xg, detail)
    n = face_normals(*top)
    steep = np.abs(n[:, 2]) < 0.35
    mb.add("tile", (top[0], top[1][~steep]))
    mb.add("plaster", (top[0], top[1][steep]))
    mb.add("wood_dark", under)
    ridge_z = z0 + spec.roof_rise * b
    ridge_x = (xg if spec.hip_gable else a)
    mb.add("ridge", box((-ridge_x, -0.35, ridge_z - 0.1), (ridge_x, 0.35, ridge_z + 0.7)))
    if spec.hip_gable:
        for sx in (-1, 1):
            x0 = sx * ridge_x
            mb.add("gold", box((min(x0, x0 - sx * 0.9), -0.3, ridge_z + 0.5), (max(x0, x0 - sx * 0.9), 0.3, ridge_z + 2.0)))
    return _compact(mb.build())


def _walls(mb: MeshBuilder, spec: HallSpec, wx: float, wy: float, pz: float, zt: float) -> None:
    t = 0.2
    walls = []
    if spec.walls in ("back", "sides+back"):
        walls.append(box((-wx / 2, wy / 2 - t, pz), (wx / 2, wy / 2 + t, zt - 0.7)))
    if spec.walls == "sides+back":
        for sx in (-1, 1):
            walls.append(box((sx * wx / 2 - t, -wy / 2, pz), (sx * wx / 2 + t, wy / 2, zt - 0.7)))
    if spec.walls == "centre":
        walls.append(box((-wx / 2, -t, pz), (wx / 2, t, zt - 0.7)))
    if walls:
        mb.add("plaster", concat(walls))
    if spec.walls in ("back", "sides+back") and spec.bays_x >= 3:
        # lattice doors on the front's middle bays (dark wood panels set back from the columns)
        d = spec.bay_m * (spec.bays_x - 2) / 2
        mb.add("wood_dark", box((-d, -wy / 2 + 0.8, pz), (d, -wy / 2 + 1.0, zt - 0.9)))


def _compact(m: PartMesh) -> PartMesh:
    """Drop vertices that no face uses."""
    used = np.unique(m.faces)
    remap = np.full(len(m.vertices), -1)
    remap[used] = np.arange(len(used))
    colors = None if m.colors is None else m.colors[used]
    return PartMesh(m.vertices[used], remap[m.faces], m.part, m.parts, colors)


# ------------------------------------------------------------------------ layout
#: Corridor rectangle of the compound (x0, y0, x1, y1) in site ENU metres.
COMPOUND = (-70.0, -40.0, 70.0, 130.0)
#: Corridor depth (two rows of columns), metres.
CORRIDOR_BAY = 4.0


def buildings(detail: float = 1.0) -> list[tuple[str, PartMesh, float, tuple[float, float]]]:
    """The palace's buildings: (name, mesh in local frame, rotation about z, (x, y) position)."""
    x0, y0, x1, y1 = COMPOUND
    main = HallSpec(9, 4, bay_m=4.5, podium_m=2.5, column_m=7.0, column_d_m=0.75, overhang_m=4.5)
    side = HallSpec(5, 2, bay_m=4.0, podium_m=1.0, column_m=4.5, column_d_m=0.55, overhang_m=3.0,
                    walls="sides+back")
    gate = HallSpec(5, 2, bay_m=3.8, podium_m=1.2, column_m=5.0, column_d_m=0.6, overhang_m=3.2,
                    walls="centre", steps=True)
    rear = HallSpec(7, 3, bay_m=3.6, podium_m=1.2, column_m=4.8, column_d_m=0.6, overhang_m=3.2)
    out = [
        ("main_hall", hall(main, detail), 0.0, (0.0, 75.0)),
        ("rear_hall", hall(rear, detail), 0.0, (0.0, 110.0)),
        ("east_hall", hall(side, detail), np.pi / 2, (45.0, 20.0)),
        ("west_hall", hall(side, detail), -np.pi / 2, (-45.0, 20.0)),
        ("middle_gate", hall(gate, detail), 0.0, (0.0, y0)),
    ]
    out += _corridors(detail)
    return out


def _corridors(detail: float) -> list[tuple[str, PartMesh, float, tuple[float, float]]]:
    x0, y0, x1, y1 = COMPOUND
    gate_gap = 13.0
    bay = CORRIDOR_BAY
    spec = HallSpec(1, 1, bay_m=bay, podium_m=0.5, column_m=3.6, column_d_m=0.4, overhang_m=1.6,
                    roof_rise=0.6, hip_gable=False, walls="centre", steps=False)
    segs = [  # (name, x_a, y_a, x_b, y_b)
        ("corridor_south_w", x0, y0, -gate_gap, y0),
        ("corridor_south_e", gate_gap, y0, x1, y0),
        ("corridor_north", x0, y1, x1, y1),
        ("corridor_west", x0, y0, x0, y1),
        ("corridor_east", x1, y0, x1, y1),
    ]
    out = []
    for name, xa, ya, xb, yb in segs:
        length = float(np.hypot(xb - xa, yb - ya))
        bays = max(1, int(round(length / bay)))
        s = HallSpec(bays, 1, bay_m=length / bays, podium_m=spec.podium_m, column_m=spec.column_m,
                     column_d_m=spec.column_d_m, overhang_m=spec.overhang_m, roof_rise=spec.roof_rise,
                     hip_gable=False, walls="centre", steps=False)
        rot = float(np.arctan2(yb - ya, xb - xa))
        out.append((name, hall(s, detail), rot, ((xa + xb) / 2, (ya + yb) / 2)))
    return out


def palace_footprints() -> list[tuple[float, float, float, float]]:
    """Axis-aligned (x0, y0, x1, y1) boxes that the palace occupies, for keeping the real site clear."""
    x0, y0, x1, y1 = COMPOUND
    pad = 12.0
    return [(x0 - pad, y0 - pad, x1 + pad, y1 + pad)]
