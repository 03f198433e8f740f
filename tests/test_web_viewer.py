"""The web viewer (WebGL2) in headless Chromium, against the desktop viewer (EGL).

Needs the system Chromium (Debian's ``chromium``; ``./bootstrap.sh`` installs it), Playwright's
Python package and node/npm to build the bundle (``online_viewer.web_assets.build_web``, rebuilt
when stale). Agreement is measured at the same pose and size: mean |Δ| ≤ 1.5 codes and
99th percentile ≤ 8 (issue targets), on the tiny demo site's dataset and on synthetic 2D
and 3D grids (the 8-view programs).
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mrgrid.grid import GridSpec
from online_viewer.camera import Camera, CameraPath, Keyframe
from tests.helpers.synth_dataset import make_dataset

pytestmark = pytest.mark.gl

W, H = 320, 180
GRID = GridSpec((0.0, 0.0), (20.0, 20.0), (3, 3), (50.0,))
GRID3 = GridSpec((0.0, 0.0), (20.0, 20.0), (2, 2), (30.0, 50.0))


@pytest.fixture(scope="module")
def browser():
    pytest.importorskip("playwright.sync_api")
    from online_viewer.web_assets import build_web
    from online_viewer.web_browser import chromium_path

    build_web()
    chromium_path()
    return True


def desktop(dataset, cams):
    """The desktop viewer's frames of ``cams`` (EGL), every neighbour resident."""
    from online_viewer.dataset import ViewerDataset
    from online_viewer.gl import offscreen_target, read_rgb
    from online_viewer.headless import create_context
    from online_viewer.options import ViewerOptions
    from online_viewer.renderer import Renderer

    ctx = create_context()
    r = Renderer(ctx, ViewerDataset.open(dataset), ViewerOptions(width=W, height=H))
    t = offscreen_target(ctx, (W, H))
    out = []
    try:
        for cam in cams:
            r.render(cam, t)
            r.cache.wait_idle()
            info = r.render(cam, t)
            out.append((read_rgb(t), [(i, w) for i, w in info.blend]))
    finally:
        r.release()
        t.release()
        ctx.release()
    return out


def web(dataset, cams, **params):
    from online_viewer.web_browser import web_session

    out = []
    with web_session(dataset) as s:
        s.open(W, H, **params)
        for cam in cams:
            h, p, r = cam.hpr_deg()
            s.pose(cam.position, h, p, r, cam.fov_y_deg)
            info = s.settle()
            out.append((s.pixels(), [(i, w) for i, w in info["blend"]]))
        assert not s.messages(), s.messages()
    return out


def agreement(dataset, cams):
    stats = []
    for (a, ba), (b, bb) in zip(desktop(dataset, cams), web(dataset, cams), strict=True):
        assert [i for i, _ in ba] == [i for i, _ in bb] and np.allclose([w for _, w in ba], [w for _, w in bb], atol=1e-6)
        d = np.abs(a.astype(int) - b.astype(int))
        stats.append((float(d.mean()), float(np.percentile(d, 99)), len(ba)))
    print("mean |Δ|, p99, neighbours:", stats)
    return stats


@pytest.mark.blender
def test_agrees_with_the_desktop_viewer_on_the_tiny_demo_dataset(browser, tiny_demo_run):
    project = tiny_demo_run.project
    ds = project / "online"
    grid = json.loads((ds / "manifest.json").read_text())["grid"]
    (x0, y0), (dx, dy) = grid["origin"], grid["spacing"]
    z = grid["levels"][0]
    cams = [Camera.looking([x0 + dx, y0 + dy, z], 30, -20),                    # a grid point
            Camera.looking([x0 + 0.5 * dx, y0 + 0.5 * dy, z], 200, -25),       # mid-cell
            Camera.looking([x0 + dx, y0 + 0.37 * dy, z], 95, -15),             # on a cell edge
            Camera.looking([x0, y0, z], 45, -30)]                              # the grid's corner
    for mean, p99, _ in agreement(ds, cams):
        assert mean <= 1.5 and p99 <= 8


def test_agrees_on_synthetic_2d_and_3d_grids(browser, tmp_path):
    """Also the browser's own depth decoders: webp-log12 (createImageBitmap), png16-linear (fast-png)."""
    ds2 = make_dataset(tmp_path / "d2", GRID, face_size=64, colour_encoding="webp-srgb8", depth_encoding="webp-log12")
    s2 = agreement(ds2, [Camera.looking([13.0, 7.0, 50.0], 40, -30), Camera.looking([20.0, 20.0, 50.0], 220, -40)])
    ds3 = make_dataset(tmp_path / "d3", GRID3, face_size=32, variants=("mr",), depth_encoding="png16-linear")
    s3 = agreement(ds3, [Camera.looking([6.0, 13.0, 41.0], 60, -35), Camera.looking([10.0, 10.0, 30.0], 10, -20)])
    assert s3[0][2] == 8  # the 8-view trilinear program ran
    for mean, p99, _ in s2 + s3:
        assert mean <= 1.5 and p99 <= 8


