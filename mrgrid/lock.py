"""One writer per project: ``PROJECT/.mrgrid-lock``.

Every command that writes into a project (each pipeline step, ``mrgrid run``, ``mrgrid farm
bake``, the Blender panel's bakes and steps, ``blender -b … batch.py``) holds the project's
lock while it works; reading commands (``info``, ``validate``, ``view``, ``render``, a dry
run) take none. A second writer refuses at once with one line naming the holder: its
command, process id, host and since when. A lock whose process is gone — same host, and
that process id no longer runs the process that took it (its start time is recorded, so a
recycled id is not mistaken for the holder) — is taken over with a warning. The lock is
re-entrant within a process (``mrgrid run`` holds it while each step takes it again).
Taking it removes the temporary files (``mrgrid.atomic.TEMP_MARK``) that killed writers left
anywhere in the project but ``evaluation/`` (``UNLOCKED_FOLDERS``): with the lock held none can
belong to a live writer.

How: the lock file is created with ``O_CREAT | O_EXCL`` (atomic on local file systems and
on NFS v3 and later); a stale lock is first renamed away (only one taker's rename can
succeed), then created anew. What is not guaranteed: a holder on *another* host cannot be
checked for liveness, so its lock is never taken over automatically — the message says
which file to delete once that machine is known to be gone; and file systems that do not
honour ``O_EXCL`` (some FUSE mounts, very old NFS) cannot keep two writers apart.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mrgrid.atomic import TEMP_MARK, clean_stale_temps
from mrgrid.errors import MrgridError

LOCK_FILE = ".mrgrid-lock"
#: Project folders written without the project's lock (``mrgrid evaluate``; its sub-projects lock themselves).
UNLOCKED_FOLDERS = ("evaluation",)
log = logging.getLogger("mrgrid.lock")


class ProjectLocked(MrgridError):
    """Another writer holds the project."""


def _start_time(pid: int) -> str | None:
    """The process's start time (Linux ``/proc/<pid>/stat`` field 22), or None where unknown."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[19]


def _alive(holder: dict) -> bool:
    pid = holder.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    started = holder.get("pid_start")
    return started is None or _start_time(pid) in (None, started)


def describe(holder: dict) -> str:
    since = holder.get("since", "?")
    return f"{holder.get('command', '?')} (pid {holder.get('pid', '?')} on {holder.get('host', '?')}, since {since})"


@dataclass
class _Held:
    path: Path
    token: str
    depth: int = 1


_HELD: dict[Path, _Held] = {}


def read_holder(path: Path) -> dict | None:
    """The lock file's record (None when there is none)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {"command": "unreadable lock file"}


def _create(path: Path, record: dict) -> bool:
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(record, fh)
        fh.flush()
        os.fsync(fh.fileno())
    return True


def acquire(root: str | Path, command: str) -> _Held:
    """Take the project's lock (module docstring); ``ProjectLocked`` when another writer holds it."""
    root = Path(root).resolve()
    held = _HELD.get(root)
    if held is not None:
        held.depth += 1
        return held
    path = root / LOCK_FILE
    record = {"command": command, "pid": os.getpid(), "pid_start": _start_time(os.getpid()),
              "host": socket.gethostname(), "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "token": uuid.uuid4().hex}
    for _ in range(3):
        if _create(path, record):
            _HELD[root] = _Held(path, record["token"])
            removed = clean_stale_temps(root, skip=UNLOCKED_FOLDERS)
            if removed:
                log.info("%s: removed %d temporary file(s) an interrupted writer left", root, len(removed))
            return _HELD[root]
        holder = read_holder(path)
        if holder is None:
            continue  # released in between
        if holder.get("host") != record["host"] or _alive(holder):
            where = "" if holder.get("host") == record["host"] else (
                f"; if that machine no longer runs it, delete {path}")
            raise ProjectLocked(f"{root}: in use by {describe(holder)}{where}")
        stale = path.with_name(f"{LOCK_FILE}{TEMP_MARK}-stale-{record['token']}")
        with contextlib.suppress(FileNotFoundError):
            os.rename(path, stale)
            stale.unlink()
            log.warning("%s: took over the lock of %s, which no longer runs", root, describe(holder))
    raise ProjectLocked(f"{root}: could not take the lock {path} (other writers keep taking it)")


def release(held: _Held) -> None:
    """Give the lock back (the outermost release of this process removes the file)."""
    held.depth -= 1
    if held.depth > 0:
        return
    _HELD.pop(held.path.parent, None)
    current = read_holder(held.path)
    if current is not None and current.get("token") == held.token:
        with contextlib.suppress(FileNotFoundError):
            held.path.unlink()


@contextlib.contextmanager
def project_lock(root: str | Path, command: str) -> Iterator[None]:
    """Hold the project's lock for the ``with`` block."""
    held = acquire(root, command)
    try:
        yield
    finally:
        release(held)
