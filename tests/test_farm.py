"""``mrgrid farm bake`` on a loopback Dask cluster: equality with the single-process bake,
idempotent recording, and the fault tests (kill -9 a worker, kill -9 the coordinator).

The project is ``helpers/bake_synth`` on a 3×2 grid, 16² faces, 2 spp.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mrgrid.grid import GridSpec
from mrgrid.views import ViewIndex, read_view, write_view

ROOT = Path(__file__).resolve().parents[1]
GRID6 = GridSpec(origin=(-5.0, -5.0), spacing=(5.0, 5.0), counts=(3, 2), levels=(6.0,))
S = 16
BAKE = ["--samples", "2"]


def _make(root: Path, monkeypatch):
    from helpers import bake_synth

    monkeypatch.setattr(bake_synth, "GRID", GRID6)
    return bake_synth.make_project(root, size=S)


def _manifest(project) -> dict[str, dict]:
    """mr_views/views.json's points, failing on a point recorded twice."""
    def once(pairs):
        keys = [k for k, _ in pairs]
        assert len(keys) == len(set(keys)), f"recorded twice: {keys}"
        return dict(pairs)

    return json.loads(project.path("mr_views", "views.json").read_text(), object_pairs_hook=once)["points"]


def _check_complete(project) -> dict[int, str]:
    points = _manifest(project)
    assert sorted(int(k) for k in points) == list(range(GRID6.n_points))
    mr = ViewIndex.open(project.path("mr_views"), "mr", GRID6, S)
    assert mr.missing() == []  # every file matches its recorded digest: none corrupt
    assert not project.path("mr_views", ".farm").exists()
    return {int(k): v["sha256"] for k, v in points.items()}


# ----------------------------------------------------------------- without bpy or dask
def test_promote_records_once_and_rejects_bad_files(tmp_path, monkeypatch):
    from operators.bake.farm import promote_point
    from operators.bake.options import BakeOptions
    from operators.bake.plan import plan_bake

    project = _make(tmp_path / "p", monkeypatch)
    plan = plan_bake(project, BakeOptions())
    stage = project.path("mr_views", ".farm", "t")
    staged = ViewIndex(stage, "mr", GRID6, S)
    for n in (0, 1, 2):
        rgb, depth, _ = read_view(plan.real.path(n))
        stage.mkdir(parents=True, exist_ok=True)
        write_view(staged.path(n), rgb, depth)
        staged.record(n, real_sha256=plan.real.points[n]["sha256"], deps={**plan.deps, "real": plan.real.points[n]["sha256"]})
    rec = lambda n, **kw: {**staged.points[n], "farm_run": "r1", **kw}  # noqa: E731
    assert promote_point(plan.mr, plan.real, stage, 0, rec(0)) == "recorded"
    write_view(staged.path(0), *read_view(plan.real.path(0))[:2])  # a duplicate task's copy
    staged.record(0, real_sha256=plan.real.points[0]["sha256"], deps={**plan.deps, "real": plan.real.points[0]["sha256"]})
    assert promote_point(plan.mr, plan.real, stage, 0, rec(0)) == "duplicate"
    bad = staged.path(1)
    bad.write_bytes(bad.read_bytes()[:-4] + b"oops")
    assert promote_point(plan.mr, plan.real, stage, 1, rec(1)) == "rejected"
    assert promote_point(plan.mr, plan.real, stage, 2, rec(2, real_sha256="stale")) == "rejected"
    assert sorted(_manifest(project)) == ["0"] and plan_bake(project, BakeOptions()).done == [0]


def test_cli_options_and_worker_flags():
    from mrgrid.cli.main import build_parser
    from operators.bake.blender.farm_worker import build_parser as worker_parser
    from operators.bake.farm import bake_args, chunks
    from operators.bake.farm_task import FarmOptions
    from operators.bake.options import BakeOptions

    args = build_parser().parse_args(["farm", "bake", "P", "--local", "3", "--chunk", "2", "--samples", "4"])
    assert (args.opt_local, args.opt_chunk, args.opt_samples) == (3, 2, 4)
    assert chunks([1, 2, 3, 4, 5], 2) == [[1, 2], [3, 4], [5]]
    w = worker_parser().parse_args(["--project", "P", "--stage", "S", *bake_args(BakeOptions(samples=3, denoise=False))])
    assert (w.opt_samples, w.opt_denoise, w.opt_threads) == (3, False, 0)
    from mrgrid.options import options_from_args

    full = BakeOptions(samples=3, adaptive=True, seed=7, blend=Path("x.blend"), points="1", force=True,
                       sun_strength=2.5, sun_colour=(1.0, 0.5, 0.25))
    passed = options_from_args(BakeOptions, worker_parser().parse_args(["--project", "P", "--stage", "S",
                                                                        *bake_args(full)]))
    assert passed == BakeOptions(samples=3, adaptive=True, seed=7, blend=Path("x.blend"), sun_strength=2.5,
                                 sun_colour=(1.0, 0.5, 0.25))  # all but points/force
    with pytest.raises(Exception, match="chunk"):
        FarmOptions(chunk=0).check()


