"""``mrgrid bench package``: size and quality of the online encodings against the float views.

For each candidate encoding (colour × depth) the grid-point views of a views folder
(a bake's ``mr_views/``, a resample's ``real_views/``, or any folder of
``mrgrid.views`` files) are encoded exactly as ``mrgrid package`` writes them, and
measured against the float views:

- ``bytes_per_point``: colour + depth file bytes of one point and variant, scaled to
  512² faces (``bytes × (512/S)²``, exact when the views are 512²);
- ``psnr_db``: PSNR of the decoded 8-bit sRGB colour against the float colour put
  through the same display transform (clip to [0, 1], sRGB curve), peak 1;
- ``flip``: mean NVIDIA FLIP (LDR) between the same two sRGB images;
- ``depth_max_rel_error``: largest relative depth error of the finite depths;
- ``ratio_vs_raw``: uncompressed 8-bit RGB + 8-bit depth (the paper's 4 bytes a texel,
  6 MB a point at 512²) over ``bytes_per_point``.

``default`` names the encoding ``PackageOptions()`` chooses. With ``--visibility`` it
also runs the viewer's per-pixel visibility test (paper Eq. 6, docs/dataset-format.md
§ "Reading a dataset" step 5) from viewpoints inside a grid cell on a mesh, once with
the float depths and once with each depth encoding, and counts the decisions and
pixels that differ (``operators.package.visibility``).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid import metrics
from mrgrid.conventions import cube_to_strip
from mrgrid.encodings import DEFAULT_DEPTH_PARAMS, DEPTH_CODECS
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json
from mrgrid.metrics import display_srgb, flip_mean
from mrgrid.pointfiles import read_colour, read_depth, write_colour, write_depth
from mrgrid.views import INDEX_FILE, ViewIndex, read_view
from operators.package.options import PackageOptions
from operators.package.sources import depth_params

#: Colour candidates: (label, encoding, WebP quality or None).
COLOUR_CANDIDATES = (
    ("png", "png-srgb8", None), ("webp-lossless", "webp-srgb8", None),
    ("webp-q95", "webp-srgb8", 95), ("webp-q90", "webp-srgb8", 90),
    ("webp-q85", "webp-srgb8", 85), ("webp-q75", "webp-srgb8", 75),
)
DEPTH_CANDIDATES = ("png16-inverse", "webp-log16", "webp-log12", "png16-linear", "png8-linear")
PAPER_FACE = 512


@dataclass
class Measured:
    """One file kind's measurements for one candidate over the bench points."""

    bytes: float
    """Mean file bytes per point (at the views' face size)."""
    quality: dict[str, float]
    """psnr_db and flip (colour) or error statistics (depth)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--views", type=Path, help="a views folder (mr_views/, real_views/ or a bench source); "
                   "default: a synthetic 512² scene")
    p.add_argument("--project", type=Path, help="take the views from PROJECT/mr_views (else real_views)")
    p.add_argument("--points", type=int, default=2, help="bench points (default 2)")
    p.add_argument("--no-flip", action="store_true", help="skip FLIP (the slowest measurement)")
    p.add_argument("--colour-quality", type=int, nargs="+", default=[], metavar="Q",
                   help="also measure lossy WebP colour at these qualities (0 … 100)")
    p.add_argument("--visibility", action="store_true",
                   help="also measure visibility-test errors of the depth encodings (needs 4 neighbours and a mesh)")
    p.add_argument("--mesh", type=Path, help="mesh for --visibility (glb in glTF axes, or ply/obj ENU); "
                   "default PROJECT/online/mesh.glb")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(p: argparse.ArgumentParser) -> None:
    """The ``mrgrid bench package`` target (``mrgrid.cli.bench.BENCH_TARGETS``)."""
    p.description = __doc__.split("\n\n")[0]
    add_arguments(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    folder = _views_folder(args)
    views = load_views(folder, args.points) if folder else synthetic_views(args.points)
    extra = tuple((f"webp-q{q}", "webp-srgb8", q) for q in args.colour_quality
                  if all(q != c[2] for c in COLOUR_CANDIDATES))
    result = bench_encodings(views, flip=not args.no_flip, colours=COLOUR_CANDIDATES + extra)
    result["source"] = str(folder) if folder else "synthetic scene (checkerboard ground + sky)"
    if args.visibility:
        from operators.package.visibility import bench_visibility

        result["visibility"] = bench_visibility(folder, args.mesh or _default_mesh(args))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
    return 0


def _views_folder(args: argparse.Namespace) -> Path | None:
    if args.views:
        return args.views
    if args.project:
        for name in ("mr_views", "real_views"):
            if (args.project / name / INDEX_FILE).is_file():
                return args.project / name
        raise SystemExit(f"{args.project}: neither mr_views/ nor real_views/ has a {INDEX_FILE}")
    return None


def _default_mesh(args: argparse.Namespace) -> Path | None:
    return args.project / "online" / "mesh.glb" if args.project else None


# --------------------------------------------------------------------------- sources
def load_views(folder: Path, limit: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{index: (rgb strip (6S, S, 3), depth strip (6S, S))} of up to ``limit`` done points."""
    d = read_json(folder / INDEX_FILE)
    grid = GridSpec.from_dict(d["grid"], source=str(folder / INDEX_FILE))
    idx = ViewIndex.open(folder, d["kind"], grid, d["face_size"])
    done = [n for n in sorted(idx.points) if idx.is_done(n)][: max(limit, 1)]
    if not done:
        raise SystemExit(f"{folder}: no finished view")
    out = {}
    for n in done:
        rgb, depth, _ = read_view(idx.path(n))
        out[n] = (cube_to_strip(rgb), cube_to_strip(depth[..., None])[..., 0])
    return out


