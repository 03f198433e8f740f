"""One writer per project (``mrgrid.lock``): a second writer is refused at once naming the holder,
a lock whose process is gone is taken over with a warning, readers take no lock, the lock is
re-entrant within a process and gone after the writer ends."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mrgrid import lock
from mrgrid.atomic import TEMP_MARK
from mrgrid.grid import GridSpec
from mrgrid.project import Project, ProjectSettings, Site

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def project(tmp_path):
    return Project(tmp_path / "p").create(ProjectSettings("t", Site(34.7, 135.8, 0.0, None), GridSpec.centred((10, 10), 1, 5.0)))


def _mrgrid(*args):
    return subprocess.run([sys.executable, "-m", "mrgrid.cli", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_a_second_writer_is_refused_naming_the_holder_and_readers_are_not(project):
    with lock.project_lock(project.root, "mrgrid bake (test)"):
        held = json.loads((project.root / lock.LOCK_FILE).read_text())
        assert held["pid"] == os.getpid() and held["command"] == "mrgrid bake (test)"
        r = _mrgrid("simplify", project.root)  # another process: refused at once
        assert r.returncode == 1
        line = r.stderr.strip().splitlines()[-1]
        assert line.startswith("mrgrid: error: ") and "in use by mrgrid bake (test)" in line
        assert f"pid {os.getpid()}" in line and held["host"] in line and held["since"] in line
        assert "Traceback" not in r.stderr
        r = _mrgrid("run", project.root)
        assert r.returncode == 1 and "in use by mrgrid bake (test)" in r.stderr
        assert "in use" not in _mrgrid("bake", project.root, "--dry-run").stderr  # a reader
        with lock.project_lock(project.root, "nested"):  # re-entrant in the holder
            pass
        assert (project.root / lock.LOCK_FILE).is_file()
    assert not (project.root / lock.LOCK_FILE).exists()


def test_a_stale_lock_is_taken_over_with_a_warning(project, caplog):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    stale = {"command": "mrgrid bake (killed)", "pid": gone.pid, "host": __import__("socket").gethostname(),
             "since": "2026-01-01T00:00:00Z", "token": "old"}
    (project.root / lock.LOCK_FILE).write_text(json.dumps(stale))
    left = project.root / "mr_views" / f".p00002{TEMP_MARK}-ab12.exr"  # what the killed bake was writing
    left.parent.mkdir(exist_ok=True)
    left.write_bytes(b"half a view")
    with caplog.at_level("INFO", logger="mrgrid.lock"), lock.project_lock(project.root, "mrgrid run"):
        assert json.loads((project.root / lock.LOCK_FILE).read_text())["command"] == "mrgrid run"
        assert not left.exists(), "the new holder removes what the killed writer left"
    assert "took over the lock of mrgrid bake (killed)" in caplog.text
    assert "removed 1 temporary file(s) an interrupted writer left" in caplog.text
    assert not (project.root / lock.LOCK_FILE).exists() and not list(project.root.glob(".mrgrid-lock*"))


def test_a_recycled_pid_or_another_host_is_not_a_live_holder(project):
    mine = {"pid": os.getpid(), "pid_start": "not my start time", "host": "here"}
    assert lock._start_time(os.getpid()) is None or not lock._alive(mine)
    other = {"command": "mrgrid bake", "pid": 1, "host": "another-host", "since": "x", "token": "t"}
    (project.root / lock.LOCK_FILE).write_text(json.dumps(other))
    with pytest.raises(lock.ProjectLocked, match=r"in use by mrgrid bake \(pid 1 on another-host.*delete .*\.mrgrid-lock"):
        lock.acquire(project.root, "mrgrid run")


def test_status_reads_every_step_and_the_holder_without_locking(project):
    from mrgrid import steps

    with lock.project_lock(project.root, "mrgrid bake (test)"):
        r = _mrgrid("status", project.root)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f"project {project.root.resolve()}: in use by mrgrid bake (test) (pid {os.getpid()}")
    assert [ln.split()[0] for ln in lines[1:]] == [s.name for s in steps.STEPS]
    assert all(" to do " in ln or " unavailable " in ln for ln in lines[1:])  # an empty project: nothing done
    assert "not in use" in _mrgrid("status", project.root).stdout.splitlines()[0]
