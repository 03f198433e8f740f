"""Step ``package`` (paper §5, §7.3, §7.5): the compact online dataset from the baked views.

Reads ``mr_views/`` (bake) and ``real_views/`` (resample) — ``mrgrid.views``: one EXR
cube strip per grid point, linear colour + radial float depth — and ``online/mesh.glb``
(simplify); writes the dataset (docs/dataset-format.md, docs/online-dataset.md) into
``online/``::

    online/manifest.json                 encodings, grid, points, checksums, provenance
    online/points/p00004.mr.colour.webp  8-bit sRGB colour per point and variant
    online/points/p00004.depth.png       16-bit depth shared by the variants …
    online/points/p00004.real.depth.png  … or the variant's own where it differs
    online/package.json                  resume state: per point its sources and outputs

Points missing from a source folder (not recorded in ``views.json``, file absent, or
file differing from the recorded digest = corrupt or replaced) are, with
``missing = list`` (default), left out and listed in ``missing_points`` with the reason
in the report; with ``missing = refuse`` the step stops and names every one. A view file
that matches its digest but cannot be read stops the step naming the file (the producer
wrote garbage; re-run it). Mip levels are not stored: a viewer generates them at load
(``glGenerateMipmap``, cheap, and sRGB-correct for SRGB8 textures); depth has none
(nearest sampling). A re-run encodes only points whose sources or options changed.
"""

from __future__ import annotations

import enum
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.atomic import clean_stale_temps, sha256_file, write_json
from mrgrid.conventions import cube_to_strip
from mrgrid.dataset import (
    ColourEncoding,
    DepthEncoding,
    FileRef,
    Manifest,
    Mesh,
    PointEntry,
    Provenance,
    Site,
    SiteOrigin,
    StepRecord,
    VariantFiles,
    Views,
    ViewVariant,
    read_manifest,
    utc_now,
    verify_files,
    write_manifest,
)
from mrgrid.encodings import COLOUR_CODECS, DEPTH_CODECS, WEBP_MAX_SIDE
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json
from mrgrid.options import options_to_dict
from mrgrid.pointfiles import write_colour, write_depth
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from mrgrid.views import INDEX_FILE, ViewIndex, read_view

STEP = "package"
STATE_FILE = "package.json"
#: Source folder role of each variant, and its label in the viewer.
VARIANT_SOURCES = {"mr": ("mr_views", "Mixed reality"), "real": ("real_views", "Real only")}


class ColourChoice(enum.StrEnum):
    """Online colour encodings (``mrgrid.encodings``)."""

    WEBP = "webp-srgb8"
    """8-bit sRGB WebP, lossy at ``colour_quality`` or lossless."""
    PNG = "png-srgb8"
    """8-bit sRGB PNG, lossless."""


class DepthChoice(enum.StrEnum):
    """Online depth encodings (``mrgrid.encodings``)."""

    INVERSE16 = "png16-inverse"
    """16-bit PNG of near/d: precision where the visibility test needs it."""
    LINEAR16 = "png16-linear"
    """16-bit PNG linear in d between near and far."""
    LINEAR8 = "png8-linear"
    """8-bit PNG linear in d (the paper's 8-bit depth)."""


class MissingPolicy(enum.StrEnum):
    """What to do with grid points a source folder lacks."""

    LIST = "list"
    """Package the rest; list the absent ones in missing_points (viewers blend the others)."""
    REFUSE = "refuse"
    """Stop, naming every absent point and why."""