# ----------------------------------------------------------------- on a loopback cluster
def _farm_cmd(project, *extra):
    return [sys.executable, "-m", "mrgrid.cli", "farm", "bake", str(project.root), "--progress", "lines", *BAKE,
            *extra]


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The single-process bake's checksums (operators/bake/blender/batch.py with the bpy module)."""
    pytest.importorskip("bpy")
    pytest.importorskip("distributed")
    mp = pytest.MonkeyPatch()
    try:
        project = _make(tmp_path_factory.mktemp("ref") / "p", mp)
    finally:
        mp.undo()
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, str(ROOT / "operators/bake/blender/batch.py"), "--", "bake", "--project", str(project.root),
                        *BAKE, "--threads", "1"], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    print(f"single-process bake: {time.perf_counter() - t0:.1f} s")
    return {int(k): v["sha256"] for k, v in _manifest(project).items()}


def test_two_local_workers_equal_a_single_process_bake(reference, tmp_path, monkeypatch):
    project = _make(tmp_path / "p", monkeypatch)
    r = subprocess.run(_farm_cmd(project, "--local", "2", "--chunk", "2"), capture_output=True, text=True,
                       env=_env(), timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert _check_complete(project) == reference  # bit-identical files
    farm_lines = [x for x in r.stderr.splitlines() if x.startswith("MRGRID-FARM ")]
    assert farm_lines[-1].startswith("MRGRID-FARM done=6 failed=0 running=0 total=6")
    again = subprocess.run(_farm_cmd(project, "--local", "1"), capture_output=True, text=True, env=_env(), timeout=300)
    assert again.returncode == 0 and "baked nothing; already done: 0-5" in again.stdout


def _wait_for(pred, timeout=120.0, what=""):
    t0 = time.monotonic()
    while not pred():
        assert time.monotonic() - t0 < timeout, f"timed out waiting for {what}"
        time.sleep(0.1)


def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_kill_a_worker_mid_bake(reference, tmp_path, monkeypatch):
    project = _make(tmp_path / "p", monkeypatch)
    logs = project.path("logs", "farm")
    proc = subprocess.Popen(_farm_cmd(project, "--local", "2", "--chunk", "3"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(), start_new_session=True)
    try:
        _wait_for(lambda: logs.is_dir() and any(logs.glob("*.log")), what="a task to start")
        victim = sorted(logs.glob("*.log"))[0]
        time.sleep(1.0)  # mid-task: the bake process is loading or rendering
        assert "mrgrid farm worker: baked" not in victim.read_text()
        worker_pid = int(victim.read_text().split()[3])
        os.kill(worker_pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=300)
    finally:
        _kill_group(proc)
    assert proc.returncode == 0, (out + err)[-3000:]
    assert "mrgrid farm worker: baked" not in victim.read_text()  # its bake process died with it
    name = victim.name.split(f"-{socket.gethostname()}-")[0]
    assert len(list(logs.glob(f"{name}-*.log"))) >= 2  # the killed task ran again
    assert _check_complete(project) == reference
    print(f"killed worker {worker_pid} during {name}; retried; final manifest complete and equal to the reference")


def test_kill_the_coordinator_and_resume(reference, tmp_path, monkeypatch):
    project = _make(tmp_path / "p", monkeypatch)
    index = project.path("mr_views", "views.json")
    proc = subprocess.Popen(_farm_cmd(project, "--local", "2", "--chunk", "1"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=_env(), start_new_session=True)
    try:
        _wait_for(lambda: index.is_file() and len(json.loads(index.read_text())["points"]) >= 2, what="2 points")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        time.sleep(0.5)
        _kill_group(proc)  # the dead coordinator's local workers
    before = sorted(int(k) for k in _manifest(project))
    assert 2 <= len(before) < 6
    r = subprocess.run(_farm_cmd(project, "--local", "2"), capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    report = json.loads(project.report_path("farm-bake").read_text())
    from mrgrid.point_ranges import parse_points

    assert parse_points(report["points_already_done"], 6) == before
    assert sorted(parse_points(report["points_baked"], 6) + before) == list(range(6))  # only what was missing
    assert _check_complete(project) == reference


def test_a_failing_bake_is_retried_then_reported_with_its_log(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    project = _make(tmp_path / "p", monkeypatch)
    r = subprocess.run(_farm_cmd(project, "--local", "1", "--chunk", "6", "--blender", "/bin/false", "--retries", "1"),
                       capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 3 and "failed: 0-5" in r.stdout
    report = json.loads(project.report_path("farm-bake").read_text())
    (why,) = report["failed_tasks"].values()
    assert "BakeTaskFailed" in why and "exited with 1" in why and "logs/farm" in why
    assert len(list(project.path("logs", "farm").glob("*.log"))) == 2  # first run + 1 retry
    assert not project.path("mr_views", "views.json").exists()
