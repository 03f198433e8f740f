"""``run_package`` and ``package_status``: step ``package`` as ``mrgrid run``, the CLI and the add-on call it (see the package's docstring)."""

from __future__ import annotations

import logging
import time
from typing import Any

from mrgrid.atomic import clean_stale_temps, write_json
from mrgrid.dataset import (
    manifest_summary,
    read_manifest,
    utc_now,
    verify_files,
    write_manifest,
)
from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult, StepStatus
from operators.package.live import lighting_stale, package_lighting
from operators.package.manifest import build_manifest, package_report, remove_unlisted
from operators.package.options import STATE_FILE, STEP, PackageOptions
from operators.package.points import (
    check_face_size,
    encode_point,
    load_state,
    options_key,
    point_done,
    record_files,
)
from operators.package.sources import (
    Sources,
    depth_params,
    depth_range,
    open_sources,
    read_source_view,
)

log = logging.getLogger("mrgrid.package")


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
    state = load_state(out_dir / STATE_FILE)
    try:
        sources = open_sources(project, options)
    except InputError as exc:
        return StepStatus(False, f"inputs not ready: {exc}")
    want = {str(n): _source_digests(sources, n) for n in sources.present}
    have = {k: v.get("sources") for k, v in state.get("points", {}).items()}
    if want != have or state.get("options") != options_to_dict(options):
        return StepStatus(False, "the views or options changed since the dataset was packaged")
    if why := lighting_stale(project, project.path("online")):
        return StepStatus(False, why)
    return StepStatus(True, manifest_summary(m))


def _source_digests(sources: Sources, n: int) -> dict[str, str]:
    return {v: idx.points[n]["sha256"] for v, idx in sources.indexes.items()}


def run_package(project: Project, options: PackageOptions, progress: Progress) -> StepResult:
    """Encode every available point, then write the manifest (module docstring)."""
    options.validate()
    t0, started = time.monotonic(), utc_now()
    settings = project.load()
    sources = open_sources(project, options)
    check_face_size(options, sources.face_size)
    absent = "; ".join(f"p{n:05d}: {'; '.join(r)}" for n, r in sorted(sources.absent.items()))
    if sources.absent and not options.allow_missing:
        raise InputError(project.root, f"{len(sources.absent)} grid point(s) cannot be packaged: {absent} (re-run "
                         "the step that makes them, or pass --allow-missing to package the rest)")
    if sources.absent:
        log.warning("package: %d grid point(s) left out (--allow-missing): %s", len(sources.absent), absent)
    points = sources.present
    if not points:
        raise InputError(project.root, "no grid point has every variant's view; nothing to package")
    out_dir = project.path("online")
    clean_stale_temps(out_dir / "points")
    state = load_state(out_dir / STATE_FILE)
    cache = state.get("depth_range_cache", {})
    params = depth_params(options, *depth_range(sources, points, cache))
    key = options_key(options, params, sources.face_size)
    progress.set_total(len(points))
    recs: dict[str, Any] = dict(state.get("points", {})) if state.get("key") == key else {}
    recs = {k: v for k, v in recs.items() if int(k) in points}
    encoded = 0
    for n in points:
        digests = _source_digests(sources, n)
        if not point_done(out_dir, recs.get(str(n)), key, digests):
            views = {v: read_source_view(idx.path(n))[:2] for v, idx in sources.indexes.items()}
            files = encode_point(out_dir, n, views, options, params)
            recs[str(n)] = {"key": key, "sources": digests, "layout": files, "files": record_files(out_dir, files)}
            encoded += 1
            write_json(out_dir / STATE_FILE, {"key": key, "depth_range_cache": cache, "points": recs})
        progress.advance(note=f"p{n:05d}")
    manifest = build_manifest(project, settings, sources, options, params, recs, started, time.monotonic() - t0)
    write_manifest(manifest, out_dir)
    remove_unlisted(out_dir, manifest)
    package_lighting(project, out_dir, manifest)
    write_json(out_dir / STATE_FILE, {"key": key, "options": options_to_dict(options),
                                      "depth_range_cache": cache, "points": recs})
    report = package_report(out_dir, manifest, sources, options, encoded, recs)
    return StepResult(STEP, outputs=[out_dir / "manifest.json"], report=report)
