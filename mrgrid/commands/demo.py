"""``mrgrid demo``: the main job on the bundled demo site, end to end.

Generates the demo heritage site (unless the folder already holds one made with the
same size and seed), then runs every available pipeline step in order with
``mrgrid run`` semantics: complete steps are skipped, interrupted ones resume. This is
what ``./bootstrap.sh demo`` runs on a fresh machine.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ..jsonio import read_json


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
    p.set_defaults(func=_demo)


def _existing_site(out: Path, options) -> bool:
    """True when ``out`` holds a finished demo site made with exactly ``options``."""
    from ..options import options_to_dict

    site = out / "truth" / "site.json"
    if not (out / "project.json").is_file() or not site.is_file():
        return False
    if read_json(site).get("options") != options_to_dict(options):
        raise InputError(out, "holds a demo site made with other options (size or seed); "
                              "choose another --out or remove it")
    return True


def _demo(args: argparse.Namespace) -> int:
    from operators.demo_site import preset, run_demo_site

    from ..progress import Progress
    from ..project import Project
    from ..steps import run_pipeline

    out: Path = args.out or Path("demo") / args.size
    options = preset(args.size, seed=args.seed)
    if _existing_site(out, options):
        print(f"reusing the demo site in {out}")
    else:
        options.check(out)
        with Progress("demo-site", options.n_captures + 3, mode=args.progress) as progress:
            result = run_demo_site(out, options, progress)
        print(f"generated the {args.size} demo site in {out} ({result.seconds:.0f} s)")
    events = run_pipeline(Project(out), progress_mode=args.progress)
    for e in events:
        print(f"  {e.step:14s} {e.action:12s} {e.detail}")
    print(f"reports: {out / 'reports'}   online dataset: {out / 'online'}")
    return 0
