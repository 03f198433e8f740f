"""A synthetic project for complete-sky: captures of an All Sky Model sky with a known Si.

Each capture is an 8-bit sRGB equirect image of the model sky (a fixed colour times the
model luminance) above a textured ground, seen through a random rotation (yaw, pitch,
roll); the mask hides a cap around the capture's own zenith, like a vehicle above the
camera. Poses are written as ``reconstruction/poses.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from mrgrid.conventions import encode_srgb8, equirect_dirs
from mrgrid.conventions.colour import LUMA
from mrgrid.grid import GridSpec
from mrgrid.poses import PanoPose, PoseSet
from mrgrid.project import Project, ProjectSettings, Site
from mrgrid.solar import parse_time, solar_position
from operators.complete_sky.allsky import allsky_relative_luminance
from operators.resample.synthetic import rotation

#: Nara, a morning in May (sun ≈ 58° high in the south-east).
SITE = Site(34.69, 135.80, 60.0, "2026-05-01T01:30:00Z")
#: Linear colour of the sky per unit luminance (bluish), normalised to luminance 1.
SKY_CHROMA = np.array([0.80, 1.00, 1.35]) / (np.array([0.80, 1.00, 1.35]) @ LUMA)


@dataclass
class SynthSky:
    """The truth of a synthetic project."""

    si: float
    lz: float
    sun_dir: np.ndarray

    def radiance(self, dirs_in_world: np.ndarray) -> np.ndarray:
        """(..., 3) linear colour of the sky along ``dirs_in_world`` (above the horizon)."""
        y = self.lz * allsky_relative_luminance(dirs_in_world, self.sun_dir, self.si)
        return y[..., None] * SKY_CHROMA



def render_capture(sky: SynthSky, world_from_pano: np.ndarray, width: int) -> np.ndarray:
    """8-bit sRGB equirect capture (H, W, 3) of the synthetic world."""
    dirs_in_world = equirect_dirs(width, width // 2) @ world_from_pano.T
    lin = sky.radiance(dirs_in_world)
    z = dirs_in_world[..., 2]
    ground = 0.08 + 0.04 * np.sin(40 * dirs_in_world[..., 0]) * np.cos(30 * dirs_in_world[..., 1])
    lin = np.where((z > 0)[..., None], lin, ground[..., None] * np.array([0.9, 0.75, 0.5]))
    return encode_srgb8(lin)


def zenith_cap_mask(width: int, cap_deg: float) -> np.ndarray:
    """(H, W) bool: the pano-frame cap within ``cap_deg`` of the capture's zenith."""
    z = equirect_dirs(width, width // 2)[..., 2]
    return z >= np.cos(np.radians(cap_deg))


def make_project(
    root: Path, si: float = 1.3, lz: float = 0.25, n: int = 6, width: int = 512,
    cap_deg: float = 30.0, seed: int = 5, site: Site = SITE,
) -> tuple[Project, SynthSky]:
    """Write a complete-sky-ready project under ``root``; returns it and the truth."""
    project = Project(root).create(ProjectSettings("synthetic sky", site, GridSpec.centred((20, 20), 10, 50)))
    sun = solar_position(parse_time(site.capture_time_utc or SITE.capture_time_utc), site.lat_deg, site.lon_deg)
    sky = SynthSky(si, lz, sun.direction)
    rng = np.random.default_rng(seed)
    panos = []
    for k in range(n):
        r = rotation(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(-12, 12)), np.radians(rng.uniform(-6, 6)))
        rel = f"inputs/captures/c{k:03d}.png"
        Image.fromarray(render_capture(sky, r, width)).save(root / rel)
        panos.append(PanoPose(rel, r, np.array([5.0 * k, 0.0, 50.0])))
    Image.fromarray((zenith_cap_mask(width, cap_deg) * 255).astype(np.uint8)).save(root / "inputs" / "mask.png")
    PoseSet(panos, source="synthetic").write(project.path("reconstruction", "poses.json"))
    return project, sky
