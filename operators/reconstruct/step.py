"""Step ``reconstruct`` (paper §4.1): camera poses of the 360° captures in the metric site frame.

Reads ``inputs/captures/*``, ``inputs/mask.png``, ``inputs/gps.csv``, the site origin of
``project.json``, when there are some, ground control points (``inputs/gcp.csv`` +
``inputs/gcp_observations.csv``) and, when there is one, the dense mesh ``inputs/real_mesh.*``
(or ``mesh``); or an existing COLMAP model (``existing_model``) instead of running SfM.
Writes into ``reconstruction/``::

    poses.json            world_from_pano (rotation, centre) of every capture, ENU (mrgrid.poses)
    cameras.json          the virtual views: intrinsics, cam_from_pano in our pano frame
    points.ply            sparse points, ENU metres, with colours
    real_mesh.ply         the validated mesh in the site frame (when a mesh was given)
    colmap/rig/           the COLMAP model of the virtual views, ENU
    colmap/equirect/      one EQUIRECTANGULAR image per capture, ENU (for MVS tools and viewers)
    colmap/sfm/           the mapper's model in its own frame (resume, and the "reconstruction frame")
    work/                 rendered views, masks, database.db (scratch; safe to delete)
    state.json            fingerprints: a re-run with the same inputs redoes nothing

and ``reports/reconstruct.json`` + ``reports/reconstruct.txt``. A re-run whose SfM inputs
and options are unchanged reuses ``colmap/sfm`` and only redoes the alignment and mesh.
See ``docs/reconstruct.md``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import sha256_file, write_json, write_text
from mrgrid.errors import InputError, MrgridError
from mrgrid.options import options_to_dict
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus

from .sfm.align import Alignment, Sim3, ransac_sim3
from .sfm.colmap import MapperKind, MatchMode, PanoPoseSfm, SfmSettings, choose_match_mode
from .sfm.gcp import GcpFit, GcpSet, Triangulated, fit_with_gcps, load_gcps, triangulate_gcps
from .sfm.gps import GpsTable, enu_from_wgs84, read_gps_csv
from .sfm.icp import MeshAlign
from .sfm.mesh import MeshFrame

STEP = "reconstruct"
CAPTURE_SUFFIXES = (".png", ".jpg", ".jpeg")
MESH_NAMES = ("real_mesh.ply", "real_mesh.obj", "real_mesh.glb", "real_mesh.gltf")
GCP_FILE, GCP_OBS_FILE = "gcp.csv", "gcp_observations.csv"
STATE_FILE = "state.json"
#: Options that change the SfM model (the rest only change alignment, mesh and outputs).
SFM_FIELDS = ("existing_model", "match_mode", "exhaustive_max_panoramas", "sequential_overlap",
              "spatial_max_distance_m", "mapper", "face_px", "max_features", "peak_threshold",
              "domain_size_pooling", "mask_dilate_px", "seed")


@dataclass(kw_only=True)
class ReconstructOptions:
    """Options of ``mrgrid reconstruct``."""

    existing_model: Path | None = None
    """A COLMAP sparse model to use instead of running SfM: an EQUIRECTANGULAR model (one image per capture, e.g. pycolmap.panorama's sparse_equirectangular) or mrgrid's cube-rig model."""
    match_mode: MatchMode = MatchMode.AUTO
    """Image pairs to match: auto, exhaustive, sequential (flight order) or spatial (GPS neighbours)."""
    exhaustive_max_panoramas: int = 40
    """With match_mode auto: match exhaustively up to this many panoramas."""
    sequential_overlap: int = 10
    """Sequential matching: pair each panorama with this many following ones (file-name order)."""
    spatial_max_distance_m: float = 100.0
    """Spatial matching: pair panoramas whose GPS fixes are at most this far apart, metres."""
    mapper: MapperKind = MapperKind.GLOBAL
    """COLMAP mapper: global (default: one model for the whole flight; measured on the small demo site the incremental mapper split it into overlapping models, 18 or 11 of 24 registered) or incremental."""
    face_px: int | None = None
    """Side of each virtual cube view in pixels; None = a quarter of the capture width, at least 256."""
    max_features: int = 8192
    """Most SIFT features per virtual view."""
    peak_threshold: float = 0.002
    """SIFT peak threshold (COLMAP's default 0.0067 finds too few features on small, soft aerial views)."""
    domain_size_pooling: bool = True
    """SIFT domain-size pooling (DSP-SIFT): more distinctive descriptors, about 3× slower extraction."""
    mask_dilate_px: int = 4
    """Grow the vehicle mask by this many panorama pixels so that no descriptor straddles its edge."""
    use_gcp: bool = True
    """Use ground control points when their files are there (--no-use-gcp: GPS only)."""
    gcp: Path | None = None
    """Ground control points (name,lat_deg,lon_deg,height_m; WGS84, ellipsoidal height); None = inputs/gcp.csv when present."""
    gcp_observations: Path | None = None
    """The GCPs' centres clicked in the captures (image,gcp,x_px,y_px); None = inputs/gcp_observations.csv."""
    gcp_sigma_m: float = 0.05
    """Standard deviation of a GCP's surveyed position in the weighted fit, metres (its triangulation's own variance is added)."""
    gps_sigma_m: float = 2.5
    """Standard deviation of a GPS fix in the weighted fit with GCPs, metres (isotropic)."""
    max_gcp_error_m: float = 1.0
    """A GCP farther than this from its surveyed position after the fit is dropped (named) and the fit redone, metres."""
    max_gcp_ray_px: float = 5.0
    """Triangulation: drop an observation whose ray misses the GCP by more than this angle, in capture pixels."""
    gcp_check: str = ""
    """Comma-separated GCP names held out of the fit as check points (their residuals are reported)."""
    max_gps_error_m: float = 10.0
    """RANSAC inlier threshold of the GPS alignment, metres: fixes farther than this from their camera are outliers (named in the report)."""
    min_registered: int = 3
    """Fail when fewer panoramas register (the rest are reported, never silently dropped)."""
    mesh: Path | None = None
    """Dense real mesh (PLY/OBJ/glTF) to import; None = inputs/real_mesh.* when present."""
    mesh_frame: MeshFrame = MeshFrame.AUTO
    """Frame of the mesh file: site (ENU), reconstruction (the SfM model's frame) or auto (where the sparse points lie on it)."""
    mesh_align: MeshAlign = MeshAlign.VERTICAL
    """With a site-frame mesh, register the sparse points to it after the GPS alignment (point-to-plane ICP) so the cameras agree with the mesh later steps render with: off (GPS only, as the paper), vertical (tilt and height from the mesh; scale, heading and horizontal position from GPS) or full; kept only if every GPS inlier stays within max_gps_error_m."""
    max_extent_ratio: float = 50.0
    """Refuse a mesh whose robust extent differs from the cameras' by more than this factor (wrong units)."""
    max_mesh_fit_share: float = 0.25
    """Refuse a mesh when the sparse points lie farther from it (median) than this share of the camera spread."""
    num_threads: int = -1
    """Threads for pycolmap (-1 = all cores)."""
    seed: int = 0
    """Random seed of pycolmap and of the RANSAC sampling."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("exhaustive_max_panoramas", self.exhaustive_max_panoramas >= 2, "expected at least 2"),
            ("sequential_overlap", self.sequential_overlap >= 1, "expected at least 1"),
            ("spatial_max_distance_m", self.spatial_max_distance_m > 0, "expected a positive distance"),
            ("face_px", self.face_px is None or 64 <= self.face_px <= 4096, "expected 64 … 4096"),
            ("max_features", self.max_features >= 100, "expected at least 100"),
            ("peak_threshold", 0 < self.peak_threshold < 0.1, "expected 0 < threshold < 0.1"),
            ("mask_dilate_px", 0 <= self.mask_dilate_px <= 64, "expected 0 … 64"),
            ("max_gps_error_m", math.isfinite(self.max_gps_error_m) and self.max_gps_error_m > 0,
             "expected a positive distance in metres"),
            ("min_registered", self.min_registered >= 1, "expected at least 1"),
            ("max_extent_ratio", self.max_extent_ratio > 1, "expected more than 1"),
            ("max_mesh_fit_share", self.max_mesh_fit_share > 0, "expected a positive share"),
            ("gcp_sigma_m", math.isfinite(self.gcp_sigma_m) and self.gcp_sigma_m > 0, "expected a positive σ in metres"),
            ("gps_sigma_m", math.isfinite(self.gps_sigma_m) and self.gps_sigma_m > 0, "expected a positive σ in metres"),
            ("max_gcp_error_m", math.isfinite(self.max_gcp_error_m) and self.max_gcp_error_m > 0,
             "expected a positive distance in metres"),
            ("max_gcp_ray_px", math.isfinite(self.max_gcp_ray_px) and self.max_gcp_ray_px > 0,
             "expected a positive angle in pixels"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")

    def sfm_settings(self) -> SfmSettings:
        return SfmSettings(
            match_mode=self.match_mode, sequential_overlap=self.sequential_overlap,
            spatial_max_distance_m=self.spatial_max_distance_m,
            exhaustive_max_panoramas=self.exhaustive_max_panoramas, mapper=self.mapper,
            max_features=self.max_features, peak_threshold=self.peak_threshold,
            domain_size_pooling=self.domain_size_pooling, num_threads=self.num_threads, seed=self.seed)


# --------------------------------------------------------------------------- inputs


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


def load_inputs(project: Project, options: ReconstructOptions) -> Inputs:
    """Read and validate the inputs; errors name the file and field."""
    site = project.load().site
    captures = capture_names(project)
    gps = read_gps_csv(project.path("inputs", "gps.csv"), captures)
    enu = enu_from_wgs84(gps.lla(), site.lat_deg, site.lon_deg, site.height_m)
    gps_enu = {f.image: enu[i] for i, f in enumerate(gps.fixes)}
    mask = project.path("inputs", "mask.png")
    if not mask.is_file():
        raise InputError(mask, "vehicle mask not found (white = vehicle; all black when nothing is occluded)")
    mesh = _mesh_path(project, options)
    model = _project_path(project, options.existing_model)
    gcps = _load_gcps(project, options, captures, (site.lat_deg, site.lon_deg, site.height_m))
    files = [project.settings_file, gps.path, mask, *(project.root / c for c in captures)]
    if mesh is not None:
        files.append(mesh)
    if gcps is not None:
        files += [gcps.path, gcps.obs_path]
    if model is not None:
        files += sorted(p for p in model.glob("*") if p.is_file())
    return Inputs(captures, gps, gps_enu, mask, mesh, model, gcps, files)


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
    unknown = [n for n in _check_names(options) if n not in gcps.names]
    if unknown:
        raise InputError(None, f"unknown GCP(s) {', '.join(unknown)}; {gcp.name} has {', '.join(gcps.names)}",
                         f"{STEP} option gcp_check")
    return gcps


def _check_names(options: ReconstructOptions) -> list[str]:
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


# --------------------------------------------------------------------------- the step


def reconstruct_status(project: Project, options: ReconstructOptions) -> StepStatus:
    """Complete when poses.json validates and state.json matches the current inputs and options."""
    try:
        inputs = load_inputs(project, options)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    rec = project.path("reconstruction")
    state = _read_state(rec / STATE_FILE)
    if not state or state.get("fingerprint") != fingerprints(inputs, options)[1]:
        return StepStatus(False, "no reconstruction, or it is stale")
    try:
        poses = PoseSet.read(rec / "poses.json")
    except InputError as exc:
        return StepStatus(False, str(exc))
    return StepStatus(True, f"{len(poses.registered())}/{len(poses.panoramas)} panoramas registered")


def run_reconstruct(project: Project, options: ReconstructOptions, progress: Progress) -> StepResult:
    """SfM (or the existing model), GPS alignment, mesh import, outputs and report (module docstring)."""
    t_start = time.monotonic()
    options.validate()
    inputs = load_inputs(project, options)
    fp_sfm, fp_full = fingerprints(inputs, options)
    rec_dir = project.path("reconstruction")
    progress.set_total(7)
    timings: dict[str, float] = {}
    model = _get_model(project, inputs, options, fp_sfm, progress, timings)
    _check_registered(inputs, model, options)
    t0 = time.monotonic()
    aligned = _align(inputs, model.poses, options)
    progress.advance(note="GPS alignment")
    mesh = _import_mesh(inputs, options, model, aligned)
    timings["align_s"] = time.monotonic() - t0
    progress.advance(note="mesh")
    t0 = time.monotonic()
    outputs = _write_outputs(project, inputs, model, aligned, mesh)
    timings["write_s"] = time.monotonic() - t0
    timings["total_s"] = time.monotonic() - t_start
    report = _report(project, inputs, options, model, aligned, mesh, timings)
    write_json(rec_dir / STATE_FILE, {"fingerprint": fp_full, "sfm_fingerprint": fp_sfm})
    write_text(project.path("reports", f"{STEP}.txt"), report_text(report))
    progress.advance(note="report")
    return StepResult(STEP, outputs=outputs, report=report, seconds=timings["total_s"])


def _read_state(path: Path) -> dict[str, Any] | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return d if isinstance(d, dict) else None


# --------------------------------------------------------------------------- model


@dataclass
class Model:
    """The SfM model in its own frame, and the panoramas' poses in it."""

    rig: Any | None
    """pycolmap Reconstruction of the virtual views (None for an equirect existing model)."""
    equirect: Any
    """pycolmap Reconstruction with one EQUIRECTANGULAR image per panorama."""
    poses: dict[str, PanoPoseSfm]
    """Capture (project-relative) → pose in the SfM frame."""
    source: str
    """'sfm', 'sfm (reused)' or 'existing model <path>'."""
    cube: Any | None = None
    """The CubeRig, when the views are mrgrid's."""
    stats: dict[str, Any] = field(default_factory=dict)
    """Features, matches, models found."""


def _get_model(project: Project, inputs: Inputs, options: ReconstructOptions, fp_sfm: str,
               progress: Progress, timings: dict[str, float]) -> Model:
    from .sfm import pipeline

    if inputs.model_path is not None:
        model = pipeline.from_existing(project, inputs.captures, inputs.model_path)
        progress.advance(4, note="existing model")
        return model
    return pipeline.from_sfm(project, inputs, options, fp_sfm, progress, timings)


def _check_registered(inputs: Inputs, model: Model, options: ReconstructOptions) -> None:
    if len(model.poses) < options.min_registered:
        missing = [Path(c).name for c in inputs.captures if c not in model.poses]
        raise MrgridError(f"{len(model.poses)}/{len(inputs.captures)} panoramas registered, fewer than "
                          f"min_registered = {options.min_registered}; not registered: {', '.join(missing[:10])}"
                          f"{' …' if len(missing) > 10 else ''} (larger captures, a lower peak_threshold or "
                          "exhaustive matching may help)")


# --------------------------------------------------------------------------- alignment


@dataclass
class Aligned:
    """The similarity ENU ← SfM and how the GPS fixes fared."""

    sim3: Sim3
    """Final ENU from SfM (GPS, refined on the mesh when that was asked and kept)."""
    gps: Alignment
    """The GPS RANSAC fit."""
    images: list[str]
    """Captures that took part (registered and with a usable fix), in the order of ``gps`` arrays."""
    src: np.ndarray
    """(N, 3) their camera centres in the SfM frame."""
    dst: np.ndarray
    """(N, 3) their GPS fixes in ENU."""
    refinement: dict[str, Any] = field(default_factory=dict)
    """The mesh refinement's figures, when tried."""
    gcp_tri: list[Triangulated] = field(default_factory=list)
    """The GCPs triangulated in the SfM frame (empty without GCPs)."""
    gcp_fit: GcpFit | None = None
    """The weighted GCP + GPS fit, when GCPs were given."""
    gps_sigma_m: float = 2.5
    """σ of a GPS fix in the weighted fits with GCPs (ReconstructOptions.gps_sigma_m)."""

    @property
    def gcp_used(self) -> int:
        return len(self.gcp_fit.used) if self.gcp_fit is not None and self.gcp_fit.sim3 is not None else 0

    def gcp_rmse_m(self, sim3: Sim3 | None = None) -> float | None:
        """RMS distance of the used GCPs from their survey under ``sim3`` (default: the final one)."""
        if not self.gcp_used:
            return None
        d = np.linalg.norm((sim3 or self.sim3).apply(self.gcp_fit.src) - self.gcp_fit.dst, axis=1)
        return float(np.sqrt(np.mean(d**2)))

    def world_pose(self, pose: PanoPoseSfm) -> tuple[np.ndarray, np.ndarray]:
        """(world_from_pano in our convention, centre ENU) of a pose in the SfM frame."""
        from .sfm.frames import orthonormalize, world_from_pano

        r = orthonormalize(self.sim3.rotation @ world_from_pano(pose.rotation))
        return r, self.sim3.apply(pose.centre)


def _align(inputs: Inputs, poses: dict[str, PanoPoseSfm], options: ReconstructOptions) -> Aligned:
    images = [c for c in inputs.captures if c in poses and c in inputs.gps_enu]
    if len(images) < 3:
        raise MrgridError(f"only {len(images)} registered panorama(s) have a usable GPS fix; at least 3 are "
                          f"needed for the metric frame (registered: {len(poses)}, fixes: {len(inputs.gps_enu)})")
    src = np.array([poses[c].centre for c in images])
    dst = np.array([inputs.gps_enu[c] for c in images])
    try:
        fit = ransac_sim3(src, dst, options.max_gps_error_m, seed=options.seed)
    except ValueError as exc:
        raise MrgridError(f"GPS alignment failed: {exc} ({inputs.gps.path})") from None
    aligned = Aligned(fit.sim3, fit, images, src, dst)
    if inputs.gcps is not None:
        _align_gcps(inputs, poses, options, aligned)
    return aligned


def _align_gcps(inputs: Inputs, poses: dict[str, PanoPoseSfm], options: ReconstructOptions, aligned: Aligned) -> None:
    """Triangulate the GCPs in the SfM frame and refit ENU ← SfM to them and the GPS inliers (sfm/gcp.py)."""
    aligned.gps_sigma_m = options.gps_sigma_m
    aligned.gcp_tri = triangulate_gcps(inputs.gcps, poses, inputs.gcps.size, options.max_gcp_ray_px)
    inl = aligned.gps.inliers
    aligned.gcp_fit = fit_with_gcps(aligned.gcp_tri, inputs.gcps.enu, aligned.src[inl], aligned.dst[inl],
                                    aligned.gps.sim3, options.gcp_sigma_m, options.gps_sigma_m,
                                    options.max_gcp_error_m, set(_check_names(options)))
    if aligned.gcp_fit.sim3 is not None:
        aligned.sim3 = aligned.gcp_fit.sim3


def _import_mesh(inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned) -> Any | None:
    """The MeshImport in ENU, refining ``aligned`` on it when ``align_to_mesh``."""
    if inputs.mesh_path is None:
        return None
    from .sfm.mesh import import_mesh

    points_sfm = _sparse_points(model.equirect)
    centres = np.array([aligned.world_pose(p)[1] for p in model.poses.values()])
    imp = import_mesh(inputs.mesh_path, options.mesh_frame, aligned.sim3, centres, aligned.sim3.apply(points_sfm),
                      options.max_extent_ratio, options.max_mesh_fit_share, options.max_gps_error_m)
    if options.mesh_align != MeshAlign.OFF and imp.report["frame_in_file"] == MeshFrame.SITE.value and len(points_sfm):
        from .sfm.icp import refine_on_mesh

        aligned.refinement = {"mode": options.mesh_align.value, **refine_on_mesh(
            imp.mesh, points_sfm, aligned, options.mesh_align, options.max_gps_error_m,
            max_gcp_error_m=options.max_gcp_error_m)}
    return imp


def _sparse_points(model: Any) -> np.ndarray:
    pts = [p.xyz for p in model.points3D.values() if p.track.length() >= 2]
    return np.asarray(pts, float).reshape(-1, 3)


# --------------------------------------------------------------------------- outputs


def _write_outputs(project: Project, inputs: Inputs, model: Model, aligned: Aligned, mesh: Any | None) -> list[Path]:
    from .sfm import pipeline

    rec_dir = project.path("reconstruction")
    out = pipeline.write_models(rec_dir, model, aligned.sim3)
    out.append(_write_poses(rec_dir / "poses.json", inputs, model, aligned))
    if mesh is not None:
        from .sfm.mesh import write_ply

        out.append(write_ply(rec_dir / "real_mesh.ply", mesh.mesh))
    return out


def _write_poses(path: Path, inputs: Inputs, model: Model, aligned: Aligned) -> Path:
    panos = []
    for image in inputs.captures:
        time_utc = inputs.gps.times.get(image)
        if image in model.poses:
            r, c = aligned.world_pose(model.poses[image])
            panos.append(PanoPose(image, r, c, time_utc))
        else:
            panos.append(PanoPose(image, None, None, time_utc))
    extra = {"enu_from_sfm": aligned.sim3.to_dict(), "model": model.source,
             "gps_outliers": [img for img, ok in zip(aligned.images, aligned.gps.inliers, strict=True) if not ok],
             "gcp_used": aligned.gcp_fit.used if aligned.gcp_used else []}
    return PoseSet(panos, source=_source_label(model), extra=extra).write(path)


def _source_label(model: Model) -> str:
    try:
        from importlib.metadata import version

        v = version("pycolmap")
    except Exception:  # noqa: BLE001 - metadata may be missing in odd installs
        v = "?"
    return f"pycolmap {v} + GPS ({model.source})"


# --------------------------------------------------------------------------- report


def _report(project: Project, inputs: Inputs, options: ReconstructOptions, model: Model, aligned: Aligned,
            mesh: Any | None, timings: dict[str, float]) -> dict[str, Any]:
    from .sfm.report import build_report

    return build_report(project, inputs, options, model, aligned, mesh, timings)


def report_text(report: dict[str, Any]) -> str:
    from .sfm.report import render_text

    return render_text(report)