def synthetic_views(count: int, face: int | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Views (``face``², default 512²) of a checkerboard ground plane and a sky: a fallback."""
    from mrgrid.conventions.cube import cube_dirs

    dirs = cube_dirs(face or PAPER_FACE)
    out = {}
    for n in range(count):
        o = np.array([5.0 * n, 3.0, 50.0])
        with np.errstate(divide="ignore"):
            t = np.where(dirs[..., 2] < 0, -o[2] / dirs[..., 2], np.inf)
        p = o + dirs * np.where(np.isfinite(t), t, 0)[..., None]
        check = (np.floor(p[..., 0] / 10) + np.floor(p[..., 1] / 10)) % 2
        ground = np.where(check[..., None] == 0, [0.55, 0.45, 0.25], [0.15, 0.3, 0.12])
        sky = np.array([0.35, 0.55, 0.95]) * (0.6 + 0.4 * np.clip(dirs[..., 2:], 0, 1))
        rgb = np.where(np.isfinite(t)[..., None], ground, sky).astype(np.float32)
        out[n] = (cube_to_strip(rgb), cube_to_strip(t[..., None].astype(np.float32))[..., 0])
    return out


# --------------------------------------------------------------------------- metrics
def psnr_db(ref: np.ndarray, test: np.ndarray) -> float:
    """PSNR in dB of two images with values in [0, 1] (peak 1); inf when identical."""
    v = metrics.psnr_db(ref, test)
    return float("inf") if v is None else v


def measure_colour(views, encoding: str, quality: int | None, tmp: Path, flip: bool) -> Measured:
    sizes, psnrs, flips = [], [], []
    ext = ".webp" if encoding == "webp-srgb8" else ".png"
    for n, (rgb, _) in views.items():
        path = write_colour(tmp / f"c{n}{ext}", encoding, rgb, quality=quality)
        sizes.append(path.stat().st_size)
        ref, test = display_srgb(rgb), display_srgb(read_colour(path, encoding))
        psnrs.append(psnr_db(ref, test))
        if flip:
            flips.append(flip_mean(ref, test))
    q = {"psnr_db": float(np.mean(psnrs))}
    if flip:
        q["flip"] = float(np.mean(flips))
    return Measured(float(np.mean(sizes)), q)


def measure_depth(views, encoding: str, params: dict[str, float], tmp: Path) -> Measured:
    sizes, rel, absolute = [], [], []
    for n, (_, depth) in views.items():
        path = write_depth(tmp / f"d{n}{DEPTH_CODECS[encoding].extension}", encoding, depth, params)
        sizes.append(path.stat().st_size)
        back = read_depth(path, encoding, params)
        fin = np.isfinite(depth)
        if not np.array_equal(np.isfinite(back), fin):
            raise AssertionError(f"{encoding}: sky and finite depths were mixed up")
        err = np.abs(back[fin].astype(np.float64) - depth[fin])
        rel.append(float((err / depth[fin]).max()) if fin.any() else 0.0)
        absolute.append(float(err.max()) if fin.any() else 0.0)
    return Measured(float(np.mean(sizes)), {"max_rel_error": max(rel), "max_abs_error_m": max(absolute)})


def bench_params(views, encoding: str) -> dict[str, float]:
    """Depth parameters as ``mrgrid package`` picks them for these views."""
    fin = [d[np.isfinite(d)] for _, d in views.values()]
    fin = [f for f in fin if f.size]
    if not fin:
        return dict(DEFAULT_DEPTH_PARAMS[encoding])
    lo, hi = min(float(f.min()) for f in fin), max(float(f.max()) for f in fin)
    return depth_params(PackageOptions(depth_encoding=encoding), lo, hi)


def bench_encodings(views, flip: bool = True, colours=COLOUR_CANDIDATES) -> dict[str, Any]:
    """Measure every colour × depth candidate on ``views`` ({index: (rgb strip, depth strip)});
    ``colours``: (label, encoding, WebP quality or None) triples."""
    import tempfile

    t0 = time.monotonic()
    face = next(iter(views.values()))[1].shape[1]
    scale = (PAPER_FACE / face) ** 2
    raw = 6 * PAPER_FACE**2 * 4
    with tempfile.TemporaryDirectory(prefix="mrgrid-bench-") as tmp:
        colour = {lab: measure_colour(views, enc, q, Path(tmp), flip) for lab, enc, q in colours}
        params = {enc: bench_params(views, enc) for enc in DEPTH_CANDIDATES}
        depth = {enc: measure_depth(views, enc, params[enc], Path(tmp)) for enc in DEPTH_CANDIDATES}
    rows = {}
    for lab, enc, q in colours:
        for denc in DEPTH_CANDIDATES:
            c, d = colour[lab], depth[denc]
            bpp = (c.bytes + d.bytes) * scale
            rows[f"{lab}+{denc}"] = {
                "colour": enc, "colour_quality": q, "depth": denc, "depth_params": params[denc],
                "bytes_per_point": round(bpp), "colour_bytes": round(c.bytes * scale),
                "depth_bytes": round(d.bytes * scale), "ratio_vs_raw": raw / bpp,
                **c.quality, **{f"depth_{k}": v for k, v in d.quality.items()},
            }
    return {"face_size": face, "scaled_to_face": PAPER_FACE, "points": len(views),
            "raw_8bit_rgbd_bytes_per_point": raw, "default": default_label(), "encodings": rows,
            "seconds": time.monotonic() - t0}


def default_label() -> str:
    """The bench label of ``PackageOptions()``'s encoding."""
    o = PackageOptions()
    colour = "webp-lossless" if o.lossless else f"webp-q{o.colour_quality}"
    colour = colour if o.colour_encoding == "webp-srgb8" else "png"
    return f"{colour}+{o.depth_encoding}"


def format_table(result: dict[str, Any]) -> str:
    """The result as an aligned text table."""
    lines = [f"source: {result['source']} ({result['points']} points, face {result['face_size']}², "
             f"bytes scaled to {result['scaled_to_face']}²; raw 8-bit RGB+D = "
             f"{result['raw_8bit_rgbd_bytes_per_point'] / 1e6:.2f} MB/point)",
             f"{'encoding':34s} {'MB/point':>9s} {'×raw':>6s} {'PSNR dB':>8s} {'FLIP':>7s} {'depth rel err':>13s}"]
    for name, r in result["encodings"].items():
        mark = "  <- default" if name == result["default"] else ""
        flip = f"{r['flip']:.4f}" if "flip" in r else "-"
        lines.append(f"{name:34s} {r['bytes_per_point'] / 1e6:9.3f} {r['ratio_vs_raw']:6.1f} {r['psnr_db']:8.2f} "
                     f"{flip:>7s} {r['depth_max_rel_error']:13.2e}{mark}")
    if "visibility" in result:
        lines.append(json.dumps(result["visibility"], indent=2))
    return "\n".join(lines)

