"""Reading and writing a dataset manifest: strict loading, the dict ↔ dataclass conversion,
``read_manifest`` / ``write_manifest`` and ``verify_files`` (the files it names, on disk).

``load_json`` reads strictly through ``mrgrid.jsonio``: the literals ``NaN``/``Infinity``
become ``NonFinite`` markers that validation reports by field, and a key repeated in
one object is an error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mrgrid.atomic import sha256_file, write_json
from mrgrid.dataset.model import (
    MANIFEST_FILE,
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
    manifest_path,
)
from mrgrid.dataset.schema import Issue, ManifestError, NonFinite
from mrgrid.dataset.validation import FORMAT_NAME, FORMAT_VERSION, file_refs, validate_manifest
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec
from mrgrid.jsonio import read_json


def load_json(path: str | Path) -> Any:
    """Parse a manifest file strictly (``mrgrid.jsonio``); NaN/Infinity become ``NonFinite``
    markers that validation reports by field."""
    return read_json(path, parse_constant=NonFinite)


# ------------------------------------------------------------------- to JSON
def _ref(r: FileRef) -> dict[str, Any]:
    return {"path": r.path, "sha256": r.sha256, "bytes": int(r.bytes)}


def _point(p: PointEntry) -> dict[str, Any]:
    d: dict[str, Any] = {"index": int(p.index), "ijk": [int(v) for v in p.ijk],
                         "position": [float(v) for v in p.position]}
    if p.depth is not None:
        d["depth"] = _ref(p.depth)
    d["variants"] = {}
    for name, files in p.variants.items():
        v = {"colour": _ref(files.colour)}
        if files.depth is not None:
            v["depth"] = _ref(files.depth)
        d["variants"][name] = v
    return d


def manifest_to_dict(m: Manifest) -> dict[str, Any]:
    """The JSON object of manifest ``m`` (points sorted by index)."""
    o = m.site.origin_wgs84
    d: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "created_utc": m.created_utc,
        "site": {"origin_wgs84": {"lat_deg": float(o.lat_deg), "lon_deg": float(o.lon_deg),
                                  "height_m": float(o.height_m)}, "frame": m.site.frame},
        "grid": m.grid.to_dict(),
        "face_size": int(m.face_size),
        "cube_layout": m.cube_layout,
        "colour": {"encoding": m.colour.encoding, "colour_space": m.colour.colour_space,
                   "params": dict(m.colour.params)},
        "depth": {"encoding": m.depth.encoding, "kind": m.depth.kind, "units": m.depth.units,
                  "params": {k: float(v) for k, v in m.depth.params.items()}},
        "views": {"variants": [{"name": v.name, "label": v.label} for v in m.views.variants],
                  "default": m.views.default},
        "points": [_point(p) for p in sorted(m.points, key=lambda p: p.index)],
        "missing_points": sorted(int(i) for i in m.missing_points),
    }
    if m.mesh is not None:
        d["mesh"] = {"file": _ref(m.mesh.file), "format": m.mesh.format, "axes": m.mesh.axes,
                     "triangles": int(m.mesh.triangles), "source": m.mesh.source}
    d["provenance"] = {
        "tool": m.provenance.tool, "tool_version": m.provenance.tool_version,
        "steps": [{"step": s.step, "options": s.options, "started_utc": s.started_utc,
                   "seconds": float(s.seconds)} for s in m.provenance.steps],
    }
    return d


# ----------------------------------------------------------------- from JSON
def _opt_ref(d: dict[str, Any], key: str) -> FileRef | None:
    return FileRef.from_dict(d[key]) if key in d else None


def _point_from(d: dict[str, Any]) -> PointEntry:
    variants = {name: VariantFiles(FileRef.from_dict(v["colour"]), _opt_ref(v, "depth"))
                for name, v in d["variants"].items()}
    return PointEntry(index=d["index"], ijk=tuple(d["ijk"]), position=tuple(float(x) for x in d["position"]),
                      variants=variants, depth=_opt_ref(d, "depth"))


def manifest_from_dict(d: dict[str, Any]) -> Manifest:
    """Build a ``Manifest`` from an already validated JSON object."""
    o = d["site"]["origin_wgs84"]
    mesh = d.get("mesh")
    prov = d["provenance"]
    return Manifest(
        site=Site(SiteOrigin(o["lat_deg"], o["lon_deg"], o["height_m"]), d["site"]["frame"]),
        grid=GridSpec.from_dict(d["grid"]),
        face_size=d["face_size"],
        colour=ColourEncoding(encoding=d["colour"]["encoding"], colour_space=d["colour"]["colour_space"],
                              params=dict(d["colour"]["params"])),
        depth=DepthEncoding(encoding=d["depth"]["encoding"], params=dict(d["depth"]["params"])),
        views=Views(tuple(ViewVariant(v["name"], v["label"]) for v in d["views"]["variants"]),
                    d["views"]["default"]),
        points=tuple(_point_from(p) for p in d["points"]),
        missing_points=tuple(d["missing_points"]),
        mesh=None if mesh is None else Mesh(FileRef.from_dict(mesh["file"]), mesh["triangles"],
                                            mesh["source"], mesh["format"], mesh["axes"]),
        provenance=Provenance(prov["tool"], prov["tool_version"], tuple(
            StepRecord(s["step"], s["options"], s["started_utc"], s["seconds"]) for s in prov["steps"])),
        created_utc=d["created_utc"],
        cube_layout=d["cube_layout"],
        version=d["version"],
    )


def parse_manifest(obj: Any, source: str = "<manifest>") -> Manifest:
    """Validate ``obj`` and build the manifest; raises ``ManifestError`` listing every issue."""
    if issues := validate_manifest(obj, source):
        raise ManifestError(issues)
    return manifest_from_dict(obj)


def manifest_file_refs(m: Manifest) -> list[tuple[str, str, FileRef]]:
    """(field, role, FileRef) of every file ``m`` names; role ∈ colour, depth, mesh."""
    return [(f, r, FileRef.from_dict(d)) for f, r, d in file_refs(manifest_to_dict(m))]


def read_manifest(path: str | Path) -> Manifest:
    """Read and validate a manifest (file or dataset folder); raises ``InputError``."""
    p = manifest_path(path)
    return parse_manifest(load_json(p), source=str(p))


def write_manifest(manifest: Manifest, dataset_dir: str | Path, verify: bool = True) -> Path:
    """Validate, then write ``dataset_dir/manifest.json`` atomically (nothing on error).

    ``verify`` also checks that every named file exists with its recorded size."""
    target = Path(dataset_dir) / MANIFEST_FILE
    obj = manifest_to_dict(manifest)
    issues = validate_manifest(obj, str(target))
    if not issues and verify:
        issues = verify_files(manifest, dataset_dir, checksums=False)
    if issues:
        raise ManifestError(issues)
    return write_json(target, obj)


def verify_files(manifest: Manifest, dataset_dir: str | Path, checksums: bool = True,
                 images: bool = True, decode: bool = False) -> list[Issue]:
    """Every problem with the files ``manifest`` names under ``dataset_dir``; [] when all fine.

    Checks existence, staying inside the folder (symbolic links), size, the SHA-256 when
    ``checksums``, when ``images`` that point images are S × 6S (S = face_size), and when
    ``decode`` that every point image decodes whole in its encoding (a truncated file, or
    8-bit depth where 16 bits are declared, passes the header checks but not this one).
    """
    root = Path(dataset_dir)
    source = str(root / "manifest.json")
    want = (manifest.face_size, 6 * manifest.face_size)
    seen: dict[str, str | None] = {}
    issues = []
    for where, role, ref in manifest_file_refs(manifest):
        if ref.path not in seen:
            seen[ref.path] = file_problem(root, ref, checksums, want if images and role != "mesh" else None)
            if decode and not seen[ref.path] and role in ("colour", "depth"):
                seen[ref.path] = _decode_problem(root / ref.path, role, manifest)
        if seen[ref.path]:
            issues.append(Issue(source, where, f"{ref.path}: {seen[ref.path]}"))
    return issues


def _decode_problem(path: Path, role: str, manifest: Manifest) -> str | None:
    from mrgrid.pointfiles import read_colour, read_depth_codes

    try:
        if role == "colour":
            read_colour(path, manifest.colour.encoding)
        else:
            read_depth_codes(path, manifest.depth.encoding)
    except InputError as exc:
        return exc.message
    except (OSError, ValueError, SyntaxError) as exc:  # a decoder's own complaint about a broken file
        return f"does not decode: {type(exc).__name__}: {exc}"
    return None


def file_problem(root: Path, ref: FileRef, checksums: bool, size_px: tuple[int, int] | None = None) -> str | None:
    """What is wrong with the dataset file ``ref`` under ``root`` (missing, a link out, its size, with
    ``checksums`` its SHA-256, with ``size_px`` its image size); None when nothing is."""
    from mrgrid.images import image_size

    p = root / ref.path
    if not p.exists():
        return "file missing"
    if not p.is_file():
        return "not a regular file"
    if not p.resolve().is_relative_to(root.resolve()):
        return "resolves outside the dataset folder (symbolic link)"
    if (n := p.stat().st_size) != ref.bytes:
        return f"size {n} bytes but the manifest says {ref.bytes} (truncated or replaced)"
    if checksums and sha256_file(p) != ref.sha256:
        return "SHA-256 differs from the manifest's (file corrupt or replaced)"
    if size_px is not None:
        try:
            got = image_size(p)
        except InputError as exc:
            return exc.message
        if got != size_px:
            return f"image is {got[0]}×{got[1]}, expected {size_px[0]}×{size_px[1]} (face_size {size_px[0]})"
    return None
