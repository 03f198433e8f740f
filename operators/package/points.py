"""One point of the dataset: its files encoded (``encode_point``) and the resume state that says it is done."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import sha256_file
from mrgrid.conventions import cube_to_strip
from mrgrid.encodings import COLOUR_CODECS, DEPTH_CODECS, WEBP_LOG_DEPTHS, WEBP_MAX_SIDE
from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.pointfiles import write_colour, write_colour_for_psnr, write_depth
from operators.package.options import STEP, PackageOptions


# --------------------------------------------------------------------------- encoding
def point_stem(index: int) -> str:
    return f"points/p{index:05d}"


def encode_point(out_dir: Path, index: int, views: dict[str, tuple[np.ndarray, np.ndarray]],
                 options: PackageOptions, params: dict[str, float]) -> dict[str, Any]:
    """Write one point's files; {variant: {"colour": rel, "depth": rel | None}, "depth": rel}.

    The first variant's depth is the point's shared depth; another variant gets its own
    file only where its encoded depth differs (the real world lacks the virtual buildings).
    """
    cext = COLOUR_CODECS[options.colour_encoding].extension
    dext = DEPTH_CODECS[options.depth_encoding].extension
    codec = DEPTH_CODECS[options.depth_encoding]
    stem = point_stem(index)
    files: dict[str, Any] = {}
    shared_codes = None
    for n, (v, (rgb, depth)) in enumerate(views.items()):
        colour_rel = f"{stem}.{v}.colour{cext}"
        chosen: dict[str, Any] = {}
        if options.quality is not None and options.colour_psnr_db > 0:
            q, db = write_colour_for_psnr(out_dir / colour_rel, cube_to_strip(rgb), options.colour_psnr_db)
            chosen = {"quality": q, "psnr_db": round(db, 3) if math.isfinite(db) else None}
        else:
            write_colour(out_dir / colour_rel, options.colour_encoding, cube_to_strip(rgb), quality=options.quality)
        strip = cube_to_strip(depth[..., None])[..., 0]
        codes = codec.encode(strip, params)
        own = None
        if n == 0:
            files["depth"] = f"{stem}.depth{dext}"
            write_depth(out_dir / files["depth"], options.depth_encoding, strip, params)
            shared_codes = codes
        elif not np.array_equal(codes, shared_codes):
            own = f"{stem}.{v}.depth{dext}"
            write_depth(out_dir / own, options.depth_encoding, strip, params)
        files[v] = {"colour": colour_rel, "depth": own, **chosen}
    return files


def check_face_size(options: PackageOptions, face_size: int) -> None:
    if options.colour_encoding == "webp-srgb8" and 6 * face_size > WEBP_MAX_SIDE:
        raise InputError(None, f"webp-srgb8 stores faces up to {WEBP_MAX_SIDE // 6} texels, the views have "
                               f"{face_size}; use --colour-encoding png-srgb8", f"{STEP} option colour_encoding")
    if options.depth_encoding in WEBP_LOG_DEPTHS and 6 * face_size > WEBP_MAX_SIDE:
        raise InputError(None, f"{options.depth_encoding} stores faces up to {WEBP_MAX_SIDE // 6} texels, the views have "
                               f"{face_size}; use --depth-encoding png16-inverse", f"{STEP} option depth_encoding")


# --------------------------------------------------------------------------- state
def options_key(options: PackageOptions, params: dict[str, float], face_size: int) -> str:
    d = {**options_to_dict(options), "params": params, "face_size": face_size}
    d.pop("allow_missing")
    d.pop("mesh")
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def load_state(path: Path) -> dict[str, Any]:
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
        return state if isinstance(state, dict) else {}
    except (OSError, json.JSONDecodeError):
        return {}


def point_done(out_dir: Path, rec: dict[str, Any] | None, key: str, sources: dict[str, str]) -> bool:
    """True when the point's files were made from ``sources`` with ``key`` and are intact."""
    if not rec or rec.get("key") != key or rec.get("sources") != sources:
        return False
    files = rec.get("files", {})
    return bool(files) and all((out_dir / p).is_file() and sha256_file(out_dir / p) == h for p, h in files.items())


def record_files(out_dir: Path, files: dict[str, Any]) -> dict[str, str]:
    """{relative path: SHA-256} of a point's written files."""
    paths = [files["depth"]]
    for k, v in files.items():
        if k != "depth":
            paths += [v["colour"]] + ([v["depth"]] if v["depth"] else [])
    return {p: sha256_file(out_dir / p) for p in paths}
