"""``mrgrid serve`` / ``mrgrid export-web``: URL layout, MIME types, caching, refusals, export.

The server runs in a thread on port 0 against a small synthetic dataset and a fake
viewer build (``index.html``, a script, a style sheet); requests go through raw sockets
or ``http.client`` so that paths reach the server exactly as written.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from mrgrid.cli.main import build_parser, main
from mrgrid.dataset import manifest_file_refs, read_manifest
from mrgrid.errors import InputError, MrgridError
from mrgrid.grid import GridSpec
from online_viewer import web_assets
from online_viewer.web_export import ExportWebOptions, export_web
from online_viewer.web_serve import ServeOptions, make_server, request_path
from tests.helpers.synth_dataset import make_dataset, tree_snapshot

ROOT = Path(__file__).resolve().parents[1]
GRID = GridSpec(origin=(-10.0, -10.0), spacing=(20.0, 20.0), counts=(2, 2), levels=(50.0,))
SECRET = b"TOP-SECRET-OUTSIDE"
INDEX = b"<!doctype html><title>mrgrid</title><script type=module src=app.js></script>"


@pytest.fixture(scope="module")
def master(tmp_path_factory) -> Path:
    """A valid dataset (2×2 grid, point 3 missing, with a mesh); copied before changes."""
    return make_dataset(tmp_path_factory.mktemp("ds") / "ds", GRID, face_size=8, missing=(3,)).parent


@pytest.fixture
def site(master, tmp_path) -> tuple[Path, Path]:
    """(dataset copy, fake viewer build), with an unlisted file and a secret beside them."""
    ds = Path(shutil.copytree(master, tmp_path / "ds"))
    (ds / "notes.txt").write_text("not listed")
    (ds / "points" / "unlisted.png").write_bytes(b"\x89PNG unlisted")
    (tmp_path / "secret.txt").write_bytes(SECRET)
    assets = tmp_path / "assets"
    (assets / "sub").mkdir(parents=True)
    (assets / "index.html").write_bytes(INDEX)
    (assets / "app.js").write_text("console.log('hi');\n")
    (assets / "sub" / "style.css").write_text("body{}\n")
    (assets / ".env").write_text("hidden")
    return ds, assets


@contextlib.contextmanager
def running(ds: Path, assets: Path, **options):
    server = make_server(ds, ServeOptions(port=0, **options), assets)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        yield server.server_address[1]
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


@pytest.fixture
def port(site):
    with running(*site) as p:
        yield p


def get(port: int, path: str, method: str = "GET", headers: dict | None = None):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request(method, path, headers=headers or {})
    resp = conn.getresponse()
    body = resp.read()
    conn.close()
    return resp, body


def raw(port: int, target: bytes, method: bytes = b"GET") -> tuple[int, bytes]:
    """(status, whole reply) of a request whose target is sent byte for byte."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(method + b" " + target + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        reply = b""
        while chunk := s.recv(65536):
            reply += chunk
    return int(reply.split(b" ", 2)[1]), reply


def listed(ds: Path) -> set[str]:
    return {ref.path for _, _, ref in manifest_file_refs(read_manifest(ds))}


# ------------------------------------------------------------------- serving
def test_index_and_assets(port):
    for path in ("/", "/index.html", "/?x=1"):
        resp, body = get(port, path)
        assert resp.status == 200 and body == INDEX
        assert resp.getheader("Content-Type") == "text/html; charset=utf-8"
        assert resp.getheader("Cache-Control") == "no-cache"
        assert resp.getheader("X-Content-Type-Options") == "nosniff"
    resp, body = get(port, "/app.js")
    assert resp.status == 200 and resp.getheader("Content-Type") == "text/javascript; charset=utf-8"
    resp, body = get(port, "/sub/style.css")
    assert resp.status == 200 and resp.getheader("Content-Type") == "text/css" and body == b"body{}\n"
    for path in ("/missing.js", "/sub", "/sub/", "/.env"):
        assert get(port, path)[0].status == 404, path


