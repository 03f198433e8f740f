"""The interactive viewer: a moderngl-window ``WindowConfig`` flying through a dataset.

Controls (also in docs/viewer.md and on screen with H):

======================  =====================================================
W / S, A / D            forward / back, left / right (on the grid plane)
Q / E                   down / up (3D grids: through the grid volume)
mouse drag, arrow keys  look around (heading, pitch)
Shift, + / −            ×4 speed while held; speed × 1.5 / ÷ 1.5
M                       mixed reality ⇄ real only (the dataset's variants; paper Fig. 13)
V                       per-pixel visibility test on / off
N                       nearest view only on / off
B                       view blend ⇄ simple smooth-shaded mesh
H                       HUD and mini-map on / off
F12                     screenshot (PNG, without the HUD)
R                       start / stop recording a camera path (JSON, for ``mrgrid render``)
P                       play / stop the camera path (``--path``, else the last recording)
Esc                     quit
======================  =====================================================

The camera stays inside the grid's box (horizontally half a spacing beyond it): on a
2D grid it flies on the grid plane, on a 3D grid anywhere between the lowest and the
highest level.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import moderngl_window as mglw
import numpy as np

from .camera import Camera, CameraPath, keyframe_of, world_from_cam_hpr
from .options import ViewerOptions

log = logging.getLogger("mrgrid.viewer")

#: Seconds between two keyframes of a recording.
RECORD_INTERVAL_S = 0.5
#: HUD refresh interval, seconds.
HUD_INTERVAL_S = 0.1


@dataclass
class ViewerSession:
    """What ``run_viewer`` passes to the window (moderngl-window builds the window itself)."""

    dataset: Path
    options: ViewerOptions
    path: Path | None = None
    record_dir: Path = Path(".")
    screenshot_dir: Path = Path(".")
    start: tuple[float, float, float] | None = None
    heading_deg: float = 0.0
    exit_after: float | None = None
    keys_held: set = field(default_factory=set)


class ViewerWindow(mglw.WindowConfig):
    """moderngl-window application of the viewer (module docstring)."""

    gl_version = (4, 0)
    title = "mrgrid viewer"
    window_size = (1280, 720)
    aspect_ratio = None
    resizable = True
    vsync = False
    clear_color = None
    session: ViewerSession | None = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from .dataset import ViewerDataset
        from .hud import Overlay
        from .renderer import Renderer

        s = self.session
        assert s is not None, "run_viewer sets ViewerWindow.session"
        self.ds = ViewerDataset.open(s.dataset)
        self.renderer = Renderer(self.ctx, self.ds, s.options)
        grid = self.ds.grid
        lo, hi = grid.bounds()
        start = np.array(s.start) if s.start is not None else (lo + hi) / 2
        self.camera = Camera.looking(start, s.heading_deg, -15.0, fov_y_deg=s.options.fov_y_deg)
        self.heading, self.pitch = math.radians(s.heading_deg), math.radians(-15.0)
        self.speed = max(min(grid.spacing), 1.0)
        self.mode = "ibr"
        self.show_hud = True
        self.overlay = Overlay(self.ctx)
        self.held: set = set()
        self.fps = 0.0
        self._hud_t = -1.0
        self._shot_pending = False
        self.recording: list | None = None
        self._record_t0 = 0.0
        self.playing: tuple[CameraPath, float] | None = None
        self.last_path: CameraPath | None = CameraPath.read(s.path) if s.path else None
        self._shot_n = 0

    # --------------------------------------------------------------- frames
    def on_render(self, time_s: float, frame_time: float) -> None:
        dt = max(min(frame_time, 0.25), 1e-4)
        self.fps = 0.9 * self.fps + 0.1 / dt if self.fps else 1.0 / dt
        self._advance(time_s, dt)
        target = self.wnd.fbo
        self.renderer.render(self.camera, target, mode=self.mode, dt=dt)
        if self._shot_pending:
            self._screenshot(target)
        if self.show_hud:
            if time_s - self._hud_t >= HUD_INTERVAL_S:
                self._update_hud()
                self._hud_t = time_s
            self.overlay.draw(target.size)
        s = self.session
        if s is not None and s.exit_after is not None and time_s >= s.exit_after:
            self.wnd.close()

    def _advance(self, time_s: float, dt: float) -> None:
        if self.playing is not None:
            path, t0 = self.playing
            t = time_s - t0 + path.keyframes[0].t
            self.camera = path.sample(t)
            self.heading, self.pitch, _ = (math.radians(a) for a in self.camera.hpr_deg())
            if t >= path.keyframes[-1].t:
                self.playing = None
            return
        self._fly(dt)
        if self.recording is not None and time_s - self._last_key_t >= RECORD_INTERVAL_S:
            self.recording.append(keyframe_of(self.camera, time.monotonic() - self._record_t0))
            self._last_key_t = time_s

    def _fly(self, dt: float) -> None:
        keys = self.wnd.keys
        turn = 1.2 * dt
        self.heading += turn * ((keys.RIGHT in self.held) - (keys.LEFT in self.held))
        self.pitch += turn * ((keys.UP in self.held) - (keys.DOWN in self.held))
        self.pitch = float(np.clip(self.pitch, -1.55, 1.55))
        fwd = np.array([math.sin(self.heading), math.cos(self.heading), 0.0])
        right = np.array([math.cos(self.heading), -math.sin(self.heading), 0.0])
        move = (fwd * ((keys.W in self.held) - (keys.S in self.held))
                + right * ((keys.D in self.held) - (keys.A in self.held))
                + np.array([0, 0, 1.0]) * ((keys.E in self.held) - (keys.Q in self.held)))
        fast = 4.0 if self.wnd.modifiers.shift else 1.0
        pos = self.camera.position + move * self.speed * fast * dt
        self.camera = Camera(self._inside(pos), world_from_cam_hpr(self.heading, self.pitch),
                             self.camera.fov_y_deg)

    def _inside(self, pos: np.ndarray) -> np.ndarray:
        grid = self.ds.grid
        lo, hi = grid.bounds()
        margin = np.array([grid.spacing[0] / 2, grid.spacing[1] / 2, 0.0])
        return np.clip(pos, lo - margin, hi + margin)

    # ---------------------------------------------------------------- input
    def on_key_event(self, key, action, modifiers) -> None:
        keys = self.wnd.keys
        if action == keys.ACTION_RELEASE:
            self.held.discard(key)
            return
        if action != keys.ACTION_PRESS:
            return
        self.held.add(key)
        toggles = {keys.M: self._toggle_variant, keys.V: self._toggle_visibility, keys.N: self._toggle_nearest,
                   keys.B: self._toggle_mode, keys.H: self._toggle_hud, keys.F12: self._request_shot,
                   keys.R: self._toggle_record, keys.P: self._toggle_play}
        if key in toggles:
            toggles[key]()
            self._hud_t = -1.0
        elif key == keys.EQUAL:
            self.speed *= 1.5
        elif key == keys.MINUS:
            self.speed /= 1.5

    def on_mouse_drag_event(self, x: int, y: int, dx: int, dy: int) -> None:
        self.heading += dx * 0.004
        self.pitch = float(np.clip(self.pitch - dy * 0.004, -1.55, 1.55))

    def _toggle_variant(self) -> None:
        log.info("variant: %s", self.renderer.next_variant())

    def _toggle_visibility(self) -> None:
        self.renderer.visibility = not self.renderer.visibility

    def _toggle_nearest(self) -> None:
        self.renderer.nearest_only = not self.renderer.nearest_only

    def _toggle_mode(self) -> None:
        self.mode = "simple" if self.mode == "ibr" else "ibr"

    def _toggle_hud(self) -> None:
        self.show_hud = not self.show_hud

    def _request_shot(self) -> None:
        self._shot_pending = True

    def _toggle_record(self) -> None:
        if self.recording is None:
            self.recording, self._record_t0, self._last_key_t = [], time.monotonic(), -1e9
            log.info("recording a camera path")
            return
        keys, self.recording = self.recording, None
        keys.append(keyframe_of(self.camera, time.monotonic() - self._record_t0))
        keys = [k for n, k in enumerate(keys) if n == 0 or k.t > keys[n - 1].t]
        path = CameraPath(tuple(keys), self.camera.fov_y_deg)
        out = self.session.record_dir / time.strftime("path-%Y%m%d-%H%M%S.json")
        path.write(out)
        self.last_path = path
        print(f"path: {out}", flush=True)

    def _toggle_play(self) -> None:
        if self.playing is not None or self.last_path is None:
            self.playing = None
            return
        self.playing = (self.last_path, self.timer.time)

    def _screenshot(self, target) -> None:
        from mrgrid.atomic import write_bytes

        from .gl import read_rgb
        from .headless import png_bytes

        self._shot_pending = False
        folder = self.session.screenshot_dir
        while (out := folder / f"screenshot-{self._shot_n:04d}.png").exists():
            self._shot_n += 1
        write_bytes(out, png_bytes(read_rgb(target)))
        print(f"screenshot: {out}", flush=True)

    # ------------------------------------------------------------------ HUD
    def _update_hud(self) -> None:
        from .hud import hud_image

        r, info = self.renderer, self.renderer.frame
        p = self.camera.position
        h, pt, _ = self.camera.hpr_deg()
        weights = "  ".join(f"{i}:{w:.2f}" for i, w in info.blend)
        flags = (f"{'visibility' if r.visibility else 'NO visibility'}  "
                 f"{'nearest only' if r.nearest_only else 'blend'}  {self.mode}")
        rec = "  REC" if self.recording is not None else ("  PLAY" if self.playing else "")
        stats = r.cache.stats
        lines = [f"{self.fps:5.1f} fps   {r.variant}   {flags}{rec}",
                 f"pos {p[0]:.1f} {p[1]:.1f} {p[2]:.1f} m  heading {h:.0f}  pitch {pt:.0f}  speed {self.speed:.0f} m/s",
                 f"cell {info.cell}  weights {weights}" + (f"  ({info.waiting} loading)" if info.waiting else ""),
                 f"cache {stats.bytes / 2**20:.0f} MB  decoded {stats.decoded}  gpu uploads {r.slots.uploads}"]
        bad = {k.index for k in stats.bad_keys if k.variant == r.variant}
        img = hud_image(lines, self.ds.grid, p, self.heading, info.blend, bad, set(self.ds.manifest.missing_points))
        self.overlay.set_image(img)

    def on_close(self) -> None:
        self.renderer.release()
        self.overlay.release()


def run_viewer(dataset: str | Path, options: ViewerOptions, path: Path | None = None,
               record_dir: Path = Path("."), screenshot_dir: Path = Path("."),
               start: tuple[float, float, float] | None = None, heading_deg: float = 0.0,
               backend: str = "glfw", exit_after: float | None = None) -> int:
    """Open the window and run until it closes; returns the exit code."""
    options = dataclasses.replace(options.checked(), wait_for_views=False)  # the window streams: never waits
    record_dir.mkdir(parents=True, exist_ok=True)
    screenshot_dir.mkdir(parents=True, exist_ok=True)
    ViewerWindow.session = ViewerSession(Path(dataset), options, path, record_dir, screenshot_dir,
                                         tuple(start) if start else None, heading_deg, exit_after)
    ViewerWindow.window_size = (options.width, options.height)
    mglw.run_window_config(ViewerWindow, args=["--window", backend, "--size", f"{options.width}x{options.height}",
                                               "--vsync", "false"])
    return 0
