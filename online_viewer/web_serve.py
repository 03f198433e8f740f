"""``mrgrid serve``: the browser viewer and one dataset over HTTP (stdlib ``http.server``).

URL layout:

- ``/`` and ``/index.html``: the viewer's ``index.html``; ``/<path>``: any other file
  under the assets folder (``online_viewer/web/dist``; sub-folders too, hidden names not).
- ``/data/manifest.json``: the dataset's manifest, byte for byte (a broken one too, so
  the page can show its own error); ``/data/<path>``: a file the manifest lists (point
  depth/colour files, the mesh) or a live-object file (``web_export.live_files``), nothing
  else. The manifest is re-read when its modification time or size changes; while it does
  not parse only it and the live-object files are served.

Anything else is 404: a path the manifest does not list, a folder, a ``..``/``.``/empty
component (however percent-encoded; decoding happens once), a backslash, ``:``, a control
character, and a symbolic link that resolves outside the dataset or assets folder. Only
GET and HEAD (others 405). Binds to 127.0.0.1 unless told otherwise. The manifest itself
is the file the user named and is served wherever a symbolic link to it points.

Caching: every response carries a strong ETag (size and modification time in ns of the
file as opened) and ``Cache-Control: no-cache``, so the browser keeps its copy but asks
each time, and ``If-None-Match`` gets a bodiless 304. No ``max-age``: datasets are
rewritten in place under the same names (re-runs, resampling), and a cached point file
of an older run next to a fresh manifest would blend mismatched views; on a local server a
revalidation costs one round trip. All responses say ``X-Content-Type-Options: nosniff``.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote

from mrgrid.dataset import MANIFEST_FILE, load_json, manifest_path
from mrgrid.dataset.schema import path_problem
from mrgrid.dataset.validation import file_refs
from mrgrid.errors import InputError, MrgridError
from online_viewer.web_export import live_files

log = logging.getLogger("mrgrid.serve")

MIME_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
              ".mjs": "text/javascript; charset=utf-8", ".css": "text/css", ".json": "application/json",
              ".map": "application/json", ".webp": "image/webp", ".png": "image/png", ".exr": "image/x-exr",
              ".glb": "model/gltf-binary", ".gltf": "model/gltf+json", ".wasm": "application/wasm", ".svg": "image/svg+xml"}
DEFAULT_MIME = "application/octet-stream"
CHUNK = 256 * 1024
DATA_PREFIX = "data/"
_DISCONNECTS = (BrokenPipeError, ConnectionResetError, ConnectionAbortedError)


@dataclass(frozen=True, kw_only=True)
class ServeOptions:
    """How ``mrgrid serve`` listens."""

    host: str = "127.0.0.1"
    """Address to bind; loopback unless you mean to share the dataset on the network."""
    port: int = 8000
    """TCP port; 0 picks any free port (the start line says which)."""
    log_requests: bool = False
    """Log every request (method, path, status) at info level."""


def mime_type(path: str | Path) -> str:
    """The Content-Type the server sends for a file of this name."""
    return MIME_TYPES.get(Path(path).suffix.lower(), DEFAULT_MIME)


def request_path(target: str) -> str | None:
    """The relative path a request target names (query and fragment dropped, percent-decoded
    once), or None when it is not a plain safe relative path."""
    if not target.startswith("/") or "\\" in target:
        return None
    raw = target.split("?", 1)[0].split("#", 1)[0][1:]
    try:
        rel = unquote(raw, errors="strict")
    except UnicodeDecodeError:
        return None
    if rel == "":
        return ""
    if path_problem(rel) or "\\" in rel or "\x7f" in rel:
        return None
    return rel


def contained_file(root: Path, rel: str) -> Path | None:
    """``root/rel`` when, after resolving symbolic links, it is a regular file inside ``root``."""
    try:
        real = (root / rel).resolve(strict=True)
    except (OSError, RuntimeError):
        return None
    return real if real.is_relative_to(root) and real.is_file() else None


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class DatasetFiles:
    """The dataset side: its manifest and the paths it lists, re-read when the manifest changes."""

    def __init__(self, dataset: str | Path):
        self.manifest = manifest_path(dataset)
        if not self.manifest.is_file():
            raise InputError(self.manifest, "no such manifest (give a dataset folder or its manifest.json)")
        self.root = self.manifest.parent.resolve()
        self._lock = threading.Lock()
        self._stamp: tuple[int, int] | None = None
        self._listed: frozenset[str] = frozenset()

    def listed(self) -> frozenset[str]:
        """Relative paths the current manifest lists (empty while it does not parse)."""
        try:
            st = self.manifest.stat()
        except OSError:
            return frozenset()
        with self._lock:
            if self._stamp != (st.st_mtime_ns, st.st_size):
                self._stamp = (st.st_mtime_ns, st.st_size)
                self._listed = self._read()
            return self._listed

    def _read(self) -> frozenset[str]:
        try:
            refs = file_refs(load_json(self.manifest))
            paths = frozenset(str(ref["path"]) for _, _, ref in refs)
        except (MrgridError, KeyError, TypeError, AttributeError, IndexError) as exc:
            log.warning("%s does not parse as a manifest (%s); serving only it", self.manifest, exc)
            return frozenset()
        return frozenset(p for p in paths if path_problem(p) is None and p != MANIFEST_FILE)

    def file(self, rel: str) -> Path | None:
        """The file to send for ``/data/<rel>``, or None (404)."""
        if rel == MANIFEST_FILE:
            return self.manifest if self.manifest.is_file() else None
        return contained_file(self.root, rel) if rel in self.listed() or rel in live_files(self.root) else None


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"
    server_version = "mrgrid-serve"

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._answer(body=True)

    def do_HEAD(self) -> None:  # noqa: N802
        self._answer(body=False)

    def __getattr__(self, name: str):
        if name.startswith("do_"):  # every other method: 405, not http.server's 501
            return self._not_allowed
        raise AttributeError(name)

    def _not_allowed(self) -> None:
        self.close_connection = True  # the request body, if any, is not read
        self._status(HTTPStatus.METHOD_NOT_ALLOWED, {"Allow": "GET, HEAD", "Connection": "close"})

    def _answer(self, body: bool) -> None:
        try:
            path = self._lookup()
            if path is None:
                self._status(HTTPStatus.NOT_FOUND)
            else:
                self._send_file(path, body)
        except _DISCONNECTS:
            self.close_connection = True

    def _lookup(self) -> Path | None:
        rel = request_path(self.path)
        if rel is None:
            return None
        if rel.startswith(DATA_PREFIX):
            return self.server.dataset.file(rel[len(DATA_PREFIX):])
        if any(part.startswith(".") for part in rel.split("/")):
            return None
        return contained_file(self.server.assets, rel or "index.html")

    def _send_file(self, path: Path, body: bool) -> None:
        try:
            fh = open(path, "rb")  # noqa: SIM115 - closed below
        except OSError:
            self._status(HTTPStatus.NOT_FOUND)
            return
        with fh:
            st = os.fstat(fh.fileno())
            etag = f'"{st.st_size:x}-{st.st_mtime_ns:x}"'
            headers = {"ETag": etag, "Cache-Control": "no-cache"}
            if _matches(self.headers.get("If-None-Match"), etag):
                self._status(HTTPStatus.NOT_MODIFIED, headers, with_body=False)
                return
            self.send_response(HTTPStatus.OK)
            self._headers({**headers, "Content-Type": mime_type(path), "Content-Length": str(st.st_size)})
            left = st.st_size
            while body and left > 0 and (chunk := fh.read(min(CHUNK, left))):
                self.wfile.write(chunk)
                left -= len(chunk)
            if left > 0 and body:  # the file shrank while sending: the length header was wrong
                self.close_connection = True

    def _status(self, code: HTTPStatus, headers: dict[str, str] | None = None, with_body: bool = True) -> None:
        self.send_response(code)
        text = f"{code.value} {code.phrase}\n".encode() if with_body else b""
        extra = {"Content-Type": "text/plain; charset=utf-8", "Content-Length": str(len(text))} if with_body else {}
        self._headers({**(headers or {}), **extra})
        if self.command != "HEAD" and text:
            self.wfile.write(text)

    def _headers(self, headers: dict[str, str]) -> None:
        for key, value in {**headers, "X-Content-Type-Options": "nosniff"}.items():
            self.send_header(key, value)
        self.end_headers()

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        if self.server.options.log_requests:
            log.info("%s %s %s", self.command, self.path, getattr(code, "value", code))

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - http.server's signature
        log.debug("%s: " + format, self.address_string(), *args)


def _matches(if_none_match: str | None, etag: str) -> bool:
    if not if_none_match:
        return False
    tags = [t.strip().removeprefix("W/") for t in if_none_match.split(",")]
    return "*" in tags or etag in tags


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address: tuple[str, int], dataset: DatasetFiles, assets: Path, options: ServeOptions):
        self.dataset, self.assets, self.options = dataset, assets, options
        super().__init__(address, _Handler)

    def handle_error(self, request, client_address) -> None:
        if not isinstance(sys.exc_info()[1], _DISCONNECTS):
            log.exception("serve: error answering %s", client_address)


class _Server6(_Server):
    address_family = socket.AF_INET6


def make_server(dataset: str | Path, options: ServeOptions | None = None,
                assets: str | Path | None = None) -> ThreadingHTTPServer:
    """A bound server for ``dataset`` (folder or manifest.json) and the viewer in ``assets``
    (default: the built ``online_viewer/web/dist``); call ``serve_forever()`` / ``shutdown()``."""
    options = options or ServeOptions()
    if assets is None:
        from online_viewer.web_assets import web_dist

        assets = web_dist()
    assets = Path(assets).resolve()
    if not (assets / "index.html").is_file():
        raise InputError(assets, "no index.html here (not a built web viewer)")
    files = DatasetFiles(dataset)
    if not is_loopback(options.host):
        log.warning("serve: listening on %r, not a loopback address: anyone who can reach this machine "
                    "can read the dataset", options.host)
    cls = _Server6 if ":" in options.host else _Server
    try:
        return cls((options.host, options.port), files, assets, options)
    except OSError as exc:
        raise MrgridError(f"serve: cannot listen on {options.host}:{options.port}: {exc.strerror or exc}") from None


def serve(dataset: str | Path, options: ServeOptions | None = None, assets: str | Path | None = None,
          ready: Callable[[tuple[str, int]], None] | None = None) -> None:
    """Serve until Ctrl-C (or ``shutdown()``); ``ready`` gets the bound (host, port) once listening."""
    server = make_server(dataset, options, assets)
    host, port = server.server_address[:2]
    shown = f"[{host}]" if ":" in str(host) else host
    print(f"serve: http://{shown}:{port}/ (dataset {server.dataset.root}; Ctrl-C stops)", flush=True)
    if ready is not None:
        ready((str(host), int(port)))
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C stops, also when started as a shell's background job (which inherits SIGINT ignored)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
