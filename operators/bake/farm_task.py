"""Options of ``mrgrid farm bake`` (``FarmOptions``) and the task one worker runs: a ``farm_worker.py`` process baking a point range into a staging folder."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrgrid.errors import InputError
from mrgrid.jsonio import read_json
from mrgrid.paths import ROOT
from mrgrid.views import INDEX_FILE

REPO = ROOT


WORKER_SCRIPT = REPO / "operators" / "bake" / "blender" / "farm_worker.py"


#: Staging folders of farm tasks, inside ``mr_views/`` (the same file system: renames are atomic).
STAGE_DIR = ".farm"
FARM_LINE = "MRGRID-FARM"


@dataclass(kw_only=True)
class FarmOptions:
    """Where and how the farm bakes (``mrgrid farm bake PROJECT``)."""

    scheduler: str = ""
    """Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786; empty = start a local cluster."""
    local: int = 2
    """Workers of the local cluster (one bake process each) when no scheduler is given."""
    chunk: int = 1
    """Grid points per task (larger amortises Blender's start-up; smaller balances better)."""
    blender: str = ""
    """A Blender binary for the tasks; empty = the worker's Python with the bpy module."""
    python: str = ""
    """The Python that runs farm_worker.py with the bpy module; empty = the worker's own."""
    retries: int = 1
    """Re-runs of a task whose bake exited with an error, before it is reported failed."""
    allowed_failures: int = 2
    """Worker deaths a task survives (local cluster; a remote scheduler has its own setting)."""

    def check(self) -> None:
        if self.chunk < 1:
            raise InputError(None, f"must be ≥ 1, got {self.chunk}", "chunk")
        if not self.scheduler and self.local < 1:
            raise InputError(None, f"must be ≥ 1 without --scheduler, got {self.local}", "local")
        if self.retries < 0 or self.allowed_failures < 0:
            raise InputError(None, "retries and allowed_failures must be ≥ 0")


class BakeTaskFailed(RuntimeError):
    """A chunk's bake process exited with an error; the message ends with its log's tail."""


# ----------------------------------------------------------------- the task (on a worker)
def bake_command(options: FarmOptions) -> list[str]:
    """The command line that runs the worker script (before its ``--`` arguments)."""
    if options.blender:
        return [options.blender, "-b", "--factory-startup", "--python-exit-code", "2",
                "--python", str(WORKER_SCRIPT), "--"]
    return [options.python or sys.executable, str(WORKER_SCRIPT), "--"]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the bake process gets SIGKILL when the worker that started it dies."""
    with contextlib.suppress(Exception):
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def bake_chunk(root: str, name: str, points: str, command: list[str], bake_args: list[str]) -> dict[str, Any]:
    """Dask task: bake ``points`` of the project at ``root`` into a new staging folder.

    Returns {stage, points: {index: record}, log, host, pid, seconds}; raises
    ``BakeTaskFailed`` (with the log's tail) when the bake process fails.
    """
    attempt = f"{name}-{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    stage = Path(root) / "mr_views" / STAGE_DIR / attempt
    log = Path(root) / "logs" / "farm" / f"{attempt}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*command, "--project", root, "--stage", str(stage), "--points", points, *bake_args]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    t0 = time.perf_counter()
    with open(log, "w", encoding="utf-8") as fh:
        fh.write(f"# worker pid {os.getpid()} on {socket.gethostname()}: {' '.join(cmd)}\n")
        fh.flush()
        preexec = _die_with_parent if sys.platform.startswith("linux") else None
        rc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, preexec_fn=preexec).returncode
    if rc != 0:
        tail = log.read_text(encoding="utf-8", errors="replace").splitlines()[-15:]
        raise BakeTaskFailed(f"{name}: bake exited with {rc}; log {log}:\n" + "\n".join(tail))
    index = read_json(stage / INDEX_FILE)
    return {"stage": str(stage), "points": {int(k): v for k, v in index["points"].items()}, "log": str(log),
            "host": socket.gethostname(), "pid": os.getpid(), "seconds": time.perf_counter() - t0}
