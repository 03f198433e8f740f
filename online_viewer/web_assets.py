"""Where the built browser viewer lives: ``online_viewer/web/dist`` (``npm run build``)."""

from __future__ import annotations

from pathlib import Path

from mrgrid.errors import MrgridError

BUILD_HINT = "cd online_viewer/web && npm ci && npm run build (or ./bootstrap.sh install)"


def web_dist() -> Path:
    """The built web viewer's folder (holds ``index.html``); ``MrgridError`` when not built."""
    dist = Path(__file__).resolve().parent / "web" / "dist"
    if not (dist / "index.html").is_file():
        raise MrgridError(f"the web viewer is not built ({dist / 'index.html'} missing): build it with {BUILD_HINT}")
    return dist
