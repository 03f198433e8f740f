"""What the error budget substitutes from ``truth/`` (evaluation only: nothing here feeds the pipeline).

- ``truth_views``: cube views at grid points rendered by Cycles from ``truth/site.blend``
  (the MR scene, or the real world alone), written as an ordinary views folder
  (``mrgrid.views``: EXR strips + views.json) that a sub-project's ``mr_views/`` or
  ``real_views/`` links to. Cached per point by a key of the scene's SHA-256, the face
  size, the samples and the kind.
- ``split_sun`` / ``truth_sky``: the true sky without the sun's disc (``truth/sky.exr``, the
  disc's texels set to the ring around it): what a real view's sky would be if the captures
  had not clipped, leaving the sun to the bake's sun lamp, as the pipeline does.
- ``write_truth_sun``: ``sky/sun.json`` in complete-sky's format with the true sun (what the
  disc held above the ring, per channel, and its direction).
- ``write_truth_sky_captures``: ``sky/captures/<stem>.exr`` for every capture: the raw
  capture (over its exposure) where its true ray meets the real world, the true sky
  elsewhere (the vehicle's mask included): complete-sky's output with a perfect sky.
- ``write_truth_mesh``: ``online/mesh.glb`` = the truth's real + virtual meshes, not
  simplified, with the state file ``package`` expects from ``simplify``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from mrgrid.atomic import sha256_file, write_json
from mrgrid.grid import GridSpec
from mrgrid.progress import Progress
from mrgrid.views import ViewIndex, write_view

#: A texel is part of the sun's disc when its mean RGB is at least this share of the brightest
#: (``operators.demo_site.sun.sun_irradiance_rgb``'s threshold).
DISC_THRESHOLD = 0.25
#: Part of every cache key here: bump it when what these functions make changes.
VERSION = 3


def split_sun(project_root: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sky without the disc (H, 2H, 3) float32, the disc's irradiance per channel, its unit direction).

    The disc's texels (mean RGB ≥ ``DISC_THRESHOLD`` × the brightest) are replaced by the median of
    the ring of texels around them, and what they held above that is the sun: the sky keeps its
    energy and the sun lamp gets the rest, none counted twice."""
    from scipy import ndimage

    from mrgrid.conventions import equirect_dirs, equirect_pixel_solid_angle
    from mrgrid.exr import read_exr_rgb

    sky = read_exr_rgb(project_root / "truth" / "sky.exr").astype(np.float64)
    h, w = sky.shape[:2]
    lum = sky.mean(-1)
    disc = lum >= DISC_THRESHOLD * lum.max()
    ring = ndimage.binary_dilation(disc, iterations=3) & ~disc
    fill = np.median(sky[ring], axis=0) if ring.any() else np.zeros(3)
    dirs, d_omega = equirect_dirs(w, h), equirect_pixel_solid_angle(w, h)
    excess = np.clip(sky[disc] - fill, 0.0, None)
    irradiance = (excess * d_omega[disc, None]).sum(0)
    direction = (dirs[disc] * excess.mean(-1, keepdims=True)).sum(0)
    out = sky.copy()
    out[disc] = np.minimum(sky[disc], fill)
    return out.astype(np.float32), irradiance, direction / np.linalg.norm(direction)


def truth_sky(project_root: Path) -> np.ndarray:
    """(H, 2H, 3) float32: ``truth/sky.exr`` without its disc (``split_sun``)."""
    return split_sun(project_root)[0]


def _pixel_sky(sky: np.ndarray, rows: np.ndarray, cols: np.ndarray, w: int, h: int, rotation: np.ndarray,
               n: int = 4) -> np.ndarray:
    """The sky averaged over each equirect pixel's footprint (``n`` × ``n`` samples), so that the
    bright aureole keeps its energy at a coarser resolution than the sky's."""
    from mrgrid.conventions import dirs_from_equirect_px, sample_equirect

    acc = np.zeros((len(rows), 3), np.float64)
    for dy in (np.arange(n) + 0.5) / n:
        for dx in (np.arange(n) + 0.5) / n:
            px = np.stack([cols + dx, rows + dy], -1)
            acc += sample_equirect(sky, dirs_from_equirect_px(px, w, h) @ rotation.T, "bilinear")
    return (acc / (n * n)).astype(np.float32)


def truth_views(project_root: Path, grid: GridSpec, points: list[int], face_size: int, kind: str, samples: int,
                folder: Path, progress: Progress) -> ViewIndex:
    """Cycles cube views of ``kind`` (``mr`` or ``real``) at ``points``; real views' sky without the disc."""
    from mrgrid.exr import write_exr
    from operators.demo_site.blender.reference import render_reference

    scene_sha = sha256_file(project_root / "truth" / "site.blend")
    key = hashlib.sha256(json.dumps([scene_sha, face_size, samples, kind, DISC_THRESHOLD, VERSION]).encode()).hexdigest()
    idx = ViewIndex.open(folder, kind, grid, face_size, meta={"source": "truth/site.blend (evaluation budget)"})
    camera_sky = None
    for n in points:
        progress.check()
        if idx.is_done(n) and idx.points[n].get("key") == key:
            continue
        if kind == "real" and camera_sky is None:  # made once, and only when a point is rendered
            camera_sky = write_exr(folder / "sky_without_disc.exr", truth_sky(project_root), half=False)
        rgb, depth = render_reference(project_root, grid.position(n), what=kind, layout="cube", size=face_size,
                                      samples=samples, camera_sky=camera_sky)
        write_view(idx.path(n), rgb, depth)
        idx.record(n, key=key)
    return idx


