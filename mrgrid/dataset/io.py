"""JSON form of a dataset manifest: strict loading and the dict ↔ dataclass conversion.

``load_json`` reads strictly through ``mrgrid.jsonio``: the literals ``NaN``/``Infinity``
become ``NonFinite`` markers that validation reports by field, and a key repeated in
one object is an error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .dataset import (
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
)
from .dataset_schema import NonFinite
from .dataset_validation import FORMAT_NAME, FORMAT_VERSION
from .grid import GridSpec
from .jsonio import read_json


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
