"""Headless rendering through EGL: a camera path to PNG frames or an mp4 video.

``render_path`` opens the dataset, creates a standalone EGL context (no display; it has
no default framebuffer, so every frame is drawn into an offscreen RGBA8 + depth
framebuffer), samples the path at its frame rate and writes each frame atomically:
``DIR/frame_00000.png`` … (row 0 = top), or one ``.mp4`` (H.264 through imageio-ffmpeg,
written to a temporary file beside the target and renamed when complete). Every frame
waits for its views (no streaming shortcuts), so the same path gives the same frames.
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrgrid.atomic import atomic_path, write_bytes
from mrgrid.errors import InputError, MrgridError
from mrgrid.progress import Progress

from .camera import CameraPath
from .dataset import ViewerDataset
from .options import ViewerOptions

log = logging.getLogger("mrgrid.viewer")


@dataclass
class RenderResult:
    """What ``render_path`` wrote."""

    out: Path
    frames: int
    seconds: float
    files: list[Path] = field(default_factory=list)


def create_context():
    """A standalone OpenGL ≥ 4.0 context through EGL (Mesa llvmpipe on a machine without GPU)."""
    import moderngl

    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # noqa: BLE001 - report the cause in one line
        raise MrgridError(f"cannot create an OpenGL context through EGL: {exc}") from exc
    if ctx.version_code < 400:
        raise MrgridError(f"the viewer needs OpenGL 4.0, this context has {ctx.version_code}")
    return ctx


def png_bytes(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


def render_path(dataset: str | Path, path: CameraPath, out: str | Path, options: ViewerOptions | None = None,
                progress: Progress | None = None, fps: float | None = None, mode: str = "ibr") -> RenderResult:
    """Render ``path`` of ``dataset`` to a frames folder or an ``.mp4`` file (module docstring)."""
    import time

    from .gl import offscreen_target, read_rgb
    from .renderer import Renderer

    options = (options or ViewerOptions()).checked()
    out = Path(out)
    video = out.suffix.lower() == ".mp4"
    if video and (options.width % 2 or options.height % 2):
        raise InputError(out, f"an H.264 video needs an even width and height, got {options.width}×{options.height}")
    times = path.frame_times(fps)
    progress = progress or Progress.silent("render", len(times))
    progress.set_total(len(times))
    t0 = time.perf_counter()
    ds = ViewerDataset.open(dataset)
    ctx = create_context()
    renderer = Renderer(ctx, ds, options)
    target = offscreen_target(ctx, (options.width, options.height))
    files: list[Path] = []
    try:
        frames = (_frame(renderer, target, path, t, mode, read_rgb) for t in times)
        if video:
            files.append(_write_video(out, frames, fps or path.fps, progress))
        else:
            out.mkdir(parents=True, exist_ok=True)
            for n, rgb in enumerate(frames):
                files.append(write_bytes(out / f"frame_{n:05d}.png", png_bytes(rgb)))
                progress.advance(note=files[-1].name)
    finally:
        renderer.release()
        target.release()
        ctx.release()
    return RenderResult(out, len(times), time.perf_counter() - t0, files)


def _frame(renderer, target, path: CameraPath, t: float, mode: str, read_rgb) -> np.ndarray:
    renderer.render(path.sample(float(t)), target, mode=mode, dt=1.0 / path.fps, time_s=float(t))
    return read_rgb(target)


def _write_video(out: Path, frames, fps: float, progress: Progress) -> Path:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InputError(out, "writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                              "or give a folder to write PNG frames") from None
    with atomic_path(out) as tmp:
        writer = None
        try:
            for rgb in frames:
                if writer is None:
                    h, w = rgb.shape[:2]
                    writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=fps, codec="libx264",
                                                         pix_fmt_out="yuv420p", quality=8,
                                                         macro_block_size=1, ffmpeg_log_level="error")
                    writer.send(None)
                writer.send(np.ascontiguousarray(rgb))
                progress.advance()
        finally:
            if writer is not None:
                writer.close()
    return out