@dataclass(kw_only=True)
class PackageOptions:
    """Options of ``mrgrid package``."""

    colour_encoding: ColourChoice = ColourChoice.WEBP
    """Colour files: webp-srgb8 (lossy at colour_quality, or lossless) or png-srgb8 (lossless)."""
    colour_quality: int = 90
    """WebP quality 0 … 100 of lossy colour (docs/online-dataset.md has the measured PSNR)."""
    lossless: bool = False
    """Lossless WebP colour instead (exact 8-bit sRGB codes, about 3× larger)."""
    depth_encoding: DepthChoice = DepthChoice.INVERSE16
    """Depth files: png16-inverse, png16-linear, or png8-linear (the paper's 8 bits)."""
    near_m: float | None = None
    """Depth near_m; None = 0.9 × the smallest depth in the views (inverse precision is best there)."""
    far_m: float | None = None
    """Depth far_m of the linear encodings; None = 1.1 × the largest finite depth in the views."""
    variants: tuple[str, ...] = ("mr", "real")
    """Variants to package, from mr_views/ (mr) and real_views/ (real); the first is the default view."""
    missing: MissingPolicy = MissingPolicy.LIST
    """Points a source lacks: list them in missing_points, or refuse to package."""
    mesh: bool = True
    """Include online/mesh.glb (made by ``mrgrid simplify``); off = a dataset without geometry."""

    def validate(self) -> None:
        """Raise InputError naming the option when a value is out of range."""
        checks = [
            ("colour_quality", 0 <= self.colour_quality <= 100, "expected 0 … 100"),
            ("near_m", self.near_m is None or self.near_m > 0, "expected > 0 metres"),
            ("far_m", self.far_m is None or self.far_m > (self.near_m or 0), "expected > near_m"),
            ("variants", bool(self.variants) and len(set(self.variants)) == len(self.variants)
             and set(self.variants) <= set(VARIANT_SOURCES), f"expected distinct names from {sorted(VARIANT_SOURCES)}"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"{what}, got {getattr(self, name)!r}", f"{STEP} option {name}")

    @property
    def quality(self) -> int | None:
        """The WebP quality actually used (None for PNG or lossless)."""
        lossy = self.colour_encoding == ColourChoice.WEBP and not self.lossless
        return self.colour_quality if lossy else None


# --------------------------------------------------------------------------- sources
@dataclass
class Sources:
    """The views folders of the requested variants, and which points each can give."""

    grid: GridSpec
    """The project's grid."""
    face_size: int
    """Cube face size S shared by every source."""
    indexes: dict[str, ViewIndex]
    """views.json of each variant."""
    absent: dict[int, list[str]]
    """Grid points at least one variant lacks, with the reasons."""

    @property
    def present(self) -> list[int]:
        return [n for n in range(self.grid.n_points) if n not in self.absent]


def open_sources(project: Project, options: PackageOptions) -> Sources:
    """Open every variant's views folder; InputError naming the folder when one is unusable."""
    grid = project.load().grid
    indexes, sizes = {}, {}
    for v in options.variants:
        folder = project.path(VARIANT_SOURCES[v][0])
        f = folder / INDEX_FILE
        if not f.is_file():
            raise InputError(folder, f"no {INDEX_FILE}: run the step that makes {folder.name}/ first "
                                     f"(or leave the '{v}' variant out with --variants)")
        sizes[v] = read_json(f).get("face_size")
        if not isinstance(sizes[v], int) or sizes[v] < 1:
            raise InputError(f, f"expected a face size ≥ 1, got {sizes[v]!r}", "face_size")
        indexes[v] = ViewIndex.open(folder, v, grid, sizes[v])
    if len(set(sizes.values())) > 1:
        raise InputError(project.root, f"the views folders have different face sizes {sizes}")
    absent: dict[int, list[str]] = {}
    for v, idx in indexes.items():
        for n in range(grid.n_points):
            if (why := _absent_reason(idx, n)) is not None:
                absent.setdefault(n, []).append(f"{v}: {why}")
    return Sources(grid, next(iter(sizes.values())), indexes, absent)


def _absent_reason(idx: ViewIndex, n: int) -> str | None:
    rec, p = idx.points.get(n), idx.path(n)
    rel = f"{idx.folder.name}/{p.name}"
    if rec is None:
        return f"{rel} not recorded in {INDEX_FILE} (not made yet)"
    if not p.is_file():
        return f"{rel} recorded but the file is missing"
    if p.stat().st_size != rec.get("bytes") or sha256_file(p) != rec.get("sha256"):
        return f"{rel} differs from the digest in {INDEX_FILE} (corrupt or replaced)"
    return None


def depth_range(sources: Sources, points: list[int], cache: dict[str, Any]) -> tuple[float, float]:
    """(smallest, largest finite) depth over the points' views; ``cache`` keyed by file digest."""
    lo, hi = np.inf, 0.0
    for n in points:
        for idx in sources.indexes.values():
            key = idx.points[n]["sha256"]
            if key not in cache:
                _, d, _ = _read(idx.path(n))
                fin = d[np.isfinite(d)]
                cache[key] = [float(fin.min()), float(fin.max())] if fin.size else [np.inf, 0.0]
            lo, hi = min(lo, cache[key][0]), max(hi, cache[key][1])
    if not np.isfinite(lo):
        lo, hi = 1.0, 2.0  # all sky: any parameters decode sky
    return lo, hi


def depth_params(options: PackageOptions, lo: float, hi: float) -> dict[str, float]:
    """The manifest's depth.params from the options or the measured depth range."""
    near = options.near_m if options.near_m is not None else _round_down(0.9 * lo)
    if options.depth_encoding == "png16-inverse":
        return {"near_m": near}
    far = options.far_m if options.far_m is not None else _round_up(1.1 * hi)
    return {"near_m": near, "far_m": max(far, near * 1.001)}


def _round_down(x: float) -> float:
    e = 10.0 ** np.floor(np.log10(x) - 1)
    return float(max(np.floor(x / e) * e, e))


def _round_up(x: float) -> float:
    e = 10.0 ** np.floor(np.log10(x) - 1)
    return float(np.ceil(x / e) * e)


def _read(path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    try:
        return read_view(path)
    except InputError:
        raise
    except Exception as exc:  # a library error on a file that matched its digest
        raise InputError(path, f"cannot read the view ({type(exc).__name__}: {exc})") from None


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
        files[v] = {"colour": colour_rel, "depth": own}
    return files


def _check_face_size(options: PackageOptions, face_size: int) -> None:
    if options.colour_encoding == "webp-srgb8" and 6 * face_size > WEBP_MAX_SIDE:
        raise InputError(None, f"webp-srgb8 stores faces up to {WEBP_MAX_SIDE // 6} texels, the views have "
                               f"{face_size}; use --colour-encoding png-srgb8", f"{STEP} option colour_encoding")


# --------------------------------------------------------------------------- state
def _options_key(options: PackageOptions, params: dict[str, float], face_size: int) -> str:
    d = {**options_to_dict(options), "params": params, "face_size": face_size}
    d.pop("missing")
    d.pop("mesh")
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _load_state(path: Path) -> dict[str, Any]:
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
        return state if isinstance(state, dict) else {}
    except (OSError, json.JSONDecodeError):
        return {}


def _point_done(out_dir: Path, rec: dict[str, Any] | None, key: str, sources: dict[str, str]) -> bool:
    """True when the point's files were made from ``sources`` with ``key`` and are intact."""
    if not rec or rec.get("key") != key or rec.get("sources") != sources:
        return False
    files = rec.get("files", {})
    return bool(files) and all((out_dir / p).is_file() and sha256_file(out_dir / p) == h for p, h in files.items())


def _rec_files(out_dir: Path, files: dict[str, Any]) -> dict[str, str]:
    """{relative path: SHA-256} of a point's written files."""
    paths = [files["depth"]]
    for k, v in files.items():
        if k != "depth":
            paths += [v["colour"]] + ([v["depth"]] if v["depth"] else [])
    return {p: sha256_file(out_dir / p) for p in paths}


# --------------------------------------------------------------------------- the step
def package_status(project: Project, options: PackageOptions) -> StepStatus:
    """Complete when online/manifest.json validates, its files match, and it was made from
    the current views with the current options."""
    out_dir = project.path("online")
    try:
        m = read_manifest(out_dir)
    except InputError as exc:
        return StepStatus(False, f"no valid online/manifest.json ({exc.message})")
    if verify_files(m, out_dir, checksums=False):
        return StepStatus(False, "online/ files differ from the manifest")
    state = _load_state(out_dir / STATE_FILE)
    try:
        sources = open_sources(project, options)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    want = {str(n): _source_digests(sources, n) for n in sources.present}
    have = {k: v.get("sources") for k, v in state.get("points", {}).items()}
    if want != have or state.get("options") != options_to_dict(options):
        return StepStatus(False, "the views or options changed since the dataset was packaged")
    return StepStatus(True, m.summary())


def _source_digests(sources: Sources, n: int) -> dict[str, str]:
    return {v: idx.points[n]["sha256"] for v, idx in sources.indexes.items()}


def run_package(project: Project, options: PackageOptions, progress: Progress) -> StepResult:
    """Encode every available point, then write the manifest (module docstring)."""
    options.validate()
    t0, started = time.monotonic(), utc_now()
    settings = project.load()
    sources = open_sources(project, options)
    _check_face_size(options, sources.face_size)
    if sources.absent and options.missing == MissingPolicy.REFUSE:
        lines = [f"p{n:05d}: {'; '.join(r)}" for n, r in sorted(sources.absent.items())]
        raise InputError(project.root, f"{len(lines)} grid point(s) cannot be packaged (--missing refuse):\n  "
                         + "\n  ".join(lines))
    points = sources.present
    if not points:
        raise InputError(project.root, "no grid point has every variant's view; nothing to package")
    out_dir = project.path("online")
    clean_stale_temps(out_dir / "points")
    state = _load_state(out_dir / STATE_FILE)
    cache = state.get("depth_range_cache", {})
    params = depth_params(options, *depth_range(sources, points, cache))
    key = _options_key(options, params, sources.face_size)
    progress.set_total(len(points))
    recs: dict[str, Any] = dict(state.get("points", {})) if state.get("key") == key else {}
    recs = {k: v for k, v in recs.items() if int(k) in points}
    encoded = 0
    for n in points:
        digests = _source_digests(sources, n)
        if not _point_done(out_dir, recs.get(str(n)), key, digests):
            views = {v: _read(idx.path(n))[:2] for v, idx in sources.indexes.items()}
            files = encode_point(out_dir, n, views, options, params)
            recs[str(n)] = {"key": key, "sources": digests, "layout": files, "files": _rec_files(out_dir, files)}
            encoded += 1
            write_json(out_dir / STATE_FILE, {"key": key, "depth_range_cache": cache, "points": recs})
        progress.advance(note=f"p{n:05d}")
    manifest = _manifest(project, settings, sources, options, params, recs, started, time.monotonic() - t0)
    write_manifest(manifest, out_dir)
    _remove_unlisted(out_dir, manifest)
    write_json(out_dir / STATE_FILE, {"key": key, "options": options_to_dict(options),
                                      "depth_range_cache": cache, "points": recs})
    report = package_report(out_dir, manifest, sources, options, encoded)
    return StepResult(STEP, outputs=[out_dir / "manifest.json"], report=report)


def _manifest(project: Project, settings, sources: Sources, options: PackageOptions, params: dict[str, float],
              recs: dict[str, Any], started: str, seconds: float) -> Manifest:
    out_dir = project.path("online")
    points = []
    for n in sources.present:
        layout = recs[str(n)]["layout"]
        variants = {v: VariantFiles(FileRef.of(out_dir, layout[v]["colour"]),
                                    FileRef.of(out_dir, layout[v]["depth"]) if layout[v]["depth"] else None)
                    for v in options.variants}
        points.append(PointEntry(n, sources.grid.ijk(n), tuple(float(x) for x in sources.grid.position(n)),
                                 variants, FileRef.of(out_dir, layout["depth"])))
    site = settings.site
    return Manifest(
        site=Site(SiteOrigin(site.lat_deg, site.lon_deg, site.height_m)), grid=sources.grid,
        face_size=sources.face_size,
        colour=ColourEncoding(encoding=str(options.colour_encoding),
                              colour_space=COLOUR_CODECS[options.colour_encoding].colour_space),
        depth=DepthEncoding(encoding=str(options.depth_encoding), params=params),
        views=Views(tuple(ViewVariant(v, VARIANT_SOURCES[v][1]) for v in options.variants), options.variants[0]),
        points=tuple(points), missing_points=tuple(sorted(sources.absent)),
        mesh=_mesh_entry(project, options),
        provenance=Provenance(steps=(*_earlier_steps(project), StepRecord(STEP, options_to_dict(options), started, seconds))),
    )


def _mesh_entry(project: Project, options: PackageOptions) -> Mesh | None:
    from . import simplify

    if not options.mesh:
        return None
    path = project.path("online", simplify.MESH_FILE)
    state = simplify.read_state(project)
    if not path.is_file() or state is None or state.get("mesh_sha256") != sha256_file(path):
        raise InputError(path, "missing or not made by `mrgrid simplify` (run it first, or pass --no-mesh "
                               "for a dataset without geometry)")
    return Mesh(FileRef.of(project.path("online"), simplify.MESH_FILE), int(state["triangles"]["simplified"]),
                state.get("source", "simplify"))


def _earlier_steps(project: Project) -> list[StepRecord]:
    """Records of the steps whose outputs went in: their reports (simplify: its state file)."""
    from . import simplify

    out = []
    for step in ("resample", "bake", "simplify"):
        try:
            rep = json.loads(project.report_path(step).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            rep = simplify.read_state(project) if step == "simplify" else None
        if not isinstance(rep, dict):
            continue
        opts = rep.get("options") if isinstance(rep.get("options"), dict) else {}
        secs = rep.get("seconds")
        out.append(StepRecord(step, opts, utc_now(), float(secs) if isinstance(secs, (int, float)) and secs >= 0 else 0.0))
    return out


def _remove_unlisted(out_dir: Path, manifest: Manifest) -> None:
    listed = {ref.path for _, _, ref in manifest.file_refs()}
    folder = out_dir / "points"
    for p in folder.glob("p*.*") if folder.is_dir() else []:
        if p.relative_to(out_dir).as_posix() not in listed:
            p.unlink()


def package_report(out_dir: Path, manifest: Manifest, sources: Sources, options: PackageOptions,
                   encoded: int) -> dict[str, Any]:
    """Sizes per point and per kind, missing points with reasons, encodings."""
    sizes = {"colour": 0, "depth": 0}
    seen = set()
    for _, role, ref in manifest.file_refs():
        if role in sizes and ref.path not in seen:
            seen.add(ref.path)
            sizes[role] += ref.bytes
    n = max(len(manifest.points), 1)
    s = manifest.face_size
    raw = 6 * s * s * 4
    return {
        "dataset": str(out_dir),
        "summary": manifest.summary(),
        "points": len(manifest.points), "points_encoded_this_run": encoded,
        "missing_points": {f"{k}": v for k, v in sorted(sources.absent.items())},
        "colour": {"encoding": options.colour_encoding, "quality": options.quality},
        "depth": {"encoding": options.depth_encoding, "params": manifest.depth.params},
        "bytes": {"colour": sizes["colour"], "depth": sizes["depth"], "mesh": manifest.mesh.file.bytes if manifest.mesh else 0,
                  "per_point": (sizes["colour"] + sizes["depth"]) / n,
                  "uncompressed_8bit_rgbd_per_point": raw * len(options.variants),
                  "ratio_vs_uncompressed": raw * len(options.variants) * n / max(sizes["colour"] + sizes["depth"], 1)},
        "options": options_to_dict(options),
    }