def true_sun(project_root: Path) -> dict:
    """complete-sky's ``sun.json`` fields for the true sun of ``truth/sky.exr`` (``split_sun``)."""
    _, rgb, d = split_sun(project_root)
    strength = float(rgb.max())
    return {"direction": [float(v) for v in d], "elevation_deg": float(np.degrees(np.arcsin(d[2]))),
            "irradiance_rgb": [float(v) for v in rgb], "strength": strength,
            "colour": [float(v / strength) for v in rgb], "spread": None, "pairs": 0, "points": {},
            "note": "the true sun of truth/sky.exr (evaluation budget)"}


def write_truth_sun(project_root: Path, sky_dir: Path) -> Path:
    return write_json(sky_dir / "sun.json", true_sun(project_root))


def write_truth_sky_captures(project_root: Path, sky_dir: Path, progress: Progress) -> list[Path]:
    """``sky_dir/captures/<stem>.exr`` for every capture of ``truth/poses.json`` (see the module docstring)."""
    import trimesh

    from mrgrid.conventions import equirect_dirs
    from mrgrid.exr import write_exr
    from mrgrid.images import EXPOSURE_FILE, read_exposures
    from mrgrid.poses import PoseSet
    from operators.complete_sky.inputs import read_capture

    poses = PoseSet.read(project_root / "truth" / "poses.json")
    mesh = trimesh.load(project_root / "truth" / "real_mesh.ply", force="mesh", process=False)
    sky = truth_sky(project_root)
    stops = read_exposures(project_root / "inputs" / EXPOSURE_FILE)
    sky_sha = sha256_file(project_root / "truth" / "sky.exr")
    out = []
    for pose in poses.panoramas:
        progress.check()
        path = sky_dir / "captures" / f"{Path(pose.image).stem}.exr"
        src = project_root / pose.image
        blob = [sky_sha, sha256_file(src), np.asarray(pose.centre, float).tolist(),
                np.asarray(pose.rotation, float).tolist(), stops.get(pose.image, 0.0), VERSION]
        key = hashlib.sha256(json.dumps(blob).encode()).hexdigest()
        if path.is_file() and _header_key(path) == key:
            out.append(path)
            continue
        rgb, _ = read_capture(src, 256, stops.get(pose.image, 0.0))
        h, w = rgb.shape[:2]
        dirs = equirect_dirs(w, h).reshape(-1, 3) @ np.asarray(pose.rotation, float).T
        origins = np.broadcast_to(np.asarray(pose.centre, float), dirs.shape)
        hit = np.zeros(len(dirs), bool)
        hit[mesh.ray.intersects_first(origins, dirs) >= 0] = True
        rgb = rgb.reshape(-1, 3).copy()
        rows, cols = np.divmod(np.flatnonzero(~hit), w)
        rgb[~hit] = _pixel_sky(sky, rows, cols, w, h, np.asarray(pose.rotation, float))
        out.append(write_exr(path, rgb.reshape(h, w, 3), half=False,
                             header={"mrgrid": "evaluation budget: capture with the true sky", KEY_ATTR: key}))
    return out


KEY_ATTR = "mrgrid_budget_key"


def _header_key(path: Path) -> str | None:
    from mrgrid.errors import InputError
    from mrgrid.exr import exr_header

    try:
        return exr_header(path).get(KEY_ATTR)
    except InputError:
        return None


def write_truth_mesh(project_root: Path, online: Path) -> Path:
    """``online/mesh.glb`` (truth real + virtual, not simplified) and its ``simplify.json``."""
    from mrgrid import meshes
    from operators.simplify.step import MESH_FILE, STATE_FILE

    src = [project_root / "truth" / "real_mesh.ply", project_root / "truth" / "virtual_mesh.ply"]
    fp = hashlib.sha256("".join(sha256_file(p) for p in src).encode()).hexdigest()
    mesh_path, state_path = online / MESH_FILE, online / STATE_FILE
    if state_path.is_file() and mesh_path.is_file():
        state = json.loads(state_path.read_text(encoding="utf-8"))
        if state.get("fingerprint") == fp and state.get("mesh_sha256") == sha256_file(mesh_path):
            return mesh_path
    mesh = meshes.merge([meshes.load_mesh(p) for p in src])
    meshes.write_glb(mesh_path, mesh)
    n = int(len(mesh.faces))
    write_json(state_path, {"fingerprint": fp, "mesh_sha256": sha256_file(mesh_path),
                            "triangles": {"merged": n, "simplified": n, "ratio": 1.0},
                            "source": f"truth/real_mesh.ply + truth/virtual_mesh.ply, not simplified ({n} triangles)"})
    return mesh_path
