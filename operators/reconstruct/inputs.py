"""The inputs of step ``reconstruct``, read and validated before any work: captures, GPS, GCPs, mesh, existing model; their fingerprints."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import sha256_file
from mrgrid.errors import InputError
from mrgrid.images import EXPOSURE_FILE
from mrgrid.options import options_to_dict
from mrgrid.project import Project
from operators.reconstruct.colmap import (
    MatchMode,
    choose_match_mode,
)
from operators.reconstruct.gcp import (
    GcpSet,
    load_gcps,
)
from operators.reconstruct.gps import GpsTable, enu_from_wgs84, read_gps_csv
from operators.reconstruct.options import (
    CAPTURE_SUFFIXES,
    GCP_FILE,
    GCP_OBS_FILE,
    MESH_NAMES,
    SFM_FIELDS,
    STEP,
    ReconstructOptions,
)


@dataclass
class Inputs:
    """Everything the step reads, validated."""

    captures: list[str]
    """Project-relative capture paths, sorted (= flight order by file name)."""
    gps: GpsTable
    """Usable and rejected fixes."""
    gps_enu: dict[str, np.ndarray]
    """Capture → ENU position of its fix (usable fixes only)."""
    mask_path: Path
    """inputs/mask.png."""
    mesh_path: Path | None
    """The mesh to import, or None."""
    model_path: Path | None
    """The existing COLMAP model (absolute), or None to run SfM."""
    gcps: GcpSet | None = None
    """Ground control points and their observations (validated, ENU), or None."""
    files: list[Path] = field(default_factory=list)
    """Every input file, for the fingerprints."""
    root: Path | None = None
    """The project's root (capture and observation paths are relative to it)."""
    mesh: Any = None
    """The mesh file read and checked (``operators.reconstruct.mesh.check_mesh``) before any work, or None
    (no mesh, or ``load_inputs(verify=False)``: the import reads it)."""


def load_inputs(project: Project, options: ReconstructOptions, verify: bool = True) -> Inputs:
    """Read and validate the inputs; errors name the file and field. ``verify``: read every capture and
    the real mesh whole (a broken one fails here, before SfM writes anything); the status check only
    reads headers and does not load the mesh."""
    site = project.load().site
    captures = capture_names(project)
    check_captures(project, captures, verify)
    gps = read_gps_csv(project.path("inputs", "gps.csv"), captures)
    enu = enu_from_wgs84(gps.lla(), site.lat_deg, site.lon_deg, site.height_m)
    gps_enu = {f.image: enu[i] for i, f in enumerate(gps.fixes)}
    mask = project.path("inputs", "mask.png")
    if not mask.is_file():
        raise InputError(mask, "vehicle mask not found (white = vehicle; all black when nothing is occluded)")
    mesh = _mesh_path(project, options)
    loaded = None
    if mesh is not None and verify:  # a broken mesh stops the step before SfM writes anything
        from operators.reconstruct.mesh import check_mesh

        loaded = check_mesh(mesh)
    model = _project_path(project, options.existing_model)
    gcps = _load_gcps(project, options, captures, (site.lat_deg, site.lon_deg, site.height_m))
    files = [project.settings_file, gps.path, mask, *(project.root / c for c in captures)]
    if mesh is not None:
        files.append(mesh)
        if options.photo_align and (exposure := project.path("inputs", EXPOSURE_FILE)).is_file():
            files.append(exposure)  # the photometric refinement compares the captures over their exposure
    if gcps is not None:
        files += [gcps.path, gcps.obs_path]
    if model is not None:
        files += sorted(p for p in model.glob("*") if p.is_file())
    return Inputs(captures, gps, gps_enu, mask, mesh, model, gcps, files, project.root, loaded)


