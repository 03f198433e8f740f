"""The pieces of the bad-input corpus (``tests/helpers/bad_inputs.py``): the ``Case`` record, the
valid projects a case corrupts one input of, and small file corrupters.

Bases (each made once per test module, then copied per case):

- ``site``: a synthetic project every step can start from, cheap to make anywhere (no bpy):
  6 captures of 64 × 32 (``operators.resample.synthetic``), the vehicle mask, poses, completed
  EXR captures, ``gps.csv``, ``gcp.csv`` + ``gcp_observations.csv``, a real mesh, a virtual
  model (``inputs/virtual/palace.glb``) and 8² real and MR views at every grid point;
- ``dataset``: a valid online dataset (``tests.helpers.synth_dataset.make_dataset``);
- ``tiny``: the tiny demo site (``tiny_site_master``; needs bpy): the real demo inputs.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.grid import GridSpec

#: The ``site`` base's grid: 3 × 3 points 20 m apart, 30 m up (that of ``tests.helpers.synth_scene``).
SITE_GRID = GridSpec.centred((40, 40), 20, 30.0)
#: The ``dataset`` base's grid (point 3 missing).
DATASET_GRID = GridSpec(origin=(-10.0, -10.0), spacing=(20.0, 20.0), counts=(2, 2), levels=(50.0,))
CAPTURE_WIDTH = 64
#: The commands that only read a dataset (no ``--progress``).
READERS = ("validate", "info")
GCP_NAMES = ("GCP1", "GCP2", "GCP3")
#: ``project.json`` step options of the ``site`` base: its views' face size; no sun estimate (its
#: 64-pixel captures show no shadow to estimate one from).
STEP_OPTIONS = {"resample": {"face_size": 8, "depth_size": 16}, "complete-sky": {"estimate_sun": False}}


@dataclass(frozen=True)
class Case:
    """One bad input: ``make`` corrupts one file of a copy of ``base``; the command must fail."""

    id: str
    """Unique, short, kebab-case."""
    step: str
    """The command run: ``mrgrid <step> <base copy> <cli_args>``."""
    category: str
    """Which kind of input (captures, masks, GPS, GCP, meshes, virtual models, project.json, manifests,
    point files, CLI options)."""
    input: str
    """The input corrupted, relative to the base copy (or the option)."""
    what: str
    """What is wrong with it (one line of the docs table)."""
    make: Callable[[Path], None]
    """Corrupt the copy (the project or dataset folder) in place."""
    expect: str
    """Regex searched in the one error line."""
    names: str
    """Text the error line must contain: the file's name (or the option's)."""
    cli_args: tuple[str, ...] = ()
    """Options after the path; ``{root}`` stands for the base copy's folder."""
    base: str = "site"
    """``site``, ``dataset`` or ``tiny`` (module docstring)."""
    exit_code: int = 1
    """1 for bad input, 2 for a bad command line (argparse)."""
    xfail: str = ""
    """Why the case fails for now (code another engineer owns); empty = it must pass."""

    def argv(self, root: Path) -> list[str]:
        """The command line after ``mrgrid``; a pipeline step's progress lines are turned off."""
        if self.step == "demo-site":
            return [self.step, "--out", str(root), *self.cli_args]
        quiet = ("--progress", "none") if self.step not in READERS else ()
        return [self.step, str(root), *quiet, *(a.replace("{root}", str(root)) for a in self.cli_args)]


# --------------------------------------------------------------------------- the bases
def make_site(root: Path) -> Path:
    """The ``site`` base (module docstring) under ``root``; returns the project folder."""
    from mrgrid.meshes import write_glb
    from mrgrid.poses import PoseSet
    from operators.resample.synthetic import write_site
    from tests.helpers.synth_views import write_views

    project, _ = write_site(root, SITE_GRID, n_captures=6, width=CAPTURE_WIDTH, completed=True, supersample=1)
    poses = PoseSet.read(project.path("reconstruction", "poses.json"))
    site = project.load().site
    rows = ["image,lat_deg,lon_deg,height_m,time_utc"]
    for n, p in enumerate(poses.panoramas):
        lat, lon, h = _wgs84(np.asarray(p.centre, float), site.lat_deg, site.lon_deg, site.height_m)
        rows.append(f"{p.image},{lat:.9f},{lon:.9f},{h:.3f},2026-05-01T01:{30 + n:02d}:00Z")
    write_lines(project.path("inputs", "gps.csv"), rows)
    gcps = ["name,lat_deg,lon_deg,height_m"]
    for k, name in enumerate(GCP_NAMES):
        lat, lon, h = _wgs84(np.array([10.0 * k - 10, 5.0 * k, 0.0]), site.lat_deg, site.lon_deg, site.height_m)
        gcps.append(f"{name},{lat:.9f},{lon:.9f},{h:.3f}")
    write_lines(project.path("inputs", "gcp.csv"), gcps)
    obs = ["image,gcp,x_px,y_px"]
    for k, name in enumerate(GCP_NAMES):
        obs += [f"{poses.panoramas[i].image},{name},{10 + 9 * k},{20 + k}" for i in (k, k + 1, k + 2)]
    write_lines(project.path("inputs", "gcp_observations.csv"), obs)
    write_glb(project.path("virtual", "palace.glb"), _box((-5, -5, 0), (5, 5, 12)))
    write_views(project.path("real_views"), "real", SITE_GRID, 8)
    write_views(project.path("mr_views"), "mr", SITE_GRID, 8)
    edit_json(project.settings_file, lambda d: d.update(steps=STEP_OPTIONS))
    return project.root


