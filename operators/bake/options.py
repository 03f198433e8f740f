"""Options of step ``bake`` (``BakeOptions``): the one object the CLI, the panel, ``blender -b`` and the farm set."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

from mrgrid.errors import InputError
from mrgrid.project import Project

#: The artist's scene, beside ``project.json`` (``blender -b PROJECT/project.blend ...``).
BLEND_NAME = "project.blend"


class Prefilter(enum.StrEnum):
    """How OpenImageDenoise treats its albedo and normal guides (Cycles' ``denoising_prefilter``)."""

    ACCURATE = "accurate"
    """Denoise the guides first (Cycles' default; the slowest)."""
    FAST = "fast"
    """Use the guides as they are (assumes they are nearly noise-free)."""
    NONE = "none"
    """No guides prefilter at all."""


class DenoiseQuality(enum.StrEnum):
    """OpenImageDenoise's quality (Cycles' ``denoising_quality``): its network's size."""

    HIGH = "high"
    """The best (Cycles' default)."""
    BALANCED = "balanced"
    """Between the two."""
    FAST = "fast"
    """The quickest."""


class Device(enum.StrEnum):
    """Where Cycles renders (``operators.bake.blender.device``)."""

    AUTO = "auto"
    """The best GPU backend with a device (OptiX, CUDA, HIP, oneAPI, Metal), else the CPU."""
    CPU = "cpu"
    """The CPU (``threads`` of it)."""
    CUDA = "cuda"
    """NVIDIA GPUs through CUDA."""
    OPTIX = "optix"
    """NVIDIA RTX GPUs through OptiX (hardware ray tracing)."""
    HIP = "hip"
    """AMD GPUs through HIP."""
    ONEAPI = "oneapi"
    """Intel GPUs through oneAPI."""
    METAL = "metal"
    """Apple GPUs through Metal."""


@dataclass(kw_only=True)
class BakeOptions:
    """How to bake the MR views (``mrgrid bake PROJECT``, the add-on's panel, ``blender -b``)."""

    points: str | None = None
    """Grid points to bake as index ranges, e.g. "0-20,25" (inclusive); empty = every point."""
    samples: int = 32
    """Cycles samples per texel (the maximum when adaptive sampling is on)."""
    adaptive: bool = False
    """Adaptive sampling: stop a texel early once its noise is below adaptive_threshold."""
    adaptive_threshold: float = 0.01
    """Noise threshold of adaptive sampling (Cycles' default is 0.01; larger is faster, noisier)."""
    adaptive_min_samples: int = 0
    """Samples every texel takes before adaptive sampling may stop it; 0 = Cycles' automatic minimum, which at
    the default threshold exceeds 32 samples (adaptive sampling then changes nothing)."""
    denoise: bool = True
    """Denoise the combined and shadow-catcher passes with OpenImageDenoise."""
    denoise_prefilter: Prefilter = Prefilter.NONE
    """What the denoiser does with its albedo and normal guides: accurate (denoise them first), fast (use them as
    they are) or none; docs/bake.md measures the three."""
    denoise_quality: DenoiseQuality = DenoiseQuality.HIGH
    """OpenImageDenoise's quality: high, balanced or fast (docs/bake.md measures them)."""
    full_frame: bool = False
    """Render every texel of the six faces (the reference path); otherwise only where the virtual objects can change
    the view (their pixels, shadows and near field: ``operators.bake.influence``), a face without influence not at
    all."""
    influence_tolerance: float = 1.0 / 1024
    """Path probability below which a real texel counts as out of the virtual objects' reach: a texel is rendered
    where one light path from it meets a virtual object at least this often (1/1024: a change a 1024-spp render
    could tell from its noise)."""
    device: Device = Device.CPU
    """Cycles device: cpu, a GPU backend (cuda, optix, hip, oneapi, metal: an error when this Blender has no
    such device), or auto (the best GPU backend with a device, else the CPU)."""
    threads: int = 0
    """CPU threads for Cycles; 0 = all cores."""
    seed: int = 0
    """Cycles' sampling seed (the same for every face and point: reproducible bakes)."""
    blend: Path | None = None
    """The artist's .blend; empty = PROJECT/project.blend, or the template when there is none."""
    save_blend: bool = False
    """Save the .blend after the bake (never done unless asked; the artist's file stays as it was)."""
    force: bool = False
    """Bake again the points already baked and valid (otherwise a re-run resumes)."""
    sun_strength: float | None = None
    """Strength (irradiance) of a sun lamp added at the capture time's solar position when the scene
    is set up from the template (no project .blend): empty = the one complete-sky estimated from the
    captures' shadows (``sky/sun.json``; no sun when there is none), 0 = no sun. A .blend of the
    artist's is used as it is."""
    sun_colour: tuple[float, ...] = ()
    """Linear RGB colour of that sun lamp; empty = the estimated colour (white without an estimate)."""

    def check(self, source: str | Path | None = None) -> None:
        """Raise ``InputError`` naming the field for any value that cannot work."""
        if self.samples < 1:
            raise InputError(source, f"must be ≥ 1, got {self.samples}", "samples")
        if not 0 < self.adaptive_threshold < 1:
            raise InputError(source, f"must be in (0, 1), got {self.adaptive_threshold}", "adaptive_threshold")
        if not 0 < self.influence_tolerance < 1:
            raise InputError(source, f"must be in (0, 1), got {self.influence_tolerance}", "influence_tolerance")
        if self.adaptive_min_samples < 0:
            raise InputError(source, f"must be ≥ 0 (0 = automatic), got {self.adaptive_min_samples}",
                             "adaptive_min_samples")
        if self.threads < 0:
            raise InputError(source, f"must be ≥ 0 (0 = all cores), got {self.threads}", "threads")
        if self.sun_strength is not None and not self.sun_strength >= 0:
            raise InputError(source, f"must be ≥ 0 (0 = no sun, empty = estimated), got {self.sun_strength}",
                             "sun_strength")
        if self.sun_colour and (len(self.sun_colour) != 3 or min(self.sun_colour) < 0):
            raise InputError(source, f"expected 3 non-negative numbers (R, G, B), got {self.sun_colour}", "sun_colour")


def blend_path(project: Project, options: BakeOptions) -> Path:
    """The .blend a headless bake opens (it may not exist: then the template is used)."""
    if options.blend is not None and str(options.blend):
        p = Path(options.blend)
        return p if p.is_absolute() else project.root / p
    return project.root / BLEND_NAME
