"""``mrgrid render DATASET --path PATH.json --out DIR|VIDEO.mp4`` and ``mrgrid view DATASET``.

``render`` draws a camera path (recorded in the viewer window or written by hand, see
docs/viewer.md) offscreen through EGL at 1280 × 720 by default, to PNG frames in a
folder or to an H.264 ``.mp4``. ``view`` opens the interactive window (needs a display;
Xvfb works). Both take the viewer options (``online_viewer.options.ViewerOptions``) as
flags. moderngl is imported inside the handlers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrgrid.options import add_options_arguments, options_from_args
from mrgrid.progress import Progress


def _viewer_options_class():
    from online_viewer.options import ViewerOptions

    return ViewerOptions


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="render a camera path of a dataset to PNG frames or an mp4 (headless, EGL)",
                       description="Render a camera path (JSON keyframes) through the online viewer's blend, "
                       "offscreen through EGL, to PNG frames in a folder or to an H.264 .mp4.")
    p.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    p.add_argument("--path", required=True, type=Path, metavar="PATH.json", help="camera path (mrgrid-camera-path)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR|VIDEO.mp4",
                   help="a folder for frame_00000.png …, or a file ending in .mp4")
    p.add_argument("--fps", type=float, help="frame rate (default: the path's)")
    p.add_argument("--mode", choices=["ibr", "simple"], default="ibr",
                   help="ibr: the view blend; simple: the untextured smooth-shaded mesh")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
    add_options_arguments(p, _viewer_options_class(), "viewer options")
    p.set_defaults(func=_render)

    v = sub.add_parser("view", help="fly through a dataset in an interactive window",
                       description="Open the interactive viewer (WASD + mouse, see docs/viewer.md). "
                       "Needs a display (X11; Xvfb works).")
    v.add_argument("dataset", metavar="DATASET", help="a dataset folder or its manifest.json")
    v.add_argument("--path", type=Path, metavar="PATH.json", help="a camera path to play with P")
    v.add_argument("--record-dir", type=Path, default=Path("."), help="where R writes recorded camera paths")
    v.add_argument("--screenshot-dir", type=Path, default=Path("."), help="where F12 writes screenshots")
    v.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "Z"), help="start position (ENU metres)")
    v.add_argument("--heading", type=float, default=0.0, help="start heading, degrees from north")
    v.add_argument("--window", default="glfw", help="moderngl-window backend (glfw, pyglet, …)")
    v.add_argument("--exit-after", type=float, help="close the window after this many seconds (tests)")
    add_options_arguments(v, _viewer_options_class(), "viewer options")
    v.set_defaults(func=_view)


def _render(args: argparse.Namespace) -> int:
    from online_viewer.camera import CameraPath
    from online_viewer.headless import render_path

    options = options_from_args(_viewer_options_class(), args)
    path = CameraPath.read(args.path)
    with Progress("render", 0, mode=args.progress) as prog:
        result = render_path(args.dataset, path, args.out, options, prog, fps=args.fps, mode=args.mode)
    print(f"render: {result.frames} frames → {result.out} in {result.seconds:.1f} s")
    return 0


def _view(args: argparse.Namespace) -> int:
    from online_viewer.window import run_viewer

    options = options_from_args(_viewer_options_class(), args)
    return run_viewer(args.dataset, options, path=args.path, record_dir=args.record_dir,
                      screenshot_dir=args.screenshot_dir, start=args.start, heading_deg=args.heading,
                      backend=args.window, exit_after=args.exit_after)