def test_manifest_points_and_mesh(site, port):
    ds, _ = site
    resp, body = get(port, "/data/manifest.json")
    assert resp.status == 200 and body == (ds / "manifest.json").read_bytes()
    assert resp.getheader("Content-Type") == "application/json"
    assert resp.getheader("Cache-Control") == "no-cache"
    refs = manifest_file_refs(read_manifest(ds))
    point = next(ref for _, role, ref in refs if role == "colour")
    resp, body = get(port, f"/data/{point.path}")
    assert resp.status == 200 and resp.getheader("Content-Type") == "image/png"
    assert int(resp.getheader("Content-Length")) == point.bytes == len(body)
    assert body == (ds / point.path).read_bytes()
    resp, body = get(port, "/data/mesh.glb")
    assert resp.status == 200 and resp.getheader("Content-Type") == "model/gltf-binary"
    assert body == (ds / "mesh.glb").read_bytes()


def test_head_sends_headers_only(site, port):
    ds, _ = site
    resp, body = get(port, "/data/mesh.glb", method="HEAD")
    assert resp.status == 200 and body == b""
    assert int(resp.getheader("Content-Length")) == (ds / "mesh.glb").stat().st_size
    status, reply = raw(port, b"/data/mesh.glb", b"HEAD")
    assert status == 200 and reply.endswith(b"\r\n\r\n")  # nothing after the headers


