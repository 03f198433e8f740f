"""``mrgrid farm bake``: the bake sharded over a Dask distributed cluster (docs/farm.md).

The coordinator (this module, in the ``mrgrid farm bake`` process) plans the bake as the
single-process step does (``operators.bake.plan_bake``: only points missing, invalid or
stale), cuts the points to do into chunks and submits one Dask task per chunk. A task
(``bake_chunk``, on a worker) runs ``operators/bake/blender/farm_worker.py`` in its own process (the
bpy module through a Python, or a Blender binary) which bakes the chunk into a fresh
staging folder ``mr_views/.farm/<task>-<uuid>/`` with a private index. The coordinator
then, for each point, checks the staged file against the digest the worker recorded and
that it was baked from the current real view, moves it into ``mr_views/`` (atomic
rename) and records it in ``mr_views/views.json`` under the index lock. Only the
coordinator writes the project's manifest, and each point at most once per run: a
retried or duplicated task lands in its own staging folder and can never tear or
double-record a point.

Faults: a worker that dies mid-task makes Dask run the task elsewhere (at most
``allowed_failures`` worker deaths per task), a bake that exits non-zero is retried
``retries`` times; then the chunk is reported failed with its log
(``logs/farm/<task>-*.log``). A killed coordinator loses nothing recorded: running the
same command again bakes only what is missing. Dask is imported inside the functions.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrgrid.atomic import sha256_file, write_json
from mrgrid.errors import InputError
from mrgrid.options import options_to_dict
from mrgrid.point_ranges import format_points
from mrgrid.progress import Progress
from mrgrid.project import Project
from mrgrid.steps import StepResult
from mrgrid.views import INDEX_FILE, ViewIndex
from operators.bake.farm_task import FARM_LINE, STAGE_DIR, FarmOptions, bake_chunk, bake_command
from operators.bake.options import BakeOptions
from operators.bake.plan import plan_bake


@dataclass
class FarmRun:
    """What a farm run did (the summary and ``reports/farm-bake.json``)."""

    todo: list[int]
    already_done: list[int]
    baked: list[int] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    """Failed task → reason and log files."""
    duplicates: list[int] = field(default_factory=list)
    """Points a task returned that were already recorded in this run (discarded)."""
    rejected: list[int] = field(default_factory=list)
    """Staged points whose file did not match the worker's digest (not recorded)."""
    failed_points: list[int] = field(default_factory=list)
    """Points of the failed tasks."""