def test_no_pop_crossing_cells(browser, tmp_path):
    ds = make_dataset(tmp_path / "d", GRID, face_size=64)
    path = CameraPath((Keyframe(0.0, (2.0, 12.0, 50.0), 90.0, -30.0), Keyframe(2.0, (38.0, 27.0, 50.0), 90.0, -30.0)),
                      60.0, 15.0)
    from online_viewer.web_browser import web_session

    with web_session(ds) as s:
        s.open(W, H)
        res = s.eval("([p, f]) => window.mrgrid.pathDiffs(p, f)", [path.to_dict(), 15.0])
    diffs, cells = np.array(res["diffs"]), [tuple(c) for c in res["cells"]]
    crossings = [n for n in range(1, len(cells)) if cells[n] != cells[n - 1]]
    assert crossings, "the path must cross a cell boundary"
    med = float(np.median(diffs))
    worst = max(diffs[n - 1] for n in crossings)
    print(f"median frame change {med:.3f}, worst at a crossing {worst:.3f} ({len(crossings)} crossings)")
    assert worst <= 1.5 * med


def data_requests(urls):
    return sorted(u.split("/data/", 1)[1] for u in urls if "/data/" in u)


def test_network_fetches_only_what_the_pose_needs(browser, tmp_path):
    ds = make_dataset(tmp_path / "d", GRID, face_size=32)
    from online_viewer.web_browser import web_session

    with web_session(ds) as s:
        s.open(W, H, pos="20,20,50", hpr="0,-20,0")  # a grid point: its own view only
        opened = data_requests(s.requests)
        s.settle()
        at_point = data_requests(s.requests)
        s.pose([10.0, 30.0, 50.0], 0, -20)  # mid-cell of points 3, 4, 6, 7
        s.settle()
        mid = data_requests(s.requests)
    assert opened == ["live.json", "manifest.json", "mesh.glb"]  # live.json looked for once (a 404 here)
    assert at_point == sorted(opened + ["points/p0004.depth.png", "points/p0004.mr.colour.png"])
    new = sorted(set(mid) - set(at_point))
    assert new == sorted(f"points/p{i:04d}.{k}" for i in (3, 6, 7) for k in ("depth.png", "mr.colour.png"))


def test_bounded_memory_over_a_41x41_fly_through(browser, tmp_path):
    from online_viewer.replicate import replicate_dataset
    from online_viewer.web_browser import web_session

    src = make_dataset(tmp_path / "src", GRID, face_size=32, variants=("mr",))
    big = replicate_dataset(src, tmp_path / "big", (41, 41))
    path = CameraPath((Keyframe(0.0, (0.5, 0.5, 50.0), 45.0, -20.0), Keyframe(8.0, (39.5, 39.5, 50.0), 45.0, -20.0)))
    with web_session(big.parent) as s:
        s.open(W, H, slots=16)
        first = s.eval("p => window.mrgrid.fly(p, {speedup: 1, maxFrames: 60})", path.to_dict())
        rest = s.eval("p => window.mrgrid.fly(p, {speedup: 1})", path.to_dict())
        views = s.eval("window.mrgrid.app.viewer.store.views.size")
    st = rest["stats"]
    print({k: st["store"][k] for k in ("requested", "decoded", "cancelled", "uploads")}, "heap", st["heapBytes"],
          "frames", rest["frames"], "waiting", rest["waitingFrames"])
    assert st["resident"] <= st["slots"] == 16
    assert views <= 16 + 8 + 4  # slots + ready queue + in flight
    assert st["store"]["requested"] > 41  # it streamed along the diagonal
    if st["heapBytes"]:
        assert st["heapBytes"] < max(3 * first["stats"]["heapBytes"], 64 * 2**20)


def test_bad_data_shows_a_message_and_keeps_running(browser, tmp_path):
    from playwright.sync_api import Error as PageError

    from online_viewer.web_browser import web_session

    ds = make_dataset(tmp_path / "d", GRID, face_size=32, colour_encoding="webp-srgb8")
    root = ds.parent
    (root / "points" / "p0004.depth.png").unlink()            # a 404 point file
    bad = root / "points" / "p0001.mr.colour.webp"             # a corrupt WebP of the recorded size
    bad.write_bytes(b"RIFF" + bytes(bad.stat().st_size - 4))
    with web_session(ds) as s:
        s.open(W, H, pos="20,20,50")
        info = s.settle()
        assert info["blend"] and all(i != 4 for i, _ in info["blend"])  # renormalised over the neighbours
        s.pose([20.0, 0.0, 50.0])
        info = s.settle()
        assert all(i != 1 for i, _ in info["blend"])
        text = s.messages()
        assert "p0004.depth.png: HTTP 404" in text and "p0001.mr.colour.webp: cannot decode" in text
        assert s.pixels().mean() > 5  # still drawing

    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    m = json.loads((broken / "manifest.json").read_text())
    m["version"] = "2.0"
    (broken / "manifest.json").write_text(json.dumps(m))
    with web_session(broken) as s:
        with pytest.raises(PageError, match="unsupported format version"):  # mrgrid.ready rejects
            s.open(W, H)
        assert "unsupported format version '2.0'" in s.messages()
    with web_session(broken) as s:  # the page pointed at a manifest that is not there
        with pytest.raises(PageError, match="HTTP 404"):
            s.open(W, H, manifest="data/elsewhere/manifest.json")
        assert "elsewhere/manifest.json: HTTP 404" in s.messages()


