"""Driving the web viewer in headless Chromium (Playwright's Python API) — for tests and ``mrgrid bench web``.

``web_session(dataset)`` serves the built viewer and ``dataset`` on a free loopback port
(``online_viewer.web_serve``), launches the system Chromium (``MRGRID_CHROMIUM`` or the
first of ``chromium``, ``chromium-browser``, ``google-chrome`` on PATH; Playwright's own
browser download is not needed) with WebGL2 through SwiftShader where there is no GPU, and
yields a ``WebSession``: ``open(**params)`` loads the page (URL parameters as in
``online_viewer/web/src/main.js``; ``auto=0`` by default so frames are drawn on request),
``pose``/``settle``/``pixels`` mirror the desktop's headless renderer, and every request
the page (and its workers) made is in ``requests``.
"""

from __future__ import annotations

import base64
import os
import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

import numpy as np

from mrgrid.errors import MrgridError

CHROMIUM_ARGS = ("--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--ignore-gpu-blocklist",
                 "--enable-precise-memory-info")


def chromium_path() -> str:
    """The Chromium executable to drive; ``MrgridError`` naming what to install when there is none."""
    env = os.environ.get("MRGRID_CHROMIUM")
    if env:
        if not Path(env).is_file():
            raise MrgridError(f"MRGRID_CHROMIUM={env}: no such file")
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    raise MrgridError("no Chromium found: install Debian's chromium package (./bootstrap.sh does) "
                      "or set MRGRID_CHROMIUM=/path/to/chrome")


@dataclass
class WebSession:
    """A page of the web viewer in headless Chromium (module docstring)."""

    browser: Any
    base_url: str
    page: Any = None
    requests: list[str] = field(default_factory=list)
    console: list[str] = field(default_factory=list)

    def open(self, width: int = 320, height: int = 180, timeout_s: float = 60.0, **params: Any) -> dict:
        """Load the viewer page (``auto=0``, a fixed ``width`` × ``height`` canvas); returns ``mrgrid.ready``."""
        if self.page is not None:
            self.page.close()
        self.requests.clear()
        self.page = self.browser.new_page()
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("console", lambda m: self.console.append(f"{m.type}: {m.text}"))
        self.page.on("pageerror", lambda e: self.console.append(f"pageerror: {e}"))
        self.page.set_default_timeout(timeout_s * 1000)
        query = urlencode({"auto": 0, "w": width, "h": height, **params})
        self.page.goto(f"{self.base_url}/?{query}")
        return self.page.evaluate("window.mrgrid.ready")

    def eval(self, js: str, arg: Any = None) -> Any:
        return self.page.evaluate(js, arg)

    def pose(self, position, heading_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0,
             fov_y_deg: float = 60.0) -> None:
        self.eval("p => window.mrgrid.setPose(p)", {"position": [float(x) for x in position], "heading_deg": heading_deg,
                                                    "pitch_deg": pitch_deg, "roll_deg": roll_deg, "fov_y_deg": fov_y_deg})

    def settle(self) -> dict:
        """Draw until every neighbour is resident (as the desktop's headless renderer waits); the blend."""
        return self.eval("window.mrgrid.settle()")

    def pixels(self) -> np.ndarray:
        """(H, W, 3) uint8 of the canvas, row 0 = top."""
        w, h = self.eval("[window.mrgrid.app.canvas.width, window.mrgrid.app.canvas.height]")
        raw = base64.b64decode(self.eval("window.mrgrid.pixels()"))
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3).copy()

    def stats(self) -> dict:
        return self.eval("window.mrgrid.stats()")

    def messages(self) -> str:
        return self.page.inner_text("#messages")


@contextmanager
def chromium() -> Iterator[Any]:
    """A headless Chromium (Playwright ``Browser``) on the system executable (module docstring)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise MrgridError("driving the web viewer needs Playwright: pip install playwright "
                          "(its browser download is not needed: the system Chromium is used)") from None
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium_path(), args=list(CHROMIUM_ARGS))
        try:
            yield browser
        finally:
            browser.close()


@contextmanager
def web_session(dataset: str | Path, assets: str | Path | None = None) -> Iterator[WebSession]:
    """Serve ``dataset`` with the built viewer and drive it in headless Chromium (module docstring)."""
    from .web_serve import ServeOptions, make_server

    server = make_server(dataset, ServeOptions(port=0), assets)
    thread = threading.Thread(target=server.serve_forever, name="mrgrid-web-serve", daemon=True)
    thread.start()
    host, port = server.server_address[:2]
    try:
        with chromium() as browser:
            yield WebSession(browser, f"http://{host}:{port}")
    finally:
        server.shutdown()
        server.server_close()
