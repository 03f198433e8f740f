"""``mrgrid demo``: the main job on the bundled demo site, end to end.

Generates the demo heritage site (unless the folder already holds one made with the
same size and seed), then runs every available pipeline step in order with
``mrgrid run`` semantics: complete steps are skipped, interrupted ones resume. This is
what ``./bootstrap.sh demo`` runs on a fresh machine.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="generate the demo heritage site and run the whole pipeline on it",
        description="Generate the bundled demo site (reused if --out already holds one of the same "
        "size and seed) and run every available pipeline step on it, skipping complete steps.",
    )
    p.add_argument("--size", default="small", choices=["tiny", "small", "paper"],
                   help="demo-site preset (default small: ≈24 captures, 5×5 grid)")
    p.add_argument("--out", type=Path, help="project folder (default: demo/<size>)")
    p.add_argument("--seed", type=int, default=0, help="demo-site seed (default 0)")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto")
    p.add_argument("--flythrough-seconds", type=float, default=4.0,
                   help="length of the fly-through rendered from the online dataset (0: none)")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    from mrgrid.progress import Progress
    from mrgrid.project import Project
    from mrgrid.steps import run_pipeline
    from operators.demo_site import existing_site, preset, run_demo_site

    out: Path = args.out or Path("demo") / args.size
    options = preset(args.size, seed=args.seed)
    if existing_site(out, options):
        print(f"reusing the demo site in {out}")
    else:
        options.check(out)
        with Progress("demo-site", options.n_captures + 3, mode=args.progress) as progress:
            result = run_demo_site(out, options, progress)
        print(f"generated the {args.size} demo site in {out} ({result.seconds:.0f} s)")
    project = Project(out)
    events = run_pipeline(project, progress_mode=args.progress)
    for e in events:
        print(f"  {e.step:14s} {e.action:12s} {e.detail}")
    print(f"reports: {out / 'reports'}   online dataset: {out / 'online'}")
    if args.flythrough_seconds > 0 and (out / "online" / "manifest.json").is_file():
        video = render_flythrough(project, args.flythrough_seconds, args.progress)
        print(f"fly-through: {video}   (interactive: mrgrid view {out / 'online'})")
    return 0


def render_flythrough(project, seconds: float, progress_mode: str = "auto") -> Path:
    """Render an orbit over the grid from the online dataset to ``reports/flythrough.mp4``."""
    from mrgrid.progress import Progress
    from online_viewer.camera import orbit_path
    from online_viewer.headless import render_path

    grid = project.load().grid
    lo, hi = grid.bounds()
    centre = (lo + hi) / 2
    radius = max(float(np.max(hi[:2] - lo[:2])) / 2 * 0.8, 1.0)
    path = orbit_path(centre[:2], radius, float(centre[2]), seconds=seconds, fps=15.0)
    video = project.path("reports", "flythrough.mp4")
    with Progress("flythrough", 0, mode=progress_mode) as prog:
        render_path(project.path("online"), path, video, progress=prog)
    return video
