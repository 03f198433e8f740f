"""Reference images of the evaluation views: the truth scene rendered by Cycles (imports bpy lazily).

Each view is rendered twice by the demo site's reference renderer
(``operators.demo_site.blender.reference``): the MR scene ("mr": palace standing in the real
world, true sky, true shadows) at ``reference_samples`` denoised, and the virtual model
alone at 1 sample for its depth. A pixel belongs to the *virtual region* when the
virtual model is what the MR render sees there (its depth within 1 % + 5 cm of the MR
depth); every other pixel is the *real region* (terrain, real buildings, sky, and the
shadows the palace casts on them).

Results are cached in ``EVAL/reference/<view>.npz`` (linear RGB float32, radial depth,
the mask, and the key they were made with), written atomically; a cached file is used
again when its key — view, image size, field of view, samples and the truth scene's
SHA-256 — matches, so an interrupted evaluation resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrgrid.atomic import atomic_path, sha256_file
from mrgrid.errors import InputError
from mrgrid.metrics import display_srgb
from mrgrid.progress import Progress

from .options import EvaluateOptions
from .viewpoints import View, horizontal_fov_deg

#: Virtual-region test: the virtual model's depth within this of the MR depth (relative, absolute m).
REL_TOL, ABS_TOL = 0.01, 0.05


@dataclass
class Reference:
    """The reference of one view."""

    rgb: np.ndarray
    """(H, W, 3) linear RGB float32."""
    depth: np.ndarray
    """(H, W) radial depth, metres (+inf = sky)."""
    virtual: np.ndarray
    """(H, W) bool: the virtual model is what is seen."""

    @property
    def srgb8(self) -> np.ndarray:
        return srgb8(self.rgb)


def srgb8(rgb: np.ndarray) -> np.ndarray:
    """8-bit codes of linear RGB under the metrics' display transform."""
    return np.round(display_srgb(rgb) * 255.0).astype(np.uint8)


def pinhole(view: View, options: EvaluateOptions) -> dict:
    """``render_reference`` arguments of ``view``'s image: its camera, the options' size and field of view."""
    return dict(layout="pinhole", size=(options.width, options.height), direction=view.forward,
                fov_deg=horizontal_fov_deg(options.fov_y_deg, options.width, options.height))


def truth_blend(project_root: Path) -> Path:
    p = project_root / "truth" / "site.blend"
    if not p.is_file():
        raise InputError(p, "the evaluation renders its references from the demo site's truth scene, "
                         "which this project lacks (make the project with `mrgrid demo-site`)")
    return p


def view_key(view: View, options: EvaluateOptions, scene_sha: str) -> str:
    blob = json.dumps([view.to_dict(), options.width, options.height, options.fov_y_deg,
                       options.reference_samples, scene_sha, REL_TOL, ABS_TOL], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def load_cached(path: Path, key: str) -> Reference | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            return Reference(z["rgb"].astype(np.float32), z["depth"].astype(np.float32), z["virtual"].astype(bool))
    except (OSError, KeyError, ValueError):
        return None


def render_references(project_root: Path, views: list[View], options: EvaluateOptions, folder: Path,
                      progress: Progress) -> dict[str, Reference]:
    """The reference of every view, rendered or taken from the cache in ``folder``."""
    scene_sha = sha256_file(truth_blend(project_root))
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[str, Reference] = {}
    for view in views:
        progress.check()
        path, key = folder / f"{view.name}.npz", view_key(view, options, scene_sha)
        ref = None if options.force else load_cached(path, key)
        if ref is None:
            ref = render_one(project_root, view, options)
            with atomic_path(path) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, key=np.array(key), rgb=ref.rgb, depth=ref.depth, virtual=ref.virtual)
        out[view.name] = ref
        progress.advance(1, f"reference {view.name}")
    return out


def render_noise_twins(project_root: Path, views: list[View], options: EvaluateOptions, folder: Path,
                       progress: Progress) -> dict[str, np.ndarray]:
    """Each view's MR reference rendered again with another Cycles seed (the truth scene's + 1), sRGB8.

    The reference's own noise floor (the error budget's row R0); cached like the references."""
    scene_sha = sha256_file(truth_blend(project_root))
    site = json.loads((project_root / "truth" / "site.json").read_text(encoding="utf-8"))
    seed = int(site.get("options", {}).get("seed", 0)) + 1
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for view in views:
        progress.check()
        path, key = folder / f"{view.name}.npz", view_key(view, options, f"{scene_sha}:seed{seed}")
        rgb = None
        try:
            with np.load(path, allow_pickle=False) as z:
                rgb = z["rgb"] if str(z["key"]) == key else None
        except (OSError, KeyError, ValueError):
            pass
        if rgb is None:
            from operators.demo_site.blender.reference import render_reference

            rgb, _ = render_reference(project_root, view.position, what="mr", samples=options.reference_samples,
                                      seed=seed, **pinhole(view, options))
            rgb = np.asarray(rgb, np.float32)
            with atomic_path(path) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, key=np.array(key), rgb=rgb)
        out[view.name] = srgb8(rgb)
    return out


def render_one(project_root: Path, view: View, options: EvaluateOptions) -> Reference:
    """Render the MR reference and the virtual region of ``view`` (Cycles through bpy)."""
    from operators.demo_site.blender.reference import render_reference

    common = pinhole(view, options)
    rgb, depth = render_reference(project_root, view.position, what="mr", samples=options.reference_samples,
                                  **common)
    _, vdepth = render_reference(project_root, view.position, what="virtual", samples=1, denoise=False, **common)
    virtual = np.isfinite(vdepth) & (vdepth <= depth * (1.0 + REL_TOL) + ABS_TOL)
    return Reference(np.asarray(rgb, np.float32), np.asarray(depth, np.float32), virtual)