def test_etag_gives_304_and_changes_with_the_file(site, port):
    ds, _ = site
    resp, _ = get(port, "/data/mesh.glb")
    etag = resp.getheader("ETag")
    assert etag.startswith('"') and etag.endswith('"')
    for header in (etag, f'"other", {etag}', f"W/{etag}", "*"):
        resp, body = get(port, "/data/mesh.glb", headers={"If-None-Match": header})
        assert resp.status == 304 and body == b"" and resp.getheader("ETag") == etag
    assert get(port, "/data/mesh.glb", headers={"If-None-Match": '"stale"'})[0].status == 200
    st = (ds / "mesh.glb").stat()
    os.utime(ds / "mesh.glb", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    resp, _ = get(port, "/data/mesh.glb", headers={"If-None-Match": etag})
    assert resp.status == 200 and resp.getheader("ETag") != etag


def test_unlisted_files_and_folders_are_404(port):
    for path in ("/data/notes.txt", "/data/points/unlisted.png", "/data/points", "/data/points/", "/data/",
                 "/data", "/data/nope.png"):
        assert get(port, path)[0].status == 404, path


TRAVERSALS = [
    b"/../secret.txt", b"/data/../../secret.txt", b"/data/../manifest.json", b"/data/points/../manifest.json",
    b"/%2e%2e/secret.txt", b"/data/%2e%2e/%2e%2e/secret.txt", b"/data/%2E%2E%2F%2E%2E%2Fsecret.txt",
    b"/data/%252e%252e/%252e%252e/secret.txt", b"/%252e%252e%252fsecret.txt",
    b"/data/..%5c..%5csecret.txt", b"/data\\..\\..\\secret.txt", b"/data/points\\..\\manifest.json",
    b"//etc/passwd", b"/data//etc/passwd", b"/data/%2Fetc%2Fpasswd", b"///etc/passwd",
    b"/data/./manifest.json", b"/./index.html", b"/data/manifest.json%00", b"/data/manifest.json\x00",
    b"/data/%00", b"/data/C:%5cWindows", b"/data/c:/x", b"/data/mesh.glb%0a", b"/%ff%fe",
    b"http://127.0.0.1/etc/passwd", b"*", b"/..", b"/data/..", b"/%2e%2e",
]


def test_traversal_variants_are_404(site, port):
    ds, _ = site
    for target in [*TRAVERSALS, f"/data/{ds.parent / 'secret.txt'}".encode(),
                   f"/data/..%2f..%2f{ds.parent.name}%2fsecret.txt".encode()]:
        status, reply = raw(port, target)
        assert status == 404, target
        assert SECRET not in reply and b"Traceback" not in reply


@pytest.mark.parametrize("path", ["/../secret.txt", "/data/%2e%2e/secret.txt", "/data//etc/passwd"])
def test_traversal_through_http_client_is_404(port, path):
    resp, body = get(port, path)
    assert resp.status == 404 and SECRET not in body


def test_symlinks_out_of_the_folders_are_404(site):
    ds, assets = site
    outside = ds.parent / "secret.txt"
    (ds / "link.txt").symlink_to(outside)
    (assets / "leak.js").symlink_to(outside)
    (assets / "outdir").symlink_to(ds.parent)
    point = next(p for p in sorted(listed(ds)) if p.endswith(".png"))
    shutil.copy(ds / point, ds.parent / "copy.png")
    (ds / point).unlink()
    (ds / point).symlink_to(ds.parent / "copy.png")  # listed, same bytes, but outside
    (ds / "inside.png").symlink_to(ds / "mesh.glb")
    with running(ds, assets) as port:
        for path in ("/data/link.txt", f"/data/{point}", "/leak.js", "/outdir/secret.txt", "/data/inside.png"):
            resp, body = get(port, path)
            assert resp.status == 404 and SECRET not in body, path
        assert get(port, "/data/mesh.glb")[0].status == 200


def test_other_methods_are_405(port):
    for method in ("POST", "PUT", "DELETE", "PATCH", "OPTIONS"):
        resp, _ = get(port, "/data/manifest.json", method=method)
        assert resp.status == 405 and resp.getheader("Allow") == "GET, HEAD", method
    assert raw(port, b"/", b"BREW")[0] == 405


def test_manifest_reread_when_it_changes(site, port):
    ds, _ = site
    assert get(port, "/data/mesh.glb")[0].status == 200
    obj = json.loads((ds / "manifest.json").read_text())
    del obj["mesh"]
    (ds / "manifest.json").write_text(json.dumps(obj))
    assert get(port, "/data/mesh.glb")[0].status == 404
    (ds / "manifest.json").write_text("{ not json")
    resp, body = get(port, "/data/manifest.json")
    assert resp.status == 200 and body == b"{ not json"
    assert get(port, "/data/points/p0000.depth.png")[0].status == 404


def test_broken_manifest_at_start_is_served_alone(site):
    ds, assets = site
    (ds / "manifest.json").write_text('{"format": "mrgrid-dataset", "points": 3}')
    with running(ds, assets) as port:
        assert get(port, "/data/manifest.json")[1].startswith(b'{"format"')
        assert get(port, "/data/mesh.glb")[0].status == 404


def test_defaults_bind_loopback(site, caplog):
    assert ServeOptions().host == "127.0.0.1" and ServeOptions().port == 8000
    ds, assets = site
    server = make_server(ds / "manifest.json", ServeOptions(port=0), assets)
    try:
        assert server.server_address[0] == "127.0.0.1"
    finally:
        server.server_close()
    assert "loopback" not in caplog.text
    server = make_server(ds, ServeOptions(host="0.0.0.0", port=0), assets)
    server.server_close()
    assert "not a loopback address" in caplog.text


def test_bad_inputs_raise_one_line_errors(site, tmp_path):
    ds, assets = site
    with pytest.raises(InputError, match="no such manifest"):
        make_server(tmp_path / "nowhere", ServeOptions(port=0), assets)
    with pytest.raises(InputError, match="no index.html"):
        make_server(ds, ServeOptions(port=0), tmp_path)


def test_request_path():
    assert request_path("/") == "" and request_path("/a/b.js?v=1#x") == "a/b.js"
    assert request_path("/data/p%20q.png") == "data/p q.png"
    for bad in ("/../a", "/a/%2e%2e/b", "a", "/a//b", "/a\\b", "/a%5cb", "/a%00", "/a:b", "/a%7f", "/%c3"):
        assert request_path(bad) is None, bad


def test_web_dist(tmp_path, monkeypatch):
    monkeypatch.setattr(web_assets, "WEB", tmp_path / "online_viewer" / "web")
    with pytest.raises(MrgridError, match=r"not built.*npm ci && npm run build"):
        web_assets.web_dist()
    dist = tmp_path / "online_viewer" / "web" / "dist"
    dist.mkdir(parents=True)
    (dist / "index.html").write_text("x")
    assert web_assets.web_dist() == dist
    assert web_assets.is_stale()  # no bundle yet: build_web would build


def test_serve_command_end_to_end(site):
    ds, assets = site
    proc = subprocess.Popen([sys.executable, "-m", "mrgrid.cli", "serve", str(ds), "--port", "0",
                             "--assets", str(assets)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        line = proc.stdout.readline()
        assert line.startswith("serve: http://127.0.0.1:") and f"(dataset {ds.resolve()}; Ctrl-C stops)" in line
        port = int(re.match(r"serve: http://127\.0\.0\.1:(\d+)/ ", line).group(1))
        assert get(port, "/")[1] == INDEX
        proc.send_signal(signal.SIGINT)
        try:
            assert proc.wait(60) == 0  # also when this suite runs as a background job (SIGINT inherited ignored)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"serve did not stop within 60 s of Ctrl-C; stderr: {proc.communicate()[1][-2000:]}")
    finally:
        proc.kill()
        proc.communicate()


def test_serve_help_parses(capsys):
    args = build_parser().parse_args(["serve", "ds", "--host", "::1", "--port", "0"])
    assert (args.opt_host, args.opt_port) == ("::1", 0)
    with pytest.raises(SystemExit) as exc:
        main(["serve", "--help"])
    assert exc.value.code == 0 and "--port" in capsys.readouterr().out


# ------------------------------------------------------------------- export
def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def test_export_writes_viewer_and_listed_files(site, tmp_path):
    ds, assets = site
    out = export_web(ds, tmp_path / "site", assets=assets)
    assert _files(out) == {"index.html", "app.js", "sub/style.css", "data/manifest.json"} | {
        f"data/{p}" for p in listed(ds)}
    assert (out / "data" / "manifest.json").read_bytes() == (ds / "manifest.json").read_bytes()
    assert all((out / "data" / p).read_bytes() == (ds / p).read_bytes() for p in listed(ds))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["assets", "ds", "secret.txt", "site"]  # no temp left


def test_export_refuses_non_empty_out_then_overwrites(site, tmp_path, capsys):
    ds, assets = site
    out = tmp_path / "site"
    out.mkdir()
    (out / "old.txt").write_text("old")
    before = tree_snapshot(out)
    assert main(["export-web", str(ds), str(out), "--assets", str(assets), "--progress", "none"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "--overwrite" in err[0]
    assert tree_snapshot(out) == before
    assert main(["export-web", str(ds), str(out), "--assets", str(assets), "--progress", "none",
                 "--overwrite"]) == 0
    assert not (out / "old.txt").exists() and (out / "index.html").read_bytes() == INDEX
    assert (out / "data" / "mesh.glb").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["assets", "ds", "secret.txt", "site"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert export_web(ds, empty, assets=assets) == empty and (empty / "index.html").is_file()


def test_export_refuses_damaged_dataset_and_overlaps(site, tmp_path):
    ds, assets = site
    (ds / "mesh.glb").write_bytes(b"truncated")
    with pytest.raises(InputError, match="mesh.glb"):
        export_web(ds, tmp_path / "site", assets=assets)
    assert not (tmp_path / "site").exists()
    export_web(ds, tmp_path / "site", ExportWebOptions(verify=False), assets=assets)
    with pytest.raises(InputError, match="overlaps the dataset"):
        export_web(ds, tmp_path, ExportWebOptions(overwrite=True, verify=False), assets=assets)
    with pytest.raises(InputError, match="overlaps the web viewer"):
        export_web(ds, assets / "out", ExportWebOptions(verify=False), assets=assets)
    assert (ds / "manifest.json").is_file() and (assets / "index.html").is_file()
