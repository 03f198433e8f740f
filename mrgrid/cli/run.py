"""``mrgrid run PROJECT``: every available step in order, skipping complete ones."""

from __future__ import annotations

import argparse

from mrgrid import steps
from mrgrid.project import Project
from mrgrid.steps import run_pipeline


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run every available pipeline step in order, skipping steps already complete",
        description=(
            "Run the pipeline steps in order ("
            + (", ".join(s.name for s in steps.STEPS) or "none registered yet")
            + "). A step whose outputs are complete and valid is skipped; an interrupted "
            "step resumes. Step options come from project.json (steps.<name>)."
        ),
    )
    p.add_argument("project", help="the project folder (with project.json)")
    p.add_argument("--only", nargs="+", metavar="STEP", help="run only these steps")
    p.add_argument("--force", action="store_true", help="re-check and re-run complete steps too")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "none"], default="auto", help="progress output")
    p.set_defaults(func=_run, parser=p)


def _run(args: argparse.Namespace) -> int:
    known = {s.name for s in steps.STEPS}
    for name in args.only or []:
        if name not in known:
            args.parser.error(f"unknown step {name!r}; known: {', '.join(sorted(known)) or 'none'}")
    events = run_pipeline(Project(args.project), only=args.only, force=args.force, progress_mode=args.progress)
    for e in events:
        print(f"{e.step:14s} {e.action:12s} {e.detail}")
    if not events:
        print("no pipeline steps are available in this installation")
    return 0