def _load_gcps(project: Project, options: ReconstructOptions, captures: list[str],
               origin: tuple[float, float, float]) -> GcpSet | None:
    """The GCP files (both or neither; a path given as an option must exist), validated, or None."""
    if not options.use_gcp:
        return None
    gcp = _project_path(project, options.gcp) or project.path("inputs", GCP_FILE)
    obs = _project_path(project, options.gcp_observations) or project.path("inputs", GCP_OBS_FILE)
    for path, opt in ((gcp, options.gcp), (obs, options.gcp_observations)):
        if opt is not None and not path.is_file():
            raise InputError(path, "GCP file not found", f"{STEP} option {'gcp' if path == gcp else 'gcp_observations'}")
    if not gcp.is_file() and not obs.is_file():
        return None
    if not obs.is_file():
        raise InputError(obs, f"GCP observations not found (image,gcp,x_px,y_px) but {gcp.name} is there; "
                              "give both or neither (--no-use-gcp ignores them)")
    if not gcp.is_file():
        raise InputError(gcp, f"GCP file not found (name,lat_deg,lon_deg,height_m) but {obs.name} is there; "
                              "give both or neither (--no-use-gcp ignores them)")
    from mrgrid.images import image_size

    gcps = load_gcps(gcp, obs, captures, image_size(project.root / captures[0]), origin)
    unknown = [n for n in check_names(options) if n not in gcps.names]
    if unknown:
        raise InputError(None, f"unknown GCP(s) {', '.join(unknown)}; {gcp.name} has {', '.join(gcps.names)}",
                         f"{STEP} option gcp_check")
    return gcps


def check_captures(project: Project, captures: list[str], verify: bool = True) -> tuple[int, int]:
    """The captures' common (width, height); ``InputError`` naming the first one that is not an 8-bit
    colour equirect (``mrgrid.images.check_capture``) or differs in size from the first."""
    from mrgrid.images import check_capture

    size = None
    for c in captures:
        s = check_capture(project.root / c, verify)
        if size is not None and s != size:
            raise InputError(project.root / c, f"size {s[0]}×{s[1]} differs from the first capture's {size[0]}×{size[1]}")
        size = s
    assert size is not None
    return size


def check_names(options: ReconstructOptions) -> list[str]:
    return [n.strip() for n in options.gcp_check.split(",") if n.strip()]


def _project_path(project: Project, path: Path | None) -> Path | None:
    """An option's path: absolute as given, else relative to the project root."""
    if path is None:
        return None
    path = Path(path)
    return path if path.is_absolute() else project.root / path


def capture_names(project: Project) -> list[str]:
    folder = project.path("captures")
    files = sorted(p for p in folder.glob("*") if p.suffix.lower() in CAPTURE_SUFFIXES) if folder.is_dir() else []
    if len(files) < 2:
        raise InputError(folder, f"{len(files)} capture(s) ({', '.join(CAPTURE_SUFFIXES)}); SfM needs at least 2")
    return [p.relative_to(project.root).as_posix() for p in files]


def _mesh_path(project: Project, options: ReconstructOptions) -> Path | None:
    if options.mesh is not None:
        path = _project_path(project, options.mesh)
        if not path.is_file():
            raise InputError(path, "mesh file not found", f"{STEP} option mesh")
        return path
    found = [p for n in MESH_NAMES if (p := project.path("inputs", n)).is_file()]
    if len(found) > 1:
        raise InputError(found[1], f"more than one real mesh: {', '.join(p.name for p in found)}; keep one")
    return found[0] if found else None


def fingerprints(inputs: Inputs, options: ReconstructOptions) -> tuple[str, str]:
    """(SfM fingerprint: captures, mask, SfM options; full fingerprint: every input and option)."""
    opts = options_to_dict(options)
    sfm = hashlib.sha256(json.dumps({k: opts[k] for k in SFM_FIELDS}, sort_keys=True).encode())
    spatial = choose_match_mode(options.match_mode, len(inputs.captures), bool(inputs.gps_enu),
                                options.exhaustive_max_panoramas) == MatchMode.SPATIAL
    for f in inputs.files:
        if (f.parent.name == "captures" or f == inputs.mask_path or f.parent == inputs.model_path
                or (spatial and f == inputs.gps.path)):  # spatial matching pairs by GPS
            sfm.update(f.name.encode() + sha256_file(f).encode())
    full = hashlib.sha256(json.dumps(opts, sort_keys=True).encode() + sfm.hexdigest().encode())
    for f in inputs.files:
        full.update(f.name.encode() + sha256_file(f).encode())
    return sfm.hexdigest(), full.hexdigest()
