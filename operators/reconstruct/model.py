"""What the stages of ``reconstruct`` produce: the SfM ``Model`` and its ``Aligned`` frame (ENU ← SfM)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from operators.reconstruct.align import Alignment, Sim3
from operators.reconstruct.gcp import Triangulated
from operators.reconstruct.gcp_fit import GcpFit
from operators.reconstruct.models import PanoPoseSfm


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
    """'sfm' (``stats["reused"]`` says whether from ``colmap/sfm`` of an earlier run) or 'existing model <path>'."""
    cube: Any | None = None
    """The CubeRig, when the views are mrgrid's."""
    stats: dict[str, Any] = field(default_factory=dict)
    """Features, matches, models found."""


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
    gcp_refine: Any = None
    """The clicks' refinement (``gcp_refine.RefineReport``), when the targets' width was given."""
    gps_sigma_m: float = 2.5
    """σ of a GPS fix in the weighted fits with GCPs (ReconstructOptions.gps_sigma_m)."""
    photo: Any = None
    """The photometric refinement (``photo.PhotoAlignResult``), when it ran."""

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
        from operators.reconstruct.frames import orthonormalize, world_from_pano

        r = orthonormalize(self.sim3.rotation @ world_from_pano(pose.rotation))
        return r, self.sim3.apply(pose.centre)

    def pano_dirs(self, pose: PanoPoseSfm, dirs_sfm: np.ndarray) -> np.ndarray:
        """(n, 3) unit rays in the panorama's own frame of (n, 3) rays from it in the SfM frame."""
        d = np.asarray(dirs_sfm, float).reshape(-1, 3) @ (self.world_pose(pose)[0].T @ self.sim3.rotation).T
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def delivered_gcps(self, poses: dict[str, PanoPoseSfm]) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """GCP → (its point, the rays' centres, their unit directions), in ENU: each GCP triangulated from its kept
        rays at the delivered poses (``final_pose``: after the mesh and photometric refinements), which the GCP
        fit's residuals predate."""
        from operators.reconstruct.gcp import triangulate_rays

        out = {}
        for t in self.gcp_tri:
            if t.point is None or len(t.images) < 2:
                continue
            final = [self.final_pose(i, poses[i]) for i in t.images]
            dirs = np.array([r @ self.pano_dirs(poses[i], d)[0] for (r, _), i, d in zip(final, t.images, t.dirs,
                                                                                       strict=True)])
            centres = np.array([c for _, c in final])
            try:
                x, _ = triangulate_rays(centres, dirs)
            except ValueError:
                continue
            out[t.name] = (x, centres, dirs)
        return out

    def final_pose(self, image: str, pose: PanoPoseSfm) -> tuple[np.ndarray, np.ndarray]:
        """``world_pose``, then the photometric refinement where it was kept: what poses.json holds."""
        if self.photo is not None and self.photo.accepted and image in self.photo.rotations:
            return self.photo.rotations[image], self.photo.centres[image]
        return self.world_pose(pose)
