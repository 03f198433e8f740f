"""The dataset's manifest as ``package`` writes it: points, mesh entry, provenance of the earlier steps, and the step report."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mrgrid.atomic import sha256_file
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
    manifest_file_refs,
    manifest_summary,
    utc_now,
)
from mrgrid.encodings import COLOUR_CODECS
from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.project import Project
from operators.package.options import STEP, VARIANT_SOURCES, PackageOptions
from operators.package.sources import Sources


def build_manifest(project: Project, settings, sources: Sources, options: PackageOptions, params: dict[str, float],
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
    from operators.simplify import step as simplify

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
    from operators.simplify import step as simplify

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


def remove_unlisted(out_dir: Path, manifest: Manifest) -> None:
    listed = {ref.path for _, _, ref in manifest_file_refs(manifest)}
    folder = out_dir / "points"
    for p in folder.glob("p*.*") if folder.is_dir() else []:
        if p.relative_to(out_dir).as_posix() not in listed:
            p.unlink()


def _chosen_quality(recs: dict[str, Any]) -> dict[str, Any]:
    """The qualities ``colour_psnr_db`` chose (per point and variant) and the PSNR they reached."""
    picks = [v for r in recs.values() for k, v in r["layout"].items() if k != "depth" and "quality" in v]
    if not picks:
        return {}
    qs = sorted(p["quality"] for p in picks if p["quality"] is not None)
    dbs = [p["psnr_db"] for p in picks if p["psnr_db"] is not None]
    return {"chosen_quality": {"min": qs[0] if qs else None, "median": qs[len(qs) // 2] if qs else None,
                               "max": qs[-1] if qs else None, "lossless": len(picks) - len(qs)},
            "psnr_db": {"min": min(dbs) if dbs else None, "mean": sum(dbs) / len(dbs) if dbs else None}}


def package_report(out_dir: Path, manifest: Manifest, sources: Sources, options: PackageOptions,
                   encoded: int, recs: dict[str, Any] | None = None) -> dict[str, Any]:
    """Sizes per point and per kind, missing points with reasons, encodings."""
    sizes = {"colour": 0, "depth": 0}
    seen = set()
    for _, role, ref in manifest_file_refs(manifest):
        if role in sizes and ref.path not in seen:
            seen.add(ref.path)
            sizes[role] += ref.bytes
    n = max(len(manifest.points), 1)
    s = manifest.face_size
    raw = 6 * s * s * 4
    return {
        "dataset": str(out_dir),
        "summary": manifest_summary(manifest),
        "points": len(manifest.points), "points_encoded_this_run": encoded,
        "missing_points": {f"{k}": v for k, v in sorted(sources.absent.items())},
        "colour": {"encoding": options.colour_encoding, "quality": options.quality,
                   "psnr_db_target": options.colour_psnr_db or None, **_chosen_quality(recs or {})},
        "depth": {"encoding": options.depth_encoding, "params": manifest.depth.params},
        "bytes": {"colour": sizes["colour"], "depth": sizes["depth"], "mesh": manifest.mesh.file.bytes if manifest.mesh else 0,
                  "per_point": (sizes["colour"] + sizes["depth"]) / n,
                  "uncompressed_8bit_rgbd_per_point": raw * len(options.variants),
                  "ratio_vs_uncompressed": raw * len(options.variants) * n / max(sizes["colour"] + sizes["depth"], 1)},
        "options": options_to_dict(options),
    }
