"""EXR input/output for the bake, in this process or in a helper process (no bpy here).

The OpenEXR Python wheel carries its own OpenEXR. Inside a Blender that links OpenEXR
as a shared library (Debian's ``blender`` package), the wheel's calls bind to Blender's
older ``exr_*`` C functions and the process crashes (measured with Debian's Blender
3.4.1). There the bake reads and writes its EXR files through a helper: the
repository's own Python (``.venv/bin/python`` or ``MRGRID_PYTHON``) running
``python -m operators.bake.exr_io``, fed pickled requests over a pipe. Everywhere else (the
bpy module, official Blender builds with static, hidden OpenEXR) it stays in process.
``MRGRID_EXR_WORKER=1`` / ``0`` forces the choice.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mrgrid.paths import ROOT as REPO


def read_passes(path: str | Path) -> dict[str, np.ndarray]:
    """Passes of a Cycles multilayer EXR by pass name (``Combined``, ``Shadow Catcher``, ``Depth.Z`` …).

    Blender 5 writes one part per pass, earlier versions one part; names are
    ``<view layer>.<pass>`` and the first view layer with a Combined pass is returned.
    Arrays are float32 with row 0 = the top of the image.
    """
    import OpenEXR

    chans: dict[str, np.ndarray] = {}
    with OpenEXR.File(str(path)) as exr:
        for part in exr.parts:
            for name, ch in part.channels.items():
                chans[name] = np.array(ch.pixels, dtype=np.float32)
    layers = sorted({k.split(".", 1)[0] for k in chans if "." in k})
    layer = next((lay for lay in layers if f"{lay}.Combined" in chans), None)
    if layer is None:
        raise RuntimeError(f"{path}: no Combined pass in {sorted(chans)}")
    out = {k.split(".", 1)[1]: v for k, v in chans.items() if k.startswith(layer + ".")}
    if "Depth" in out and "Depth.Z" not in out:
        out["Depth.Z"] = out.pop("Depth")
    return out


class InProcess:
    """EXR calls made directly."""

    def read_view(self, path):
        from mrgrid.views import read_view

        return read_view(path)

    def write_view(self, path, rgb, depth, extra=None, header=None):
        from mrgrid.views import write_view

        return write_view(path, rgb, depth, extra=extra, header=header)

    def read_passes(self, path):
        return read_passes(path)

    def close(self) -> None:
        pass


def _send(stream, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack(">Q", len(data)) + data)
    stream.flush()


def _recv(stream) -> Any:
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError("the EXR helper process closed its pipe")
    (n,) = struct.unpack(">Q", head)
    return pickle.loads(stream.read(n))


class Worker:
    """The same calls made by a helper process running the repository's Python."""

    def __init__(self, python: str):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
        env.pop("PYTHONHOME", None)  # Blender's, not the helper's
        self._proc = subprocess.Popen([python, "-m", "operators.bake.exr_io"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, cwd=str(REPO), env=env)

    def _call(self, op: str, *args, **kwargs):
        _send(self._proc.stdin, (op, args, kwargs))
        ok, value = _recv(self._proc.stdout)
        if not ok:
            from mrgrid.errors import InputError

            if isinstance(value, tuple) and value[0] == "InputError":
                raise InputError(value[1], value[2], value[3])
            raise RuntimeError(f"EXR helper: {value}")
        return value

    def read_view(self, path):
        return self._call("read_view", str(path))

    def write_view(self, path, rgb, depth, extra=None, header=None):
        return Path(self._call("write_view", str(path), rgb, depth, extra=extra, header=header))

    def read_passes(self, path):
        return self._call("read_passes", str(path))

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait(timeout=30)


def openexr_in_process_is_unsafe() -> bool:
    """True when the process already exports OpenEXR's C API (a dynamically linked Blender)."""
    import ctypes

    try:
        ctypes.CDLL(None).exr_start_read  # noqa: B018 - the lookup is the test
    except (AttributeError, OSError):
        return False
    return True


def helper_python() -> str:
    """The Python that runs the helper: ``MRGRID_PYTHON``, else the repository's ``.venv``."""
    py = os.environ.get("MRGRID_PYTHON") or str(REPO / ".venv" / "bin" / "python")
    if not Path(py).is_file():
        from mrgrid.errors import MrgridError

        raise MrgridError(f"this Blender cannot load the OpenEXR wheel in process and no helper Python was found at "
                          f"{py}; set MRGRID_PYTHON to a Python with mrgrid installed")
    return py


def backend() -> InProcess | Worker:
    """EXR calls in process, or through the helper where in process would crash (module docstring)."""
    force = os.environ.get("MRGRID_EXR_WORKER")
    if force == "1" or (force != "0" and openexr_in_process_is_unsafe()):
        return Worker(helper_python())
    return InProcess()


def serve(stdin=None, stdout=None) -> None:
    """The helper's loop: (op, args, kwargs) in, (ok, result) out, until the pipe closes."""
    from mrgrid.errors import InputError

    stdin = stdin or sys.stdin.buffer
    stdout = stdout or sys.stdout.buffer
    local = InProcess()
    while True:
        try:
            op, args, kwargs = _recv(stdin)
        except EOFError:
            return
        try:
            result = getattr(local, op)(*args, **kwargs)
            _send(stdout, (True, str(result) if isinstance(result, Path) else result))
        except InputError as exc:
            _send(stdout, (False, ("InputError", str(exc.path) if exc.path else None, exc.message, exc.field)))
        except Exception as exc:  # noqa: BLE001 - reported to the caller, which raises
            _send(stdout, (False, f"{type(exc).__name__}: {exc}"))


if __name__ == "__main__":
    protocol_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, never into the protocol
    serve(sys.stdin.buffer, protocol_out)