def test_use_keys_mouse_touch_hud_variant_toggle_screenshot_and_paths(browser, tmp_path):
    from online_viewer.web_browser import web_session

    ds = make_dataset(tmp_path / "d", GRID, face_size=32)
    path = CameraPath((Keyframe(0.0, (2.0, 3.0, 50.0), 10.0, -20.0), Keyframe(1.5, (30.0, 8.0, 50.0), 80.0, -35.0, 5.0),
                       Keyframe(4.0, (35.0, 36.0, 50.0), 200.0, -10.0)))
    with web_session(ds) as s:
        s.open(W, H)
        for t in (0.0, 0.7, 1.5, 2.9, 4.0):  # the same path format and sampling as the desktop's
            got = s.eval("([p, t]) => window.mrgrid.samplePath(p, t)", [path.to_dict(), t])
            cam = path.sample(t)
            assert np.allclose(got["position"], cam.position, atol=1e-9)
            assert np.allclose(np.array(got["hpr"]), np.array(cam.hpr_deg()), atol=1e-6)
        s.open(W, H, auto=1, pos="20,20,50", hpr="0,-85,0")  # straight down onto the box
        s.page.wait_for_function("window.mrgrid.app.viewer.info.blend.length > 0 && window.mrgrid.app.viewer.store.idle()")
        mr = s.pixels()
        s.page.focus("#view")
        s.page.keyboard.press("KeyM")
        assert s.eval("window.mrgrid.app.viewer.variant") == "real"
        s.page.wait_for_function("window.mrgrid.app.viewer.store.resident('4:real')")
        assert "points/p0004.real.colour.png" in " ".join(s.requests)
        assert np.abs(s.pixels().astype(int) - mr).mean() > 1  # the box is gone in the real world
        s.page.keyboard.down("KeyW")
        s.page.wait_for_timeout(500)
        s.page.keyboard.up("KeyW")
        assert s.eval("window.mrgrid.app.viewer.camera.position[1]") > 25  # heading north: +y
        s.page.wait_for_timeout(300)
        hud = s.page.inner_text("#hud")
        assert "pos " in hud and "cell " in hud and "fps" in hud and "Real only" in hud
        h0 = s.eval("window.mrgrid.app.controls.heading")
        box = s.page.locator("#view").bounding_box()
        s.page.mouse.move(box["x"] + 100, box["y"] + 90)
        s.page.mouse.down()
        s.page.mouse.move(box["x"] + 150, box["y"] + 90, steps=5)
        s.page.mouse.up()
        assert s.eval("window.mrgrid.app.controls.heading") == pytest.approx(h0 - 50 * 0.2)  # drag right: turn
        y0 = s.eval("window.mrgrid.app.viewer.camera.position[1]")
        s.eval("""() => { const c = document.getElementById('view');  // two fingers dragged up: forward
            const ev = (type, id, y) => c.dispatchEvent(new PointerEvent(type, {pointerId: id, pointerType: 'touch',
                clientX: 100 + 40 * id, clientY: y, bubbles: true}));
            ev('pointerdown', 11, 150); ev('pointerdown', 12, 150);
            for (let y = 145; y >= 60; y -= 5) { ev('pointermove', 11, y); ev('pointermove', 12, y); }
            ev('pointerup', 11, 60); ev('pointerup', 12, 60); }""")
        s.page.wait_for_timeout(300)
        assert s.eval("window.mrgrid.app.viewer.camera.position[1]") > y0 + 0.5
        with s.page.expect_download() as shot:
            s.page.click("#btn-shot")
        assert shot.value.suggested_filename.endswith(".png")


def test_export_web_works_from_a_plain_static_server(browser, tmp_path):
    """export-web's folder needs no server code: Python's own http.server serves it."""
    import functools
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    from mrgrid.cli import main
    from online_viewer.web_browser import WebSession, chromium

    ds = make_dataset(tmp_path / "d", GRID, face_size=32, colour_encoding="webp-srgb8")
    out = tmp_path / "site"
    assert main(["export-web", str(ds.parent), str(out), "--progress", "none"]) == 0
    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(out)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with chromium() as b:
            s = WebSession(b, f"http://127.0.0.1:{server.server_address[1]}")
            s.open(W, H, pos="10,10,50", hpr="45,-40,0")
            assert len(s.settle()["blend"]) == 4 and s.pixels().std() > 5 and not s.messages()
    finally:
        server.shutdown()
        server.server_close()
