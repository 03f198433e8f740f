"""Options of step ``reconstruct`` (``ReconstructOptions``) and the step's file names."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from mrgrid.errors import InputError
from operators.reconstruct.colmap import (
    MapperKind,
    MatchMode,
    SfmSettings,
)
from operators.reconstruct.icp import MeshAlign
from operators.reconstruct.mesh import MeshFrame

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
    gcp_anisotropic: bool = True
    """Refine the GCP fit with each GCP's triangulation covariance (steep rays: known well across, poorly along
    the vertical) instead of one isotropic σ per GCP (docs/reconstruct.md)."""
    max_gcp_error_m: float = 1.0
    """A GCP farther than this from its surveyed position after the fit is dropped (named) and the fit redone, metres."""
    max_gcp_ray_px: float = 5.0
    """Triangulation: drop an observation whose ray misses the GCP by more than this angle, in capture pixels."""
    gcp_target_m: float = 0.0
    """Width of the GCP targets in metres (a checker's side, a disc's diameter). Given, each click is refined to
    its target's centre in the capture (the centroid of a point-symmetric target's contrast; docs/reconstruct.md);
    0 = unknown: the clicks are used as they are."""
    gcp_refine_max_px: float = 1.5
    """A refined click that moves further than this from the click (capture pixels) is refused and the click kept."""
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
    photo_align: bool = True
    """With a mesh, refine every panorama's rotation (and centre, ``photo_fit_position``) until the captures agree
    on the mesh (photometric, every textured pixel votes), and turn the centres with the rotation they all share (the frame's tilt) about the
    ground below them; kept only when the captures agree better (docs/reconstruct.md, "Photometric refinement")."""
    photo_fit_height: bool = True
    """In the photometric refinement, fit each panorama's height with its rotation, relative to the others (the
    common height stays the mesh alignment's): the ground's perspective pins it to centimetres. With
    ``photo_fit_position`` (the default) the whole centre is fitted, its height included, whatever this says."""
    photo_fit_position: bool = True
    """In the photometric refinement, fit each panorama's whole centre (its horizontal position too, relative to the
    others: the common position stays the GCP fit's), comparing the captures' texture (``photo_highpass_px``)."""
    photo_highpass_px: float = 1.0
    """The photometric refinement compares each capture less its Gaussian blur of this σ (pixels; 0 = the colours
    themselves): a glossy ground's sheen towards a low sun differs smoothly from capture to capture and pulled
    the centres off (docs/reconstruct.md)."""
    photo_silhouette_deg: float = 0.53
    """In the photometric refinement, the centres are fitted a second time, the rotations held, each panorama
    without the mesh points at a silhouette in its view (another depth this many degrees beside them): they
    shrink the layout of the centres (docs/reconstruct.md); 0 = no second pass."""
    photo_gcp_weight: float = 100.0
    """In the photometric refinement, how much each panorama's rays to the GCPs used in the GCP fit weigh against
    its colours (1 = a ray's miss over its σ counts as one colour residual of the capture's robust σ; 0 = not at
    all): they hold back the centres' common scale, which the colours alone let drift (docs/reconstruct.md)."""
    photo_max_points: int = 40000
    """At most this many textured mesh points in the photometric refinement (the most textured are kept)."""
    max_extent_ratio: float = 50.0
    """Refuse a mesh whose robust extent differs from the cameras' by more than this factor (wrong units)."""
    max_mesh_fit_share: float = 0.25
    """Refuse a mesh when the sparse points lie farther from it (median) than this share of the camera spread."""
    num_threads: int = 1
    """Threads for pycolmap's SIFT, matching and mapping. 1 (default): reproducible, the same inputs and
    options give byte-identical poses, so a run killed and resumed ends where an uninterrupted one does;
    more (-1 = all cores) is faster but not reproducible: two 2-thread runs on the tiny site differ."""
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
            ("photo_max_points", self.photo_max_points >= 200, "expected at least 200"),
            ("photo_silhouette_deg", math.isfinite(self.photo_silhouette_deg) and 0 <= self.photo_silhouette_deg <= 10,
             "expected 0 to 10 degrees"),
            ("photo_gcp_weight", math.isfinite(self.photo_gcp_weight) and self.photo_gcp_weight >= 0,
             "expected a weight ≥ 0"),
            ("photo_highpass_px", math.isfinite(self.photo_highpass_px) and 0 <= self.photo_highpass_px <= 64,
             "expected 0 … 64 pixels"),
            ("max_mesh_fit_share", self.max_mesh_fit_share > 0, "expected a positive share"),
            ("gcp_sigma_m", math.isfinite(self.gcp_sigma_m) and self.gcp_sigma_m > 0, "expected a positive σ in metres"),
            ("gps_sigma_m", math.isfinite(self.gps_sigma_m) and self.gps_sigma_m > 0, "expected a positive σ in metres"),
            ("max_gcp_error_m", math.isfinite(self.max_gcp_error_m) and self.max_gcp_error_m > 0,
             "expected a positive distance in metres"),
            ("max_gcp_ray_px", math.isfinite(self.max_gcp_ray_px) and self.max_gcp_ray_px > 0,
             "expected a positive angle in pixels"),
            ("gcp_target_m", math.isfinite(self.gcp_target_m) and self.gcp_target_m >= 0,
             "expected a width in metres (0 = unknown: no refinement)"),
            ("gcp_refine_max_px", math.isfinite(self.gcp_refine_max_px) and self.gcp_refine_max_px > 0,
             "expected a positive distance in pixels"),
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
