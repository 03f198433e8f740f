"""Atomic file output: write to a temporary file beside the target, fsync, then rename.

Every output of every step goes through these helpers, so an interrupted step never
leaves a half-written file under its final name (a later run sees it as missing and
redoes it) and a reader never sees a torn file. A write that runs out of space (disk,
quota, file size limit) becomes ``DiskFull`` naming the file: one line on the CLI.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mrgrid.errors import MrgridError

#: Suffix of temporary files; a crashed writer may leave one, and ``clean_stale_temps`` removes them.
TEMP_MARK = ".mrgrid-tmp"
#: errno values of a full disk, a full quota, or the file size limit (RLIMIT_FSIZE) reached.
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
#: How libraries that raise RuntimeError (OpenEXR, pycolmap) word the same.
DISK_FULL_TEXT = ("No space left on device", "Disk quota exceeded", "File too large")


class DiskFull(MrgridError):
    """A write failed for want of space (disk, quota or file size limit); nothing half-written was kept."""


def is_disk_full(exc: BaseException) -> bool:
    """True when ``exc`` says a write failed for want of space."""
    if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
        return True
    return isinstance(exc, (OSError, RuntimeError)) and any(t in str(exc) for t in DISK_FULL_TEXT)


def disk_full(target: str | Path, exc: BaseException) -> DiskFull:
    """The one-line error of a write of ``target`` that ran out of space."""
    return DiskFull(f"{target}: no space left to write it ({exc}); free some space and re-run: "
                    "the finished outputs are kept and only the rest is redone")


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success rename it onto ``target``.

    The temporary name keeps the target's suffix (``x.mrgrid-tmp-ab12.exr``) so that
    libraries choosing a format by extension (OpenEXR, Pillow, trimesh) still work.
    On an exception the temporary file is removed and ``target`` is left untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.stem}{TEMP_MARK}-", suffix=target.suffix, dir=target.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get normal permissions
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if is_disk_full(exc):
            raise disk_full(target, exc) from exc
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(target: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def write_text(target: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``target`` atomically."""
    return write_bytes(target, text.encode("utf-8"))


def write_json(target: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON atomically. NaN and infinity are refused (not JSON)."""
    return write_text(target, json.dumps(obj, indent=2, allow_nan=False, sort_keys=False) + "\n")


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def clean_stale_temps(folder: str | Path, skip: tuple[str, ...] = ()) -> list[Path]:
    """Remove the temporary files and folders (``TEMP_MARK`` in the name) an interrupted writer left in
    ``folder``, recursively; symbolic links are not followed, nor are ``folder``'s sub-folders named in
    ``skip``. Call it only while no writer can be at work there (the project lock held)."""
    removed = []
    folder = Path(folder)
    for dirpath, dirnames, filenames in os.walk(folder):
        here = Path(dirpath)
        if here == folder:
            dirnames[:] = [d for d in dirnames if d not in skip]
        for d in [d for d in dirnames if TEMP_MARK in d]:
            dirnames.remove(d)
            if not (here / d).is_symlink():
                shutil.rmtree(here / d, ignore_errors=True)
                removed.append(here / d)
        for f in filenames:
            if TEMP_MARK in f:
                with contextlib.suppress(FileNotFoundError):
                    (here / f).unlink()
                    removed.append(here / f)
    return removed
