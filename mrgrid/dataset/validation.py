"""Validation of a dataset manifest: the JSON Schema plus the checks a schema cannot express.

Order: (1) ``format`` and ``version`` (an unknown major version stops here), (2) NaN /
Infinity anywhere (JSON has neither; stops here), (3) the schema
``mrgrid/schema/dataset-1.schema.json``, (4) when the structure is sound, the semantic
checks: the grid, the point coverage, ijk/position, variants, encodings (known, named by
a version that has them: webp-log12 and webp-log16 need 1.1) and their parameters, safe
relative paths and file suffixes. Versions 1.0 and 1.1 are checked strictly (an unknown field is an
error); a newer 1.x minor with the schema relaxed (unknown fields ignored). Every problem is an ``Issue`` naming the manifest file
and a dotted field path (``grid.spacing``, ``points[3].variants.mr.colour.path``).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from datetime import datetime
from typing import Any

from mrgrid import __version__
from mrgrid.dataset.schema import Issue, NonFinite, field_name, path_problem, schema_issues, show
from mrgrid.encodings import COLOUR_CODECS, DEPTH_CODECS, depth_param_problems
from mrgrid.errors import InputError
from mrgrid.grid import GridSpec

FORMAT_NAME = "mrgrid-dataset"
FORMAT_VERSION = "1.1"
"""Version the writer records; readers accept every 1.x (1.0 and 1.1 strictly, newer minors relaxed)."""


# ------------------------------------------------------------------ entry point
def validate_manifest(obj: Any, source: str = "<manifest>", strict: bool = False) -> list[Issue]:
    """Every problem of manifest ``obj`` (parsed JSON); ``strict`` raises on the first."""
    issues = _check_version(obj, source)
    if not issues:
        issues = _check_finite(obj, source, ())
    if not issues:
        issues = schema_issues(obj, source, relaxed=_minor(obj["version"]) > _minor(FORMAT_VERSION))
    if not issues:
        issues = _semantic_issues(obj, source)
    if strict and issues:
        raise issues[0].to_error()
    return issues


def _check_version(obj: Any, source: str) -> list[Issue]:
    if not isinstance(obj, dict):
        return [Issue(source, None, f"expected a JSON object at the top level, got {show(obj)}")]
    fmt, ver = obj.get("format"), obj.get("version")
    if fmt != FORMAT_NAME:
        what = "missing field" if "format" not in obj else f"got {show(fmt)}"
        return [Issue(source, "format", f"{what}; expected {FORMAT_NAME!r} (an mrgrid dataset manifest)")]
    if "version" not in obj:
        return [Issue(source, "version", f"missing field; expected 'MAJOR.MINOR' like {FORMAT_VERSION!r}")]
    if not isinstance(ver, str) or not re.fullmatch(r"[0-9]+\.[0-9]+", ver):
        return [Issue(source, "version", f"expected 'MAJOR.MINOR' like {FORMAT_VERSION!r}, got {show(ver)}")]
    if ver.split(".")[0] != FORMAT_VERSION.split(".")[0]:
        return [Issue(source, "version", f"unsupported format version {ver!r}: mrgrid {__version__} "
                                         f"reads {FORMAT_VERSION.split('.')[0]}.x")]
    return []


def _minor(version: str) -> int:
    return int(version.split(".")[1])


def _check_finite(v: Any, source: str, path: tuple) -> list[Issue]:
    bad = isinstance(v, NonFinite) or (isinstance(v, float) and not math.isfinite(v))
    if bad:
        return [Issue(source, field_name(path), f"expected a finite number, got {show(v)} (JSON has no NaN/Infinity)")]
    if isinstance(v, list):
        if any(isinstance(x, NonFinite) or (isinstance(x, float) and not math.isfinite(x)) for x in v):
            return [Issue(source, field_name(path), f"expected finite numbers, got {show(v)}")]
        return [i for n, x in enumerate(v) for i in _check_finite(x, source, (*path, n))]
    if isinstance(v, dict):
        return [i for k, x in v.items() for i in _check_finite(x, source, (*path, k))]
    return []


# -------------------------------------------------------------------- semantics
def _semantic_issues(obj: dict, source: str) -> list[Issue]:
    try:
        grid = GridSpec.from_dict(obj["grid"], source=source)
    except InputError as exc:
        return [Issue(source, exc.field, exc.message)]
    issues = _coverage_issues(obj, grid, source)
    issues += _point_issues(obj, grid, source)
    issues += _encoding_issues(obj, source)
    issues += _file_issues(obj, source)
    issues += _time_issues(obj, source)
    return issues


def _coverage_issues(obj: dict, grid: GridSpec, source: str) -> list[Issue]:
    n = grid.n_points
    indices = [p["index"] for p in obj["points"]]
    missing = list(obj["missing_points"])
    out = []
    for name, idx in (("points", indices), ("missing_points", missing)):
        if bad := sorted({i for i in idx if i >= n}):
            out.append(Issue(source, name, f"index {_few(bad)} outside the grid's 0..{n - 1}"))
    if dup := sorted(i for i, c in Counter(indices).items() if c > 1):
        out.append(Issue(source, "points", f"index {_few(dup)} listed more than once"))
    if both := sorted(set(indices) & set(missing)):
        out.append(Issue(source, "missing_points", f"index {_few(both)} also in points"))
    if absent := sorted(set(range(n)) - set(indices) - set(missing)):
        out.append(Issue(source, "points", f"grid has {n} points; index {_few(absent)} neither in "
                                           "points nor in missing_points"))
    return out


def _few(values: list[int]) -> str:
    return ", ".join(map(str, values[:8])) + (f" … ({len(values)} in all)" if len(values) > 8 else "")


def _point_issues(obj: dict, grid: GridSpec, source: str) -> list[Issue]:
    names = [v["name"] for v in obj["views"]["variants"]]
    out = []
    if dup := sorted(n for n, c in Counter(names).items() if c > 1):
        out.append(Issue(source, "views.variants", f"variant {', '.join(dup)} declared more than once"))
    if obj["views"]["default"] not in names:
        out.append(Issue(source, "views.default", f"{show(obj['views']['default'])} is not a declared variant"))
    for n, pt in enumerate(obj["points"]):
        out += _one_point(pt, f"points[{n}]", grid, set(names), source)
    return out


def _one_point(pt: dict, where: str, grid: GridSpec, names: set[str], source: str) -> list[Issue]:
    out = []
    if pt["index"] < grid.n_points:
        ijk, pos = list(grid.ijk(pt["index"])), grid.position(pt["index"])
        if list(pt["ijk"]) != ijk:
            out.append(Issue(source, f"{where}.ijk", f"expected {ijk} for index {pt['index']}, got {pt['ijk']}"))
        if max(abs(a - b) for a, b in zip(pt["position"], pos, strict=True)) > 1e-6 * max(1.0, abs(pos).max()):
            out.append(Issue(source, f"{where}.position",
                             f"expected {show(pos.tolist())} for index {pt['index']}, got {show(pt['position'])}"))
    have = set(pt["variants"])
    for v in sorted(names - have):
        out.append(Issue(source, f"{where}.variants.{v}", "missing variant (declared in views.variants)"))
    for v in sorted(have - names):
        out.append(Issue(source, f"{where}.variants.{v}", "variant not declared in views.variants"))
    for v in sorted(have & names):
        if "depth" not in pt["variants"][v] and "depth" not in pt:
            out.append(Issue(source, f"{where}.variants.{v}.depth", f"missing (and no shared {where}.depth)"))
    return out


def _encoding_issues(obj: dict, source: str) -> list[Issue]:
    out = []
    for key, codecs in (("colour", COLOUR_CODECS), ("depth", DEPTH_CODECS)):
        enc = obj[key]["encoding"]
        if enc not in codecs:
            out.append(Issue(source, f"{key}.encoding", f"unknown encoding {show(enc)}; this reader knows "
                                                       + ", ".join(codecs)))
    if not out:
        c = COLOUR_CODECS[obj["colour"]["encoding"]]
        if obj["colour"]["colour_space"] != c.colour_space:
            out.append(Issue(source, "colour.colour_space", f"{c.name} is {c.colour_space!r}"))
        for k, msg in depth_param_problems(obj["depth"]["encoding"], obj["depth"]["params"]):
            out.append(Issue(source, f"depth.params.{k}", msg))
        d = DEPTH_CODECS[obj["depth"]["encoding"]]
        if _minor(obj["version"]) < _minor(d.since):
            out.append(Issue(source, "depth.encoding", f"{d.name} is a format {d.since} encoding; a version "
                                                       f"{obj['version']} manifest may not use it (write {d.since!r})"))
    return out


def file_refs(obj: dict) -> list[tuple[str, str, dict]]:
    """(field, role, FileRef dict) of every file a manifest names; role ∈ colour, depth, mesh."""
    refs = []
    for n, pt in enumerate(obj["points"]):
        if "depth" in pt:
            refs.append((f"points[{n}].depth", "depth", pt["depth"]))
        for v, files in pt["variants"].items():
            refs += [(f"points[{n}].variants.{v}.{r}", r, files[r]) for r in ("colour", "depth") if r in files]
    if "mesh" in obj:
        refs.append(("mesh.file", "mesh", obj["mesh"]["file"]))
    return refs


def _file_issues(obj: dict, source: str) -> list[Issue]:
    suffix = {"colour": COLOUR_CODECS.get(obj["colour"]["encoding"]),
              "depth": DEPTH_CODECS.get(obj["depth"]["encoding"])}
    out, seen = [], {}
    for where, role, ref in file_refs(obj):
        p = ref["path"]
        if problem := path_problem(p):
            out.append(Issue(source, f"{where}.path", problem))
            continue
        want = ".glb" if role == "mesh" else (suffix[role].extension if suffix[role] else None)
        if want and not p.lower().endswith(want):
            out.append(Issue(source, f"{where}.path", f"expected a {want} file for {role}, got {p!r}"))
        if p == "manifest.json":
            out.append(Issue(source, f"{where}.path", "a data file cannot be the manifest itself"))
        if p in seen and (seen[p][1]["sha256"], seen[p][1]["bytes"]) != (ref["sha256"], ref["bytes"]):
            out.append(Issue(source, f"{where}.path", f"{p!r} also listed at {seen[p][0]} with another size/sha256"))
        seen.setdefault(p, (where, ref))
    return out


def _time_issues(obj: dict, source: str) -> list[Issue]:
    stamps = [("created_utc", obj["created_utc"])]
    stamps += [(f"provenance.steps[{n}].started_utc", s["started_utc"]) for n, s in enumerate(obj["provenance"]["steps"])]
    out = []
    for where, text in stamps:
        try:
            datetime.fromisoformat(text.replace("Z", "+00:00"))
        except ValueError:
            out.append(Issue(source, where, f"not a valid date/time: {text!r}"))
    return out