def make_base_dataset(root: Path) -> Path:
    """The ``dataset`` base: a valid online dataset (8² faces, png16-inverse depth); returns its folder."""
    from tests.helpers.synth_dataset import make_dataset

    return make_dataset(root, DATASET_GRID, face_size=8, missing=(3,)).parent


def _wgs84(enu: np.ndarray, lat0: float, lon0: float, h0: float) -> tuple[float, float, float]:
    """Latitude, longitude, height of a point ``enu`` metres from the origin (small-distance approximation)."""
    r = 6_378_137.0
    return (lat0 + math.degrees(enu[1] / r), lon0 + math.degrees(enu[0] / (r * math.cos(math.radians(lat0)))),
            h0 + float(enu[2]))


def _box(lo, hi):
    import trimesh

    return trimesh.creation.box(bounds=np.array([lo, hi], float))


# --------------------------------------------------------------------------- corrupters
def write_lines(path: Path, lines: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def truncate(path: Path, keep: float = 0.5) -> None:
    """Keep the first ``keep`` share of the file's bytes."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def garbage(path: Path, n: int = 512, seed: int = 7) -> None:
    """Replace the file by ``n`` random bytes (what a broken copy or a wrong file leaves)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"\x89\x00\xff\xfe" + np.random.default_rng(seed).bytes(n))


def text_file(path: Path, text: str = "this is not an image\n") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def save_image(path: Path, mode: str, size: tuple[int, int] | None = None, fmt: str | None = None) -> None:
    """Rewrite the image at ``path`` in PIL ``mode`` (``I;16``, ``L``, ``CMYK`` …), optionally resized, in ``fmt``."""
    from PIL import Image

    with Image.open(path) as im:
        rgb = im.convert("RGB")
    if size is not None:
        rgb = rgb.resize(size)
    if mode == "I;16":
        out = Image.fromarray((np.asarray(rgb.convert("L"), np.uint16) * 257).astype(np.uint16))
    else:
        out = rgb.convert(mode)
    out.save(path, format=fmt or "PNG")


def png_bomb(path: Path, width: int = 200_000, height: int = 100_000) -> None:
    """A PNG whose header claims ``width`` × ``height`` pixels (20 G by default) over a tiny body."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    body = zlib.compress(b"\x00" * 64)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", body) + chunk(b"IEND", b""))


def edit_json(path: Path, edit: Callable[[dict], None]) -> None:
    """Load, ``edit`` in place, write back (indented)."""
    d = json.loads(path.read_text(encoding="utf-8"))
    edit(d)
    path.write_text(json.dumps(d, indent=2), encoding="utf-8")


def edit_csv(path: Path, edit: Callable[[list[list[str]]], None]) -> None:
    """Split into rows of cells (header first), ``edit`` in place, write back."""
    rows = [line.split(",") for line in path.read_text(encoding="utf-8").splitlines() if line]
    edit(rows)
    write_lines(path, [",".join(r) for r in rows])


def set_column(path: Path, column: str, value: str, rows: slice = slice(1, None)) -> None:
    """Set ``column`` to ``value`` in the data ``rows`` of a CSV file."""
    def edit(table: list[list[str]]) -> None:
        i = table[0].index(column)
        for r in table[rows]:
            r[i] = value
    edit_csv(path, edit)


def drop_column(path: Path, column: str) -> None:
    def edit(table: list[list[str]]) -> None:
        i = table[0].index(column)
        for r in table:
            del r[i]
    edit_csv(path, edit)


def transform_ply(path: Path, fn: Callable[[np.ndarray], np.ndarray], faces: bool = True) -> None:
    """Rewrite a PLY mesh with vertices ``fn(vertices)`` (and no faces when ``faces`` is False)."""
    import trimesh

    m = trimesh.load(path, force="mesh", process=False)
    out = trimesh.Trimesh(fn(np.asarray(m.vertices, float)), np.asarray(m.faces) if faces else np.zeros((0, 3), int),
                          process=False)
    path.write_bytes(out.export(file_type="ply", encoding="binary"))


def empty_ply(path: Path) -> None:
    """A valid PLY file holding no vertex and no face."""
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                     b"property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
