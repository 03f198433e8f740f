"""A real window under Xvfb, driven by keys injected with xdotool (XTEST): screenshots and a recorded path.

Skipped when Xvfb or xdotool is missing (``apt-get install -y xvfb xdotool``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mrgrid.grid import GridSpec
from tests.helpers.synth_dataset import make_dataset

pytestmark = pytest.mark.gl

TITLE = "mrgrid viewer"


def _need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.skip(f"{tool} is not installed (apt-get install -y xvfb xdotool)")
    return path


@pytest.fixture
def display():
    xvfb = _need("Xvfb")
    _need("xdotool")
    read, write = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(10)


def _xdo(disp: str, *args: str) -> str:
    out = subprocess.run(["xdotool", *args], env={**os.environ, "DISPLAY": disp}, capture_output=True, text=True,
                         timeout=30)
    return out.stdout.strip()


def _wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_window_under_xvfb_takes_screenshots_that_change_with_movement(display, tmp_path):
    from PIL import Image

    ds = make_dataset(tmp_path / "ds", GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,)), face_size=32)
    out = tmp_path / "out"
    log = open(tmp_path / "viewer.log", "w")
    cmd = [sys.executable, "-m", "mrgrid.cli", "view", str(ds.parent), "--width", "320", "--height", "180",
           "--screenshot-dir", str(out), "--record-dir", str(out), "--exit-after", "90"]
    viewer = subprocess.Popen(cmd, env={**os.environ, "DISPLAY": display}, stdout=log, stderr=subprocess.STDOUT,
                              cwd=Path(__file__).resolve().parents[1])
    try:
        win = _wait_for(lambda: _xdo(display, "search", "--name", TITLE).split("\n")[0], 60, "the window")
        _xdo(display, "windowfocus", "--sync", win)
        time.sleep(1.0)
        _xdo(display, "key", "F12")
        first = _wait_for(lambda: (out / "screenshot-0000.png").exists(), 20, "the first screenshot")
        _xdo(display, "key", "r")                       # start recording a path
        _xdo(display, "keydown", "w")
        time.sleep(1.5)
        _xdo(display, "keyup", "w")
        _xdo(display, "keydown", "Right")
        time.sleep(0.6)
        _xdo(display, "keyup", "Right")
        _xdo(display, "key", "r")                       # stop: writes path-*.json
        _xdo(display, "key", "m")                       # real-only variant
        time.sleep(0.5)
        _xdo(display, "key", "F12")
        _wait_for(lambda: (out / "screenshot-0001.png").exists(), 20, "the second screenshot")
        _xdo(display, "key", "Escape")
        viewer.wait(30)
    finally:
        if viewer.poll() is None:
            viewer.kill()
        log.close()
    assert first
    print((tmp_path / "viewer.log").read_text()[-2000:])
    a = np.asarray(Image.open(out / "screenshot-0000.png")).astype(float)
    b = np.asarray(Image.open(out / "screenshot-0001.png")).astype(float)
    assert a.shape == b.shape == (180, 320, 3)
    for img in (a, b):
        assert img.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50, "blank screenshot"
    assert np.abs(a - b).mean() > 3, "the view did not change with movement"
    paths = sorted(out.glob("path-*.json"))
    assert paths, "no recorded camera path"
    from online_viewer.camera import CameraPath
    from online_viewer.headless import render_path
    from online_viewer.options import ViewerOptions

    recorded = CameraPath.read(paths[0])
    assert len(recorded.keyframes) >= 2 and recorded.duration > 0.5
    moved = np.linalg.norm(np.subtract(recorded.keyframes[-1].position, recorded.keyframes[0].position))
    assert moved > 1.0
    res = render_path(ds, recorded, tmp_path / "replay", ViewerOptions(width=64, height=36), fps=4.0)
    assert res.frames >= 2