# ----------------------------------------------------------------- recording (coordinator)
@contextlib.contextmanager
def index_lock(mr: ViewIndex):
    """The same exclusive lock as ``operators.bake.record_point`` (``views.json.lock``)."""
    with open(mr.folder / (INDEX_FILE + ".lock"), "a", encoding="utf-8") as fh:
        try:
            import fcntl

            fcntl.flock(fh, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - Windows
            pass
        yield


def promote_point(mr: ViewIndex, real: ViewIndex, stage: Path, n: int, rec: dict[str, Any]) -> str:
    """Move staged point ``n`` into ``mr_views/`` and record it; returns recorded/duplicate/rejected.

    Rejected: the staged file is missing, does not match the digest its worker recorded,
    or was baked from another real view than the current one.
    """
    staged = stage / rec.get("file", "")
    ok = (staged.is_file() and staged.stat().st_size == rec.get("bytes") and sha256_file(staged) == rec.get("sha256")
          and rec.get("real_sha256") == real.points.get(n, {}).get("sha256"))
    if not ok:
        return "rejected"
    with index_lock(mr):
        fresh = ViewIndex.open(mr.folder, mr.kind, mr.grid, mr.face_size)
        mr.points = fresh.points
        if n in mr.points and mr.is_done(n) and mr.points[n].get("farm_run") == rec.get("farm_run"):
            return "duplicate"
        os.replace(staged, mr.path(n))
        meta = {k: v for k, v in rec.items() if k not in ("file", "sha256", "bytes")}
        mr.record(n, **meta)
        if mr.points[n]["sha256"] != rec["sha256"]:  # pragma: no cover - a foreign writer in between
            return "rejected"
    return "recorded"


def clean_stages(mr_folder: Path) -> None:
    """Remove the staging folders of earlier runs (a killed coordinator or worker leaves them)."""
    shutil.rmtree(mr_folder / STAGE_DIR, ignore_errors=True)


# ----------------------------------------------------------------- the coordinator
def chunks(points: list[int], size: int) -> list[list[int]]:
    return [points[i:i + size] for i in range(0, len(points), size)]


#: Bake options a task does not pass on: the coordinator picks the points, a worker always
#: bakes them (force) and never saves the artist's .blend.
NOT_PASSED = ("points", "force", "save_blend")


def bake_args(options: BakeOptions) -> list[str]:
    """The bake flags a task passes to the worker script: every option but ``NOT_PASSED``."""
    import dataclasses

    from mrgrid.options import flag_name

    out = []
    for f in dataclasses.fields(options):
        v = getattr(options, f.name)
        if f.name in NOT_PASSED or v is None or (isinstance(v, Path) and not str(v)):
            continue
        flag = flag_name(f.name)
        if isinstance(v, bool):
            out.append(flag if v else "--no-" + flag[2:])
        elif isinstance(v, tuple):
            out += [flag, *map(str, v)] if v else []
        else:
            out.append(f"{flag}={getattr(v, 'value', v)}")
    return out


@contextlib.contextmanager
def open_client(options: FarmOptions):
    """A Dask client on the given scheduler, or on a local cluster of ``options.local`` workers."""
    import dask
    from distributed import Client, LocalCluster

    if options.scheduler:
        with Client(options.scheduler, timeout="30s") as client:
            yield client
        return
    with dask.config.set({"distributed.scheduler.allowed-failures": options.allowed_failures}), \
            LocalCluster(n_workers=options.local, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address=None, silence_logs=40) as cluster, Client(cluster) as client:
        yield client


def farm_line(run: FarmRun, running: int, t0: float, per_point: list[float], workers: int) -> str:
    left = len(run.todo) - len(run.baked) - len(run.failed_points)
    eta = (sum(per_point) / len(per_point)) * left / max(workers, 1) if per_point else None
    eta_s = f"{eta:.0f}" if eta is not None else "?"
    return (f"{FARM_LINE} done={len(run.baked)} failed={len(run.failed_points)} running={running} "
            f"total={len(run.todo)} elapsed_s={time.perf_counter() - t0:.0f} eta_s={eta_s}")


def run_farm_bake(project: Project, options: BakeOptions, farm: FarmOptions, progress: Progress) -> StepResult:
    """Bake the selected points on the farm; see the module docstring."""
    from mrgrid.lock import project_lock

    farm.check()
    with project_lock(project.root, "mrgrid farm bake"):
        return _farm_bake(project, options, farm, progress)


def _farm_bake(project: Project, options: BakeOptions, farm: FarmOptions, progress: Progress) -> StepResult:
    plan = plan_bake(project, options)
    if not plan.todo and not plan.done:
        raise InputError(project.path("real_views"), f"no real view for any selected point ({options.points or 'all'})")
    t0 = time.perf_counter()
    run = FarmRun(todo=list(plan.todo), already_done=list(plan.done))
    clean_stages(plan.mr.folder)
    progress.set_total(len(plan.todo))
    if plan.todo:
        _bake_on_cluster(project, options, farm, plan, run, progress, t0)
        clean_stages(plan.mr.folder)
    report = {
        "points_selected": format_points(plan.selected), "points_baked": format_points(sorted(run.baked)),
        "points_already_done": format_points(plan.done), "points_without_real_view": format_points(plan.no_real),
        "points_failed": format_points(sorted(run.failed_points)), "failed_tasks": run.failed,
        "duplicates_discarded": format_points(sorted(set(run.duplicates))),
        "points_rejected": format_points(sorted(set(run.rejected))), "farm": options_to_dict(farm),
        "options": options_to_dict(options), "seconds": time.perf_counter() - t0,
    }
    write_json(project.report_path("farm-bake"), report)
    return StepResult("farm-bake", outputs=[plan.mr.path(n) for n in run.baked], report=report,
                      seconds=time.perf_counter() - t0)


def _bake_on_cluster(project, options, farm, plan, run: FarmRun, progress: Progress, t0: float) -> None:
    from distributed import as_completed

    run_id = uuid.uuid4().hex[:12]
    command, args = bake_command(farm), bake_args(options)
    with open_client(farm) as client:
        workers = max(len(client.scheduler_info().get("workers", {})), 1)
        if farm.scheduler == "" and options.threads == 0:  # share the machine's cores between local workers
            args = [a if not a.startswith("--threads=") else f"--threads={max(1, (os.cpu_count() or 1) // workers)}"
                    for a in args]
        futures = {}
        for pts in chunks(plan.todo, farm.chunk):
            label = format_points(pts).replace(",", "_")
            name = f"mrgrid-bake-p{label}"
            fut = client.submit(bake_chunk, str(project.root), name, format_points(pts), command, args,
                                key=f"{name}-{run_id}", retries=farm.retries, pure=False)
            futures[fut] = (name, pts)
        per_point: list[float] = []
        for fut in as_completed(list(futures)):
            name, pts = futures[fut]
            if fut.status == "error":
                logs = sorted(str(p) for p in project.path("logs", "farm").glob(f"{name}-*.log"))
                run.failed[name] = f"{type(fut.exception()).__name__}: {str(fut.exception())[:2000]}; logs: {logs}"
                run.failed_points += pts
                print(f"mrgrid farm: task {name} failed: {run.failed[name]}", file=sys.stderr)
            else:
                res = fut.result()
                per_point.append(res["seconds"] / max(len(pts), 1))
                for n in pts:
                    _take_point(plan, run, Path(res["stage"]), n, res["points"].get(n), run_id)
                    progress.advance(note=f"p{n:05d}")
                shutil.rmtree(res["stage"], ignore_errors=True)
            running = sum(len(v) for v in client.processing().values())
            print(farm_line(run, running, t0, per_point, workers), file=sys.stderr, flush=True)


def _take_point(plan, run: FarmRun, stage: Path, n: int, rec: dict[str, Any] | None, run_id: str) -> None:
    if rec is None:
        run.rejected.append(n)
        return
    # the worker bakes what it is given ("forced"); why the point was baked is the coordinator's plan
    why = plan.reasons.get(n, rec.get("baked_because", []))
    outcome = promote_point(plan.mr, plan.real, stage, n, {**rec, "baked_because": why, "farm_run": run_id})
    {"recorded": run.baked, "duplicate": run.duplicates, "rejected": run.rejected}[outcome].append(n)
