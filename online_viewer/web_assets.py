"""Where the built browser viewer lives (``online_viewer/web/dist``) and how it is (re)built.

``build_web()`` runs ``npm ci`` when ``node_modules`` is missing and ``node build.mjs`` when
``dist/`` is older than any of its sources: the viewer's JavaScript, HTML and CSS, the
desktop viewer's GLSL it shares, and the dataset's JSON Schema it validates with.
``./bootstrap.sh`` calls it; so do the tests, so they never test a stale bundle.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from pathlib import Path

from mrgrid.errors import MrgridError

log = logging.getLogger("mrgrid.web")

WEB = Path(__file__).resolve().parent / "web"
BUILD_HINT = "cd online_viewer/web && npm ci && npm run build (or ./bootstrap.sh install)"


def web_dist() -> Path:
    """The built web viewer's folder (holds ``index.html``); ``MrgridError`` when not built."""
    dist = WEB / "dist"
    if not (dist / "index.html").is_file():
        raise MrgridError(f"the web viewer is not built ({dist / 'index.html'} missing): build it with {BUILD_HINT}")
    if (WEB / "src").is_dir() and is_stale():
        log.warning("the web viewer in %s is older than its sources: rebuild it with %s", dist, BUILD_HINT)
    return dist


def _sources() -> list[Path]:
    root = WEB.parent.parent
    files = [WEB / "build.mjs", WEB / "index.html", WEB / "style.css", WEB / "package-lock.json"]
    files += sorted((WEB / "src").glob("*.js")) + sorted((WEB.parent / "shaders").glob("*.glsl"))
    return files + sorted((root / "mrgrid" / "schema").glob("*.json"))


def is_stale() -> bool:
    """True when ``dist/`` is missing or older than a source."""
    stamp = WEB / "dist" / "mrgrid-viewer.js"
    if not stamp.is_file():
        return True
    built = stamp.stat().st_mtime_ns
    return any(f.stat().st_mtime_ns > built for f in _sources() if f.is_file())


def build_web(force: bool = False) -> Path:
    """Build the viewer when stale (module docstring); returns ``dist``. Needs node and npm."""
    if not force and not is_stale():
        return WEB / "dist"
    npm, node = shutil.which("npm"), shutil.which("node")
    if npm is None or node is None:
        raise MrgridError(f"building the web viewer needs node and npm (not found on PATH): {BUILD_HINT}")
    steps = ([] if (WEB / "node_modules" / "esbuild").is_dir() else
             [[npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"]]) + [[node, "build.mjs"]]
    for cmd in steps:
        done = subprocess.run(cmd, cwd=WEB, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            raise MrgridError(f"{' '.join(Path(c).name for c in cmd[:2])} in {WEB} failed: {' | '.join(tail)}")
    return web_dist()
